"""The summary and paired tables cut for reading (summary.md and index.html): one section
per study, each showing only the columns that vary within it and naming the rest once.

A row's *study* is the set of parameters in which it departs from the paper's values
(a parameter only some algorithms read counts only on their rows, e.g. alpha on the
proposed rule's); studies that share a
parameter are one section (e.g. alpha alone, d4 alone and both: the ablation). Cells at
the paper's values form the first section, so a study's own section lacks its paper-valued
point. The CSV files keep every column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.report.select import PAPER
from pipeline.report.tables import CELL_KEYS, PARAM_COLUMNS
from shepherding.algorithms import UNREAD_VALUES, reads

# Columns that may be named once above a table when they hold one value: the cell keys,
# the parameters and the trial count (never a measured column, even if constant).
DESCRIPTIVE = (
    *CELL_KEYS,
    *PARAM_COLUMNS,
    "baseline",
    "alpha_proposed",
    "alpha_baseline",
    "n_trials",
)


@dataclass(frozen=True)
class Section:
    title: str
    constants: dict  # column -> text, the same in every row
    table: pd.DataFrame  # the varying columns only


def sections(table: pd.DataFrame) -> list[Section]:
    """``table`` (summary or paired) split by study, each part compacted."""
    if table.empty:
        return [Section("All cells", {}, table)]
    table = _blank_unread(table)
    studies = _departures(table)
    groups = _merge(sorted(set(studies), key=_order))
    parts = []
    for group in groups:
        rows = table[[s <= group and (bool(s) or not group) for s in studies]]
        if group:
            names = sorted(group, key=_order_of)
            verb = "differs" if len(names) == 1 else "differ"
            title = f"Cells where {', '.join(names)} {verb} from the paper's"
        else:
            title = "Cells at the paper's values of every varied parameter"
        parts.append(_compact(title, rows))
    return parts


def _blank_unread(table: pd.DataFrame) -> pd.DataFrame:
    """Each parameter only some algorithms read (alpha, theta, the OTS pair) left blank on
    the rows of algorithms that do not read it."""
    if "algo" not in table:
        return table
    for column in UNREAD_VALUES:
        if column in table:
            read = table["algo"].map(lambda algo, c=column: c in reads(algo)).astype(bool)
            table = table.assign(**{column: table[column].where(read)})
    return table


def _departures(table: pd.DataFrame) -> list[frozenset]:
    """Per row, the parameter columns whose value is not the paper's."""
    params = {c: PAPER[c] for c in PARAM_COLUMNS if c in table}
    if "alpha_proposed" in table:
        params["alpha_proposed"] = PAPER["alpha"]
    differs = pd.DataFrame(
        {c: table[c].notna() & (table[c] != v) for c, v in params.items()}, index=table.index
    )
    return [frozenset(c for c in differs.columns if row[c]) for _, row in differs.iterrows()]


def _merge(studies: list[frozenset]) -> list[frozenset]:
    """Unions of the studies that share a parameter (the empty one stays alone), in order."""
    groups: list[frozenset] = []
    for study in studies:
        touching = [g for g in groups if g & study]
        if not study:
            groups.append(study)
            continue
        merged = frozenset(study.union(*touching))
        groups = [g for g in groups if g not in touching]
        groups.append(merged)
    return sorted(groups, key=_order)


def _order_of(column: str) -> int:
    names = [*PARAM_COLUMNS, "alpha_proposed"]
    return names.index(column) if column in names else len(names)


def _order(study: frozenset) -> tuple:
    return (len(study) > 0, sorted(_order_of(c) for c in study))


def _compact(title: str, rows: pd.DataFrame) -> Section:
    constants, keep = {}, []
    for column in rows.columns:
        partial = column in UNREAD_VALUES and "algo" in rows
        values = rows[column].dropna().unique() if partial else rows[column].unique()
        if column in DESCRIPTIVE and len(values) <= 1 and len(rows) > 1:
            if len(values):
                constants[column] = _text(values[0]) + (_readers(rows, column) if partial else "")
        else:
            keep.append(column)
    return Section(title, constants, rows[keep].reset_index(drop=True))


def _readers(rows: pd.DataFrame, column: str) -> str:
    """ " (read by fat_occ only)", naming the algorithms among ``rows`` that read it."""
    readers = [a for a in dict.fromkeys(rows["algo"]) if column in reads(a)]
    return f" (read by {', '.join(readers)} only)" if len(readers) < rows["algo"].nunique() else ""


def _text(value) -> str:
    if isinstance(value, float | np.floating):
        return f"{value:g}"
    return str(value)
