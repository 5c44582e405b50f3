"""A whole trial: run steps until every sheep is in the goal or max_steps is reached."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from shepherding.choices import check_trial
from shepherding.params import Params
from shepherding.placement import initial_state
from shepherding.reference import in_goal, step

BACKENDS = ("fast", "reference")


class Trajectory(NamedTuple):
    """Positions from t = 0 to the last step: sheep [T+1, N, 2], shepherds [T+1, M, 2]."""

    sheep: np.ndarray
    shepherds: np.ndarray


@dataclass(frozen=True)
class SimulationResult:
    """success: all sheep in the goal; steps: t at success, else max_steps;
    path_length: (1/M) sum_k sum_t |v_k(t)| (Section 4.3); sheep_in_goal: count at the end."""

    success: bool
    steps: int
    path_length: float
    sheep_in_goal: int
    trajectory: Trajectory | None = None


def simulate(
    algorithm: str,
    M: int,
    pattern: str,
    seed: int,
    params: Params | None = None,
    record: bool = False,
    backend: str = "fast",
) -> SimulationResult:
    """Run one trial. ``backend="fast"`` uses the compiled kernel, ``"reference"`` loops
    over :func:`shepherding.step`; both give the same trial."""
    params = Params() if params is None else params
    check_trial(algorithm=algorithm, pattern=pattern, M=M, seed=seed)
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is not known: use one of {', '.join(BACKENDS)}")
    sheep, shepherds = initial_state(pattern, M, seed, params)
    if backend == "fast":
        from shepherding.kernel import simulate_fast

        return simulate_fast(algorithm, sheep, shepherds, params, record)
    return _simulate_reference(algorithm, sheep, shepherds, params, record)


def _simulate_reference(algorithm, sheep, shepherds, params, record) -> SimulationResult:
    sheep_path, shepherd_path = [sheep], [shepherds]
    sheep_move = np.zeros_like(sheep)
    travelled = 0.0
    for steps in range(1, params.max_steps + 1):
        sheep, shepherds, sheep_move, shepherd_move = step(
            algorithm, sheep, shepherds, sheep_move, params
        )
        travelled += np.linalg.norm(shepherd_move, axis=-1).sum()
        if record:
            sheep_path.append(sheep)
            shepherd_path.append(shepherds)
        inside = in_goal(sheep, params)
        if inside.all():
            break
    trajectory = Trajectory(np.array(sheep_path), np.array(shepherd_path)) if record else None
    return SimulationResult(
        bool(inside.all()), steps, travelled / len(shepherds), int(inside.sum()), trajectory
    )
