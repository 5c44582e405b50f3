"""summary.md: what was read, how it was summarised, the two tables, and what the figures show."""

from __future__ import annotations

import math

import pandas as pd

from pipeline.report.sections import sections
from pipeline.report.stats import BASE_SEED, N_BOOT
from pipeline.report.tables import DIFF_PATH, DIFF_STEPS

HEADERS = {
    DIFF_STEPS: "steps: baseline − proposed",
    f"{DIFF_STEPS}_lo": "lo",
    f"{DIFF_STEPS}_hi": "hi",
    DIFF_PATH: "path: baseline − proposed",
    f"{DIFF_PATH}_lo": "lo",
    f"{DIFF_PATH}_hi": "hi",
}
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
"""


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


def sectioned(table: pd.DataFrame) -> str:
    """``table`` as one markdown table per study (:mod:`pipeline.report.sections`), each
    under its title, with the columns that hold one value named once above it."""
    parts = []
    for section in sections(table):
        same = ", ".join(f"{c} = {v}" for c, v in section.constants.items())
        parts.append(f"### {section.title}\n")
        if same:
            parts.append(f"Same in every row: {same}.\n")
        parts.append(markdown_table(section.table))
    return "\n".join(parts)


def format_cell(column: str, value) -> str:
    """A table cell as text: NaN blank, rates to 3 places, steps and paths to 1."""
    return _cell(column, value)


def _cell(column: str, value) -> str:
    if isinstance(value, float) and math.isnan(value):
        return ""
    if column.startswith("success"):
        return f"{value:.3f}"
    if column.startswith(("steps", "path")):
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
        sectioned(summary),
        "## Paired comparison (baseline − proposed)\n",
        "Every algorithm sees the same flock and shepherd start for the same seed, so each "
        "baseline is compared with `proposed` seed by seed. `n_paired`: seeds stored for "
        "both; `n_both`: seeds both solved, over which the differences are averaged "
        "(**baseline minus proposed**: positive means the proposed rule was quicker / "
        "travelled less), with 95% percentile bootstrap intervals; `only_proposed` / "
        "`only_baseline` / `neither`: seeds solved by one, or by none. `alpha` is not "
        "matched on, since only the proposed rule reads it.\n",
        sectioned(paired)
        if len(paired)
        else "_No `proposed` trials paired with a baseline among these trials._\n",
        "## Figures\n",
        *info["figures"],
    ]
    return "\n".join(parts)
