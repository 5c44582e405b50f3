"""summary.md: what was read, how it was summarised, the two tables, and what the figures show."""

from __future__ import annotations

import math

import pandas as pd

from pipeline.report.sections import sections
from pipeline.report.stats import BASE_SEED, N_BOOT
from pipeline.report.tables import (
    ALL_SEEDS_COLUMNS,
    CENSORED_COLUMNS,
    DIFF_RMST,
    DIFF_SUCCESS,
    MEANS,
    PAIRED_COLUMNS,
    RATES,
    SUMMARY_COLUMNS,
    difference,
)

HEADERS = {
    **{difference(m): f"{m.column}: baseline − proposed" for m in MEANS},
    **{f"{difference(m)}_{end}": end for m in MEANS for end in ("lo", "hi")},
    DIFF_SUCCESS: "success: baseline − proposed",
    f"{DIFF_SUCCESS}_lo": "lo",
    f"{DIFF_SUCCESS}_hi": "hi",
    DIFF_RMST: "RMST: baseline − proposed",
    f"{DIFF_RMST}_lo": "lo",
    f"{DIFF_RMST}_hi": "hi",
    "success_halfwidth": "success ± (achieved)",
    "rmst_halfwidth": "RMST ± / RMST (achieved)",
}
# Columns shown to 3 places (rates and their differences) and to 1 (means, RMST, times).
RATE_PREFIXES = tuple(m.column for m in RATES)
MEAN_PREFIXES = (*(m.column for m in MEANS), "rmst", "tts")
METHOD = f"""\
- **Success rate**: successes / trials, with the 95% Wilson score interval
  (`scipy.stats.binomtest(k, n).proportion_ci(method="wilson")`, no continuity correction).
- **Completion time** (steps) and **path length** (mean distance travelled per shepherd) are
  taken over successful trials only (Section 4.3). Means carry a 95% percentile bootstrap
  interval of the mean ({N_BOOT} resamples of the successful trials; steps and path length
  share each resample). The generator is seeded from base seed {BASE_SEED} and the cell's
  name, so every number is reproducible to the digit and does not depend on the other cells.
- A cell with **no success** has blank means, medians and intervals. With **exactly one
  success** the mean (and median) is that trial's value and the interval is blank: one
  value cannot be resampled, and a zero-width interval would claim certainty. With two or
  more identical values the interval is that value.
- Trials of different model versions are never pooled: `model_version` is part of every cell.
- **Time to success** (ours, beside the paper's measures): every trial counts, a failure
  censored at `max_steps` = τ. The Kaplan–Meier curve S(t) = P(not yet done by step t) is
  `scipy.stats.ecdf` on `CensoredData` (pointwise 95% log-log band from Greenwood's
  variance, in `time_to_success.png`). **RMST** is the area under S from 0 to τ: the mean
  completion time when every trial succeeds, otherwise the mean of min(T, τ). Since all
  censoring is at τ, that area is exactly the plain mean of the capped times, so its 95%
  interval is the percentile bootstrap of that mean ({N_BOOT} resamples of all trials, in
  seed order). `tts_median`: the first step with S(t) ≤ 1/2, blank when fewer than half the
  trials succeed. `success ±` and `RMST ± / RMST` are the achieved half-widths of the success
  interval (absolute) and of the RMST interval (relative to RMST), the quantities
  `replication=precision` targets.
- Every interval is computed from the cell's trials in seed order, so the report does not
  depend on the order the store returns them in.
"""


PAIRED_ALL_SEEDS = (
    "Over **every** paired seed (`n_paired`), not only those both solved: the difference in "
    "success rate with Newcombe's hybrid score interval for paired proportions (Newcombe "
    "1998, method 10), McNemar's exact two-sided p (`scipy.stats.binomtest` on the "
    "`only_baseline` of `only_baseline + only_proposed` discordant seeds at 1/2), and the "
    "paired RMST difference: the mean over seeds of min(T, τ) baseline minus proposed, with "
    "a 95% paired percentile bootstrap over seeds (seed order). Positive: the baseline "
    "succeeded more often / took longer.\n"
)


def _without(table: pd.DataFrame, columns) -> pd.DataFrame:
    return table.drop(columns=[c for c in columns if c in table.columns])


