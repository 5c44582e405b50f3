"""What a trial returns: its outcome (:class:`SimulationResult`) and, when recorded, its
positions over time with what is needed to draw them (:class:`Trajectory`). Shared by both
back ends."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shepherding.params import Params


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Positions from t = 0 to the last step: sheep [T+1, N, 2], shepherds [T+1, M, 2],
    and the trial they belong to (algorithm, pattern, M, seed, params: its goal, radii and
    robustness settings), so it can be drawn without looking anything up. The back ends
    record the positions; :func:`shepherding.simulate` fills in the rest."""

    sheep: np.ndarray
    shepherds: np.ndarray
    algorithm: str | None = None
    pattern: str | None = None
    M: int | None = None
    seed: int | None = None
    params: Params | None = None

    @property
    def goal(self) -> tuple[float, float] | None:
        return None if self.params is None else self.params.goal

    def __repr__(self) -> str:
        steps, N = self.sheep.shape[0] - 1, self.sheep.shape[1]
        trial = f"{self.algorithm} M={self.M} {self.pattern} seed={self.seed}"
        return (
            f"Trajectory({trial}: {steps} steps of {N} sheep, {self.shepherds.shape[1]} shepherds)"
        )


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

    def __repr__(self) -> str:
        outcome = "success" if self.success else "failure"
        parts = [
            f"{outcome} at step {self.steps}",
            f"path_length={self.path_length:.1f}",
            f"sheep_in_goal={self.sheep_in_goal}",
        ]
        if self.failed:
            parts.append(f"failed={self.failed}")
        if self.trajectory is not None:
            parts.append(repr(self.trajectory))
        return f"SimulationResult({', '.join(parts)})"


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
