"""Which stored cells and trials the figures show, when the store holds more than one setting.

Figures show the latest model version and one *figure setting*: for each parameter that
varies, the paper's value (``Params()``) if it was stored, else the most common stored
value (the smallest on ties). A field only some algorithms read (alpha, theta, the OTS
pair: :data:`shepherding.algorithms.UNREAD_VALUES`) is chosen per algorithm that reads
it, the same way; the others store it at a fixed value and are not constrained by it.
The tables keep every cell; only the figures pick.
"""

from __future__ import annotations

import pandas as pd

from pipeline.report.tables import PARAM_COLUMNS, varying_params
from shepherding import Params
from shepherding.algorithms import UNREAD_VALUES, reads

PAPER = Params().as_dict() | {"goal_x": Params().goal[0], "goal_y": Params().goal[1]}
ABLATION_AXES = ("alpha", "d4")


def figure_setting(trials: pd.DataFrame) -> dict:
    """Among the latest model version's trials: {column: value} for the varying
    parameters that every algorithm reads, and {(column, algo): value} for those only
    some read, per algorithm that reads it."""
    trials = trials[trials["model_version"] == trials["model_version"].max()]
    setting = {}
    for column in varying_params(trials):
        if column not in UNREAD_VALUES:
            setting[column] = _preferred(trials[column], PAPER[column])
            continue
        for algo, rows in trials.groupby("algo"):
            if column in reads(algo):
                setting[(column, algo)] = _preferred(rows[column], PAPER[column])
    return setting


def at_setting(table: pd.DataFrame, setting: dict, free: tuple[str, ...] = ()) -> pd.DataFrame:
    """Rows of ``table`` (trials or summary) of the latest model version at ``setting``,
    leaving the columns in ``free`` unconstrained."""
    keep = table["model_version"] == table["model_version"].max()
    for column, value in setting.items():
        if column in free or (isinstance(column, tuple) and column[0] in free):
            continue
        if isinstance(column, tuple):
            keep &= (table["algo"] != column[1]) | (table[column[0]] == value)
        elif column in table:
            keep &= table[column] == value
    return table[keep]


def choose_fig1_m(trials: pd.DataFrame, requested: int | None) -> int:
    """The M of Fig. 1: as requested, else the largest stored M <= 5 (the sweep's default
    M), else the smallest stored M."""
    present = sorted(trials["M"].unique())
    if requested is not None:
        return requested
    small = [m for m in present if m <= 5]
    return int(small[-1] if small else present[0])


def quickest(trials: pd.DataFrame) -> pd.DataFrame:
    """Per pattern x algo, the successful trial with the fewest steps (lowest seed on ties)."""
    won = trials[trials["success"]].sort_values(["steps", "seed"], kind="stable")
    return won.groupby(["pattern", "algo"], sort=False).head(1)


def ablation_candidates(proposed: pd.DataFrame) -> list[int]:
    """The Ms whose proposed trials vary both alpha and d4, best first: the most
    (alpha, d4) pairs, then the most trials, then the smaller M."""
    ranked = []
    for M, rows in proposed.groupby("M"):
        if min(rows[a].nunique() for a in ABLATION_AXES) >= 2:
            ranked.append((-len(rows.groupby(list(ABLATION_AXES))), -len(rows), int(M)))
    return [M for *_, M in sorted(ranked)]


def choose_ablation_m(proposed: pd.DataFrame, requested: int | None) -> int | None:
    """The M of the ablation heatmaps: as requested if its trials vary both alpha and d4,
    else the best of :func:`ablation_candidates`; None when there is none."""
    Ms = ablation_candidates(proposed)
    if requested is not None:
        return requested if requested in Ms else None
    return Ms[0] if Ms else None


def departures(shown: pd.DataFrame, skip: tuple[str, ...] = ()) -> str:
    """The parameters of ``shown`` trials that differ from the paper's, in words (a field
    only some algorithms read judged on their trials only)."""
    parts = []
    for column in PARAM_COLUMNS:
        rows = shown
        if column in UNREAD_VALUES:
            readers = [a for a in shown["algo"].unique() if column in reads(a)]
            rows = shown[shown["algo"].isin(readers)]
        values = sorted(rows[column].unique()) if column not in skip else []
        if any(v != PAPER[column] for v in values):
            parts.append(f"{column}={'/'.join(_text(v) for v in values)}")
    return "differs from the paper's in " + ", ".join(parts) if parts else "the paper's values"


def _text(value) -> str:
    return value if isinstance(value, str) else f"{value:g}"


def _preferred(values: pd.Series, prefer):
    if (values == prefer).any():
        return prefer
    counts = values.value_counts()
    return min(counts.index[counts == counts.max()])
