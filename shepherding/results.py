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


@dataclass(frozen=True)
class Metric:
    """One per-trial measure: a :class:`SimulationResult` field of that ``name``.

    dtype: its NumPy type in a stored row; unit and label: how tables and figures name
    it; summary: how the report summarises it over a cell's trials ("rate": a share with
    a Wilson interval; "mean over successes": mean with a bootstrap interval, over the
    successful trials only, Section 4.3; "none": stored, not summarised)."""

    name: str
    dtype: str
    unit: str
    label: str
    summary: str


# Every per-trial measure, in stored-column order. A new measure is its computation in
# both back ends, a SimulationResult field and one row here; stored trials from before
# it existed are read with it blank (:func:`pipeline.store.upgrade`).
METRICS = (
    Metric("success", "bool", "", "success rate", "rate"),
    Metric("steps", "int64", "steps", "completion time", "mean over successes"),
    Metric("path_length", "float64", "distance", "path length per shepherd", "mean over successes"),
    Metric("sheep_in_goal", "int64", "sheep", "sheep in the goal at the end", "none"),
)


def metric_values(result: SimulationResult) -> dict:
    """{metric name: value} of a trial, as plain Python numbers."""
    return {m.name: getattr(result, m.name) for m in METRICS}
