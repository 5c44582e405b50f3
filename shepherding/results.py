"""What a trial returns: its outcome (:class:`SimulationResult`) and, when recorded, its
positions over time (:class:`Trajectory`). Shared by both back ends."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np


class Trajectory(NamedTuple):
    """Positions from t = 0 to the last step: sheep [T+1, N, 2], shepherds [T+1, M, 2]."""

    sheep: np.ndarray
    shepherds: np.ndarray


@dataclass(frozen=True)
class SimulationResult:
    """success: all sheep in the goal; steps: t at success, else max_steps;
    path_length: (1/M) sum_k sum_t |v_k(t)| over all M shepherds' whole runs (Section
    4.3; a failed shepherd's v is 0 once it fails); sheep_in_goal: count at the end;
    failed: the shepherds that fail (or failed) at params.fault_step, ascending."""

    success: bool
    steps: int
    path_length: float
    sheep_in_goal: int
    trajectory: Trajectory | None = None
    failed: tuple[int, ...] = ()
