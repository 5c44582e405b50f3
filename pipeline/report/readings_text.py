"""readings.md: the readings study's verdicts, the criteria that decide them and their
numbers, from the table of :func:`pipeline.report.readings.claims` (also readings.csv)."""

from __future__ import annotations

import math

import pandas as pd

from pipeline.report.readings import (
    ALGOS,
    CRITERIA,
    DEFAULTS,
    MS,
    NO_TRIAL,
    PAPER_PATTERNS,
    PROPOSED,
    READING_FIELDS,
    READINGS,
    SEEDS,
    Reading,
)
from pipeline.report.select import departures

CLAIMS = {
    1: "(1) the proposed rule succeeds almost always",
    2: "(2) it is quicker and travels less than the baselines",
    3: "(3) its time and path fall with M",
}
CSV_COLUMNS = """\
One row per reading x claim x number, with the claim's verdict on each: `quantity`
`success_worst` (value: the proposed rule's worst success rate, lo / hi: its Wilson
interval, n: trials); `time_share_quicker`, `time_share_slower`, `path_share_shorter`,
`path_share_longer` (value: the share of the n cells); `time_gap_smallest`,
`path_gap_smallest` (baseline minus proposed in the least favourable cell, n: seeds paired
or both solved); `time`, `path` (claim 3, per algo x pattern x M; n: trials, or successes
for path); `missing` (a cell the claim needs and the store lacks, with the reason in `note`).
"""
MEASURES = (("time", "quicker", "slower"), ("path", "shorter", "longer"))


def changes(reading: Reading) -> str:
    """What ``reading`` changes from ours, in words."""
    parts = [f"{n}={_text(v)}" for n, v in reading.values.items()]
    if reading.patterns != PAPER_PATTERNS:
        parts.append("placements " + ", ".join(reading.patterns))
    return "; ".join(parts) or "none (our reading of the paper)"


def verdicts(table: pd.DataFrame) -> dict:
    """{(reading, claim): verdict}."""
    first = table.drop_duplicates(["reading", "claim"])
    return {(r, c): v for r, c, v in first[["reading", "claim", "verdict"]].itertuples(index=False)}


def note(table: pd.DataFrame) -> str:
    """summary.md's line for readings.png (its first sentence is the page's caption)."""
    said = verdicts(table)
    parts = [f"{r.name}: " + "/".join(said.get((r.name, c), "?") for c in CLAIMS) for r in READINGS]
    return (
        "- `readings.png`: the readings study (issue 17): whether the paper's three claims "
        "(success, quicker and shorter than the baselines, falling with M) hold under each "
        f"reading of what the paper leaves open; verdicts {'; '.join(parts)}. Criteria, "
        "numbers and missing cells in `readings.md` and `readings.csv`.\n"
    )


def render(table: pd.DataFrame, found: dict) -> str:
    said = verdicts(table)
    overview = pd.DataFrame(
        [[r.name, changes(r), *(said.get((r.name, c), "") for c in CLAIMS)] for r in READINGS],
        columns=["reading", "changes", *CLAIMS.values()],
    )
    every = pd.concat(found.values())
    parts = [
        "# Readings: do the paper's claims survive its ambiguities?\n",
        "Each reading answers what the paper leaves open one way: ours (the paper's equations "
        "as printed, synchronous updates, our placements), the alignment sign flipped, and the "
        "choices of the first author's public harness (sequential in-place updates, r' = 60, "
        "FAT aiming 2 behind the farthest sheep chosen among all sheep, shepherds starting "
        "on a hollow ring: ring_bottom_left and ring_top_right, with our surrounding "
        "placement for the third, which the harness lacks), alone and together. Defaults of "
        "the reading fields: " + ", ".join(f"{n}={_text(v)}" for n, v in DEFAULTS.items()) + ".\n",
        "A stored trial of algorithm A belongs to a reading when every reading field A reads "
        "holds the reading's value (its default where the reading sets none) and its "
        "placement is one of the reading's; so the proposed rule's trials of our reading also "
        "serve the FAT reading, whose fields it does not read. Every other parameter: "
        f"{departures(every, skip=READING_FIELDS) if len(every) else 'no trials'}. Algorithms: "
        f"{', '.join(ALGOS)}; M = {', '.join(map(str, MS))}; seeds 0 .. {SEEDS - 1} in every "
        "cell (the paper's 100 initial configurations), so every reading sees the same flocks. "
        "The readings, algorithms, M and seeds are those of the preset that runs the study "
        "(`python -m pipeline.run -m +experiment=readings`, conf/reading/<name>.yaml).\n",
        markdown_table(_trial_counts(found)),
        "## Verdicts\n",
        markdown_table(overview),
        "## How each claim is decided\n",
        "Time is the restricted mean time to success, the mean over all trials of "
        "min(T, max_steps) (the paper's completion time when every trial succeeds; a failure "
        "counts as max_steps). Path length is the mean over successful trials (Section 4.3). "
        "Intervals are 95%: Wilson for success rates, percentile bootstrap of the mean "
        "(seeded from the cell's name) otherwise; paired differences resample seeds. A claim "
        "whose cells are partly missing is *incomplete* unless the cells present already "
        "decide that it does not hold.\n",
        *(f"{c}. {CRITERIA[c]}\n" for c in CLAIMS),
        f"## {CLAIMS[1]}\n",
        markdown_table(_claim1(table)),
        f"## {CLAIMS[2]}\n",
        "Differences are baseline minus proposed (positive: the proposed rule was quicker / "
        "travelled less); the smallest is the cell whose interval reaches lowest.\n",
        markdown_table(_claim2(table)),
        f"## {CLAIMS[3]}\n",
        "The verdict is the proposed rule's; the baselines' rows are shown beside it.\n",
        markdown_table(_claim3(table)),
        "## Missing cells\n",
        _missing(table),
        "## readings.csv\n",
        CSV_COLUMNS,
    ]
    return "\n".join(parts)