def _difference(columns, keep) -> list[str]:
    return [c for c in columns if c not in keep]


def _paired_tables(paired: pd.DataFrame) -> list[str]:
    if not len(paired):
        return ["_No `proposed` trials paired with a baseline among these trials._\n"]
    both_solved = _without(paired, ALL_SEEDS_COLUMNS)
    all_seeds = _without(paired, _difference(PAIRED_COLUMNS, [*ALL_SEEDS_COLUMNS, "n_paired"]))
    return [
        "### Completion time and path length, over seeds both solved\n",
        sectioned(both_solved, level="####"),
        "### Success and RMST, over every paired seed\n",
        PAIRED_ALL_SEEDS,
        sectioned(all_seeds, level="####"),
    ]


def markdown_table(table: pd.DataFrame) -> str:
    """A GitHub markdown table; NaN as a blank cell, numbers rounded for reading."""
    if table.empty:
        return "_(no rows)_\n"
    head = [HEADERS.get(c, c) for c in table.columns]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in table.itertuples(index=False):
        cells = [_cell(c, v) for c, v in zip(table.columns, row, strict=True)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def sectioned(table: pd.DataFrame, level: str = "###") -> str:
    """``table`` as one markdown table per study (:mod:`pipeline.report.sections`), each
    under its title (a heading of ``level``), with the columns that hold one value named
    once above it."""
    parts = []
    for section in sections(table):
        same = ", ".join(f"{c} = {v}" for c, v in section.constants.items())
        parts.append(f"{level} {section.title}\n")
        if same:
            parts.append(f"Same in every row: {same}.\n")
        parts.append(markdown_table(section.table))
    return "\n".join(parts)


def format_cell(column: str, value) -> str:
    """A table cell as text: NaN blank, rates to 3 places, means (steps, paths, ...) to 1."""
    return _cell(column, value)


def _cell(column: str, value) -> str:
    if isinstance(value, float) and math.isnan(value):
        return ""
    if column.startswith(RATE_PREFIXES) or column == "rmst_halfwidth":
        return f"{value:.3f}"
    if column == "mcnemar_p":
        return f"{value:.2g}"
    if column.startswith(MEAN_PREFIXES):
        return f"{value:.1f}"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def render(info: dict, summary: pd.DataFrame, paired: pd.DataFrame) -> str:
    """The whole document; ``info`` holds the source, filter, damaged files and figure notes."""
    damaged = info["damaged"]
    parts = [
        "# Shepherding report\n",
        f"Trials read from `{info['root']}`: **{info['n_trials']}** "
        f"({info['filter']}). Model versions: {info['versions']}.\n",
        f"Damaged trial files skipped: **{len(damaged)}**"
        + "".join(f"\n- `{p}`" for p in damaged)
        + "\n",
        "## Method\n",
        METHOD,
        "Cells: algo x pattern x M x model_version"
        + "".join(f" x {c}" for c in info["varying"])
        + " (the parameters that vary among these trials).\n",
        "## Summary\n",
        "Per algorithm and cell, each algorithm on its own (no pairing); the paper's measures.\n",
        sectioned(_without(summary, CENSORED_COLUMNS)),
        "## Time to success, censored at max_steps\n",
        "Per algorithm and cell, each on its own (no pairing), over all trials.\n",
        sectioned(_without(summary, _difference(SUMMARY_COLUMNS, CENSORED_COLUMNS))),
        "## Paired comparison (baseline − proposed)\n",
        "Every algorithm sees the same flock and shepherd start for the same seed, so each "
        "baseline is compared with `proposed` seed by seed. `n_paired`: seeds stored for "
        "both; `n_both`: seeds both solved, over which the differences are averaged "
        "(**baseline minus proposed**: positive means the proposed rule was quicker / "
        "travelled less), with 95% percentile bootstrap intervals; `only_proposed` / "
        "`only_baseline` / `neither`: seeds solved by one, or by none. `alpha` is not "
        "matched on, since only the proposed rule reads it. Every row of this section and of "
        "`paired.csv` is paired seed by seed; the Summary and Time to success tables are not.\n",
        *_paired_tables(paired),
        "## Figures\n",
        *info["figures"],
    ]
    return "\n".join(parts)
