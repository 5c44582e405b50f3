"""Failing shepherds (robustness study): which ones fail, and their state at each step.

At step ``fault_step`` = t the shepherds :func:`failing_shepherds` names stop: their moves
v(t), v(t+1), ... are zero (t = 0: failed from the start). "freeze" leaves them standing
at q(t), still repelling sheep (M_i) and seen by the other shepherds (M'_k); "remove"
takes them out of the world from step t on: no sheep or shepherd sees them, and they stay
where they were only in a recorded trajectory. The path length still averages over all
M shepherds' whole runs (a failed one adds nothing after it fails).
"""

from __future__ import annotations

import numpy as np

from shepherding.params import Params
from shepherding.streams import FAULT_STREAM, stream


def failing_shepherds(seed: int, M: int, params: Params) -> np.ndarray:
    """Indices of the fault_count shepherds that fail, from the trial's fault stream.

    The first fault_count entries of one random permutation of 0..M-1, so the failing set
    for k + 1 contains that for k (common random numbers across k); [] when none fail.
    """
    if not params.faulty:
        return np.zeros(0, np.int64)
    order = stream(seed, FAULT_STREAM).permutation(M)
    return np.sort(order[: params.fault_count]).astype(np.int64)


def fault_masks(
    M: int, failed: np.ndarray, t: int, params: Params
) -> tuple[np.ndarray, np.ndarray]:
    """(present [M], moving [M]) at step t: who is in the world, and who moves."""
    down = np.zeros(M, bool)
    if params.faulty and t >= params.fault_step:
        down[failed] = True
    present = ~down if params.fault_mode == "remove" else np.ones(M, bool)
    return present, ~down
