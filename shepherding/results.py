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


# How the report summarises a metric over a cell's trials (:mod:`pipeline.report.tables`).
RATE = "rate"  # a share, with its Wilson interval: n_<column>, <column>_rate, _lo, _hi
MEAN = "mean over successes"  # successful trials only (Section 4.3), with a bootstrap
# interval (one resample shared by every such metric): <column>_mean, _lo, _hi; in the
# paired table <column>_base_minus_prop, _lo, _hi over the seeds both solved
MEAN_MEDIAN = "mean and median over successes"  # as MEAN, plus <column>_median
NONE = "none"  # stored, not summarised
SUMMARIES = (RATE, MEAN, MEAN_MEDIAN, NONE)


@dataclass(frozen=True)
class Metric:
    """One per-trial measure: a :class:`SimulationResult` field (or property) of that
    ``name``.

    dtype: its NumPy type in a stored row; label: its name in tables and figures (a
    figure panel's title); unit: what the summarised value is counted in (a figure axis
    reads "label (unit)", or ``axis`` when given); summary: how the report summarises it
    (one of :data:`SUMMARIES`); column: the prefix of its report columns (default its
    name)."""

    name: str
    dtype: str
    unit: str
    label: str
    summary: str
    column: str = ""
    axis: str = ""

    def __post_init__(self) -> None:
        if self.summary not in SUMMARIES:
            raise ValueError(f"summary={self.summary!r} is not known: use one of {SUMMARIES}")
        object.__setattr__(self, "column", self.column or self.name)
        object.__setattr__(self, "axis", self.axis or f"{self.label} ({self.unit})")


# Every per-trial measure, in stored-column order. A new measure is its computation in
# both back ends, a SimulationResult field and one row here: the store schema, the stored
# row, summary.csv, paired.csv, the markdown tables and a panel of Fig. 2 follow (a
# summarised one); stored trials from before it existed are read with it blank
# (:func:`pipeline.store.upgrade`).
METRICS = (
    Metric("success", "bool", "fraction of trials", "success rate", RATE),
    Metric("steps", "int64", "steps", "completion time", MEAN_MEDIAN),
    Metric(
        "path_length",
        "float64",
        "distance units",
        "path length per shepherd",
        MEAN,
        column="path",
        axis="path length (distance units)",
    ),
    Metric("sheep_in_goal", "int64", "sheep", "sheep in the goal at the end", NONE),
)


def metric(name: str) -> Metric:
    """The row of :data:`METRICS` called ``name``."""
    (row,) = [m for m in METRICS if m.name == name]
    return row


def summarised(*kinds: str) -> tuple[Metric, ...]:
    """The metrics the report summarises (of the given kinds; default every kind but
    NONE), in table order."""
    kinds = kinds or (RATE, MEAN, MEAN_MEDIAN)
    return tuple(m for m in METRICS if m.summary in kinds)


def metric_values(result: SimulationResult) -> dict:
    """{metric name: value} of a trial, as plain Python numbers."""
    return {m.name: getattr(result, m.name) for m in METRICS}