def _trial_counts(found: dict) -> pd.DataFrame:
    rows = []
    for r in READINGS:
        trials = found[r.name]
        seeds = trials.groupby(["algo", "pattern", "M"]).size()
        spread = f"{seeds.min()}–{seeds.max()}" if len(seeds) else ""
        rows.append([r.name, str(len(trials)), str(len(seeds)), spread])
    return pd.DataFrame(rows, columns=["reading", "trials", "cells stored", "trials per cell"])


def _rows(table: pd.DataFrame, claim: int, quantity: str) -> pd.DataFrame:
    return table[(table["claim"] == claim) & (table["quantity"] == quantity)]


def _claim1(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for r in READINGS:
        worst = _rows(table, 1, "success_worst")
        for x in worst[worst["reading"] == r.name].itertuples(index=False):
            rows.append(
                [r.name, x.verdict, f"{x.pattern} M={x.M}", _rate(x.value), _rate(x.lo)]
                + [_rate(x.hi), f"{x.n:.0f}"]
            )
    columns = ["reading", "verdict", "worst cell", "success", "Wilson lo", "Wilson hi", "trials"]
    return pd.DataFrame(rows, columns=columns)


def _claim2(table: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for r in READINGS:
        mine = table[(table["claim"] == 2) & (table["reading"] == r.name)].set_index("quantity")
        if "time_share_quicker" not in mine.index:
            continue
        row = [r.name, mine["verdict"].iloc[0]]
        for measure, better, poorer in MEASURES:
            n = mine.loc[f"{measure}_share_{better}", "n"]
            gap = mine.loc[f"{measure}_gap_smallest"]
            row += [
                _share(mine.loc[f"{measure}_share_{better}", "value"], n),
                _share(mine.loc[f"{measure}_share_{poorer}", "value"], n),
                f"{gap.baseline} {gap.pattern} M={gap.M:.0f}",
                _interval(gap.value, gap.lo, gap.hi, blank="no seed both solved"),
            ]
        rows.append(row)
    columns = ["reading", "verdict"] + [
        f"{m}: {c}"
        for m, better, poorer in MEASURES
        for c in (f"cells {better}", f"cells {poorer}", "smallest gap at", "gap [95% CI]")
    ]
    return pd.DataFrame(rows, columns=columns)


def _claim3(table: pd.DataFrame) -> pd.DataFrame:
    numbers = table[(table["claim"] == 3) & table["quantity"].isin(["time", "path"])]
    at = {
        (x.reading, x.algo, x.pattern, x.quantity, x.M): _interval(x.value, x.lo, x.hi)
        for x in numbers.itertuples(index=False)
    }
    said = verdicts(table)
    rows = []
    for r in READINGS:
        for algo in ALGOS:
            for pattern in r.patterns:
                row = [
                    at.get((r.name, algo, pattern, q, M), "")
                    for q in ("time", "path")
                    for M in (1, 10)
                ]
                if any(row):
                    verdict = said[(r.name, 3)] if algo == PROPOSED else ""
                    rows.append([r.name, verdict, algo, pattern, *row])
    columns = ["reading", "verdict", "algo", "placement"] + [
        f"{q} M={M} [95% CI]" for q in ("time", "path") for M in (1, 10)
    ]
    return pd.DataFrame(rows, columns=columns)


def _missing(table: pd.DataFrame) -> str:
    """Per reading, the cells it lacks, by algorithm and placement (e.g. "fat
    top_right M=3, 5"), or "every cell" when it has no trial at all."""
    gone = table[table["quantity"] == "missing"].drop_duplicates(
        ["reading", "algo", "pattern", "M"]
    )
    if gone.empty:
        return "None: the store holds every cell of every reading.\n"
    lines = []
    for r in READINGS:
        mine = gone[gone["reading"] == r.name]
        if mine.empty:
            continue
        design = len(ALGOS) * len(r.patterns) * len(MS)
        if len(mine) == design and (mine["note"] == NO_TRIAL).all():
            lines.append(f"- {r.name}: every cell ({design}): no trial stored")
            continue
        named = [
            f"{algo} {pattern} M={', '.join(str(int(M)) for M in cells['M'])}"
            + ("" if note == NO_TRIAL else f" ({note})")
            for (note, algo, pattern), cells in mine.groupby(
                ["note", "algo", "pattern"], sort=False
            )
        ]
        lines.append(f"- {r.name} ({len(mine)} cells): {'; '.join(named)}")
    return "\n".join(lines) + "\n"


def markdown_table(table: pd.DataFrame) -> str:
    """``table`` of ready-made text cells as a GitHub markdown table."""
    if table.empty:
        return "_(no rows)_\n"
    lines = ["| " + " | ".join(table.columns) + " |", "|" + "---|" * len(table.columns)]
    lines += ["| " + " | ".join(map(str, row)) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def _rate(value: float) -> str:
    return "" if math.isnan(value) else f"{value:.3f}"


def _share(value: float, n: float) -> str:
    return f"{round(value * n):.0f}/{n:.0f}"


def _interval(value: float, lo: float, hi: float, blank: str = "no success") -> str:
    if math.isnan(value):
        return blank
    band = "" if math.isnan(lo) else f" [{lo:.1f}, {hi:.1f}]"
    return f"{value:.1f}{band}"


def _text(value) -> str:
    return value if isinstance(value, str) else f"{value:g}"
