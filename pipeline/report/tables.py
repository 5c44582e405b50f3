"""The report's numbers: one summary row per cell, and the paired baseline-vs-proposed table.

A cell is algo x pattern x M x model_version x every parameter column that varies among
the trials given (trials of different model versions are never pooled). Each metric is
summarised as its row of :data:`shepherding.results.METRICS` says: a rate with its Wilson
interval, or a mean over successful trials only (Section 4.3) with a bootstrap interval;
the restricted mean time to success (RMST) and the median time to success use every
trial, a failure censored at max_steps (:mod:`pipeline.report.survival`).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pyarrow as pa

from pipeline.report.matched import mcnemar_exact_p, newcombe_paired_interval
from pipeline.report.stats import bootstraps, wilson_interval
from pipeline.report.survival import capped_times, rmst_and_median
from pipeline.trial_rows import param_columns
from shepherding import ALGORITHMS, Params
from shepherding.algorithms import BASELINE, UNREAD_VALUES
from shepherding.placement import PLACEMENTS
from shepherding.results import MEAN, MEAN_MEDIAN, RATE, Metric, metric, summarised

PARAM_COLUMNS = tuple(param_columns(Params()))
CELL_KEYS = ("algo", "pattern", "M", "model_version")
RATES = summarised(RATE)
MEANS = summarised(MEAN, MEAN_MEDIAN)  # over successes, sharing one bootstrap resample


def value_column(m: Metric) -> str:
    """The summary column holding a metric's estimate (its rate or its mean)."""
    return f"{m.column}_rate" if m.summary == RATE else f"{m.column}_mean"


def summary_columns(m: Metric) -> tuple[str, ...]:
    """A summarised metric's columns in summary.csv, e.g. steps_mean, _lo, _hi, _median."""
    if m.summary == RATE:
        return (f"n_{m.column}", value_column(m), f"{m.column}_lo", f"{m.column}_hi")
    median = (f"{m.column}_median",) if m.summary == MEAN_MEDIAN else ()
    return (value_column(m), f"{m.column}_lo", f"{m.column}_hi", *median)


def difference(m: Metric) -> str:
    """The paired table's column of a mean metric's difference, baseline minus reference."""
    return f"{m.column}_base_minus_prop"


METRIC_COLUMNS = ("n_trials", *(c for m in summarised() for c in summary_columns(m)))
CENSORED_COLUMNS = (
    "rmst",
    "rmst_lo",
    "rmst_hi",
    "tts_median",
    "success_halfwidth",
    "rmst_halfwidth",
)
SUMMARY_COLUMNS = METRIC_COLUMNS + CENSORED_COLUMNS
DIFF_STEPS, DIFF_PATH = difference(metric("steps")), difference(metric("path_length"))
DIFF_SUCCESS, DIFF_RMST = "success_base_minus_prop", "rmst_base_minus_prop"
BOTH_SOLVED_COLUMNS = (
    "n_paired",
    "n_both",
    "only_proposed",
    "only_baseline",
    "neither",
    *(f"{difference(m)}{end}" for m in MEANS for end in ("", "_lo", "_hi")),
)
ALL_SEEDS_COLUMNS = (
    DIFF_SUCCESS,
    f"{DIFF_SUCCESS}_lo",
    f"{DIFF_SUCCESS}_hi",
    "mcnemar_p",
    DIFF_RMST,
    f"{DIFF_RMST}_lo",
    f"{DIFF_RMST}_hi",
)
PAIRED_COLUMNS = BOTH_SOLVED_COLUMNS + ALL_SEEDS_COLUMNS


def varying_params(trials: pd.DataFrame) -> list[str]:
    """Parameter columns taking more than one value among ``trials`` (NaN aside, as
    ``nunique() > 1``; a comparison with the first value, 4x quicker than hashing all)."""
    return [c for c in PARAM_COLUMNS if _varies(trials[c])]


def _varies(column: pd.Series) -> bool:
    values = column.dropna()
    return len(values) > 1 and bool((values != values.iloc[0]).any())


def cell_columns(trials: pd.DataFrame) -> list[str]:
    return [*CELL_KEYS, *varying_params(trials)]


def summarise(trials: pd.DataFrame) -> pd.DataFrame:
    """One row per cell: the trial count, then each summarised metric as its row of
    METRICS says (success rate with its Wilson interval; mean completion steps with
    bootstrap interval and median, and mean path length, over successes); then RMST with
    its interval, the median time to success, and the achieved half-widths: of the
    success interval, and of the RMST interval relative to RMST."""
    keys = cell_columns(trials)
    measured = list(dict.fromkeys([*(m.name for m in summarised()), "success", "steps"]))
    measured.append("max_steps")
    used = dict.fromkeys([*keys, "seed", "trial_key", *measured])
    frame = canonical(trials[list(used)])
    column = {c: frame[c].to_numpy() for c in measured}
    means = frame[[m.name for m in MEANS]].to_numpy(dtype=float)
    cells = []
    with bootstraps() as interval:
        for values, rows in _cells(frame, keys):
            label = _label("summary", keys, values)
            steps, success = column["steps"][rows], column["success"][rows].astype(bool)
            tau = _max_steps(column["max_steps"][rows])
            won = np.asfortranarray(means[rows[success]])  # as .loc gave it: pairwise sums
            capped = capped_times(steps, success, tau)
            rates = _rates({m.name: column[m.name][rows] for m in RATES})
            cells.append(
                (values, len(rows), rates, won, rmst_and_median(steps, success, tau))
                + (interval(won, label), interval(capped, f"rmst|{label}"))
            )
    rows = []
    for values, n, rates, won, (rmst, median), over, rmst_interval in cells:
        summaries = {**rates, **_over_successes(won, *over.result())}
        (lo,), (hi,) = rmst_interval.result()
        success_ci = summaries["success"][-2:]
        halfwidths = ((success_ci[1] - success_ci[0]) / 2, (hi - lo) / 2 / rmst)
        rows.append(
            [*values, n, *(v for m in summarised() for v in summaries[m.name])]
            + [rmst, lo, hi, median, *halfwidths]
        )
    return ordered(pd.DataFrame(rows, columns=[*keys, *SUMMARY_COLUMNS]), keys)


def _rates(cell: dict) -> dict:
    """{name: (k, k / n, Wilson lo, hi)} per rate metric of the cell's n trials (an array
    per metric); blank when a trial lacks the metric (stored before it existed)."""
    summaries = {}
    for m in RATES:
        if pd.isna(cell[m.name]).any():
            summaries[m.name] = (np.nan,) * 4
            continue
        n, k = len(cell[m.name]), int(cell[m.name].sum())
        summaries[m.name] = (k, k / n, *wilson_interval(k, n))
    return summaries


def _over_successes(won: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> dict:
    """{name: (mean, lo, hi[, median])} per mean metric over the cell's successful trials
    ``won`` [n, k], the bootstrap interval (lo, hi) from one resample of those trials;
    blank where a trial lacks the metric."""
    mean = won.mean(axis=0) if len(won) else np.full(len(MEANS), np.nan)
    summaries = {}
    for i, m in enumerate(MEANS):
        summaries[m.name] = (mean[i], lo[i], hi[i])
        if m.summary == MEAN_MEDIAN:
            summaries[m.name] += (float(np.median(won[:, i])) if len(won) else np.nan,)
    return summaries


def _max_steps(max_steps: np.ndarray) -> float:
    """The cell's censoring time tau (max_steps is a parameter, so one value per cell)."""
    (tau,) = np.unique(max_steps)
    return float(tau)


def _cells(frame: pd.DataFrame, keys: list[str]):
    """(key values, row positions) per cell, as ``frame.groupby(keys, sort=False)`` gives
    them, without making a frame per cell."""
    groups = frame.groupby(keys, sort=False)
    sizes = groups.size()
    rows = np.argsort(groups.ngroup().to_numpy(), kind="stable")  # NaN (in no cell) last
    return zip(sizes.index, np.split(rows, np.cumsum(sizes.to_numpy()))[:-1], strict=True)


def paired(trials: pd.DataFrame, reference: str = BASELINE) -> pd.DataFrame:
    """For each other algorithm ("baseline") vs ``reference`` (``baseline=`` of the
    report, default ``proposed``; the ``_proposed`` columns are its side), per pattern x M
    x model_version x other varying parameters: seeds stored for both, how many each
    solved, and, per mean metric of METRICS, the mean paired difference (baseline minus
    reference) over seeds both solved, with bootstrap intervals. Over every paired seed:
    the difference in success rate with Newcombe's paired interval and McNemar's exact
    p, and the mean paired difference of the capped times min(T, max_steps) (the RMST
    difference) with a paired bootstrap interval over seeds.

    The fields only some algorithms read (alpha, theta, the OTS pair) are not matched
    on: a trial stores them at a fixed value when it does not read them. One that varies
    among the reference's trials becomes ``<field>_proposed``, among an other
    algorithm's ``<field>_baseline``."""
    varying = varying_params(trials)
    own = [c for c in varying if c in UNREAD_VALUES]
    other = [c for c in varying if c not in UNREAD_VALUES]
    match = ["pattern", "M", "model_version", *other, "seed"]
    measures = [*own, "success", *(m.name for m in MEANS), "capped"]
    capped = capped_times(trials["steps"], trials["success"], trials["max_steps"])
    trials = trials[["algo", *match, *measures[:-1]]].assign(capped=capped)  # then rows:
    prop = trials[trials["algo"] == reference][match + measures]  # not 50 columns' rows
    base = trials[trials["algo"] != reference][["algo", *match, *measures]]
    keys = ["baseline", "pattern", "M", "model_version", *other]
    for column in own:
        if prop[column].nunique() > 1:
            keys.append(f"{column}_proposed")
        if len(base) and base.groupby("algo")[column].nunique().max() > 1:
            keys.append(f"{column}_baseline")
    both = base.rename(columns={"algo": "baseline"}).merge(
        prop, on=match, suffixes=("_baseline", "_proposed")
    )
    cells = []
    with bootstraps() as interval:
        for values, cell in both.sort_values("seed", kind="stable").groupby(keys, sort=False):
            sb, sp = cell["success_baseline"].to_numpy(), cell["success_proposed"].to_numpy()
            ok = sb & sp
            diff = np.column_stack([_diff(cell, m.name) for m in MEANS])[ok]
            rmst_diff = _diff(cell, "capped")
            label = _label("paired", keys, values)
            counts = (len(cell), ok.sum(), (sp & ~sb).sum(), (sb & ~sp).sum(), (~sb & ~sp).sum())
            cells.append(
                (values, diff, rmst_diff.mean(), tuple(map(int, counts)))
                + (interval(diff, label), interval(rmst_diff, f"rmst|{label}"))
            )
    rows = []
    for values, diff, rmst_mean, (n, a, c, b, d), both_solved, rmst_interval in cells:
        lo, hi = both_solved.result()
        (rmst_lo,), (rmst_hi,) = rmst_interval.result()
        mean = diff.mean(axis=0) if a else np.full(len(MEANS), np.nan)
        rows.append(
            [*values, n, a, c, b, d, *np.column_stack([mean, lo, hi]).ravel()]
            + [*newcombe_paired_interval(a, b, c, d), mcnemar_exact_p(b, c)]
            + [rmst_mean, rmst_lo, rmst_hi]
        )
    return ordered(pd.DataFrame(rows, columns=[*keys, *PAIRED_COLUMNS]), keys)


def canonical(trials: pd.DataFrame) -> pd.DataFrame:
    """``trials`` in a canonical order (by seed, then trial key), so that every resample,
    mean and sum of a cell sees its rows in the same order whatever order the store
    returned them in: the report is then the same to the byte."""
    keys = fixed_width(trials["trial_key"])
    if keys is None:
        return trials.sort_values(["seed", "trial_key"], kind="stable")
    rows = np.argsort(keys, kind="stable")  # then by seed, stable: the same order
    return trials.iloc[rows[np.argsort(trials["seed"].to_numpy()[rows], kind="stable")]]


def fixed_width(strings: pd.Series) -> np.ndarray | None:
    """``strings`` as bytes of one width ("S<width>") when all have the same UTF-8 length
    and no NUL (the store's keys): sorted, they are then in the strings' order (UTF-8's
    is code-point order), 5x quicker than Python strings. Else None."""
    array = pa.array(strings, pa.large_string())
    array = array.combine_chunks() if isinstance(array, pa.ChunkedArray) else array
    if not len(array) or array.null_count:
        return None
    ends = np.frombuffer(array.buffers()[1], np.int64)[array.offset :][: len(array) + 1]
    width = int(ends[1] - ends[0])
    if not width or (np.diff(ends) != width).any():
        return None
    data = np.frombuffer(array.buffers()[2], np.uint8)[ends[0] : ends[-1]]
    return data.view(f"S{width}") if data.all() else None


def _diff(cell: pd.DataFrame, measure: str) -> np.ndarray:
    """Baseline minus proposed, seed by seed."""
    return cell[f"{measure}_baseline"].to_numpy(float) - cell[f"{measure}_proposed"].to_numpy(float)


def ordered(table: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Rows in the paper's order: algorithms and placements as listed, numbers ascending."""
    algos = {a: i for i, a in enumerate(ALGORITHMS)}
    rank = {"algo": algos, "baseline": algos, "pattern": {p: i for i, p in enumerate(PLACEMENTS)}}

    def sort_key(column: pd.Series) -> pd.Series:
        return column.map(rank[column.name]) if column.name in rank else column

    return table.sort_values(keys, key=sort_key, kind="stable").reset_index(drop=True)


def _label(kind: str, keys: list[str], values: tuple) -> str:
    """A cell's stable name, e.g. ``summary|algo=fat|pattern=top_right|M=3|...``."""
    return "|".join([kind, *(f"{k}={v!s}" for k, v in zip(keys, values, strict=True))])
