"""index.html: the report as one page a reader opens from disk or publishes as it is.

The summary and paired tables (one per study, :mod:`pipeline.report.sections`), every
figure the build wrote with its note from summary.md, and the animations of
:mod:`pipeline.report.gallery`. Rendered from ``templates/index.html`` with jinja2
(autoescaped); every link is relative, CSS is inline and there is no script.
"""

from __future__ import annotations

import re
from itertools import groupby
from pathlib import Path

import jinja2
import pandas as pd

from pipeline.report.figures import LABELS
from pipeline.report.gallery import Clip
from pipeline.report.gallery import M as CLIPS_M
from pipeline.report.markdown import HEADERS, format_cell
from pipeline.report.sections import sections

TEMPLATES = Path(__file__).with_name("templates")
NOTE = re.compile(r"- `([^`]+\.png)`: (.*)", re.DOTALL)


def render(info: dict, summary: pd.DataFrame, paired: pd.DataFrame, files, clips) -> str:
    """The page's HTML. ``info`` is summary.md's (root, counts, filter, figure notes);
    the figures listed are the PNG ``files`` of the build, in the order of their notes."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )
    return env.get_template("index.html").render(
        n_trials=info["n_trials"],
        root=info["root"],
        filter=info["filter"],
        versions=info["versions"],
        damaged=len(info["damaged"]),
        summary=[_table(s) for s in sections(summary)],
        paired=[_table(s) for s in sections(paired)] if len(paired) else [],
        figures=figures(files, info["figures"]),
        clips=_by_algo(clips),
        clips_M=CLIPS_M,
        readings="readings.md" in files,
    )


def figures(files, notes: list[str]) -> list[dict]:
    """Every top-level PNG among ``files``: {file, caption}, in the order summary.md's
    notes name them (the rest after, by name); the caption is the note's first paragraph."""
    captions = {}
    for note in notes:
        found = NOTE.match(note.strip())
        if found:
            captions[found[1]] = found[2].split("\n\n")[0].replace("`", "").strip()
    files = sorted(f for f in files if f.endswith(".png") and "/" not in f)
    order = {name: i for i, name in enumerate(captions)}
    files.sort(key=lambda f: (order.get(f, len(order)), f))
    return [{"file": f, "caption": captions.get(f, "")} for f in files]


def _table(section) -> dict:
    table = section.table
    kinds = [
        "num" if pd.api.types.is_numeric_dtype(table[c]) and c != "M" else "text"
        for c in table.columns
    ]
    rows = [
        [format_cell(c, v) for c, v in zip(table.columns, row, strict=True)]
        for row in table.itertuples(index=False)
    ]
    return {
        "title": section.title,
        "constants": section.constants,
        "header": [HEADERS.get(c, c) for c in table.columns],
        "kinds": kinds,
        "rows": rows,
    }


def _by_algo(clips: list[Clip]) -> list:
    """[(algo, [(pattern, [clips])])] in the order given."""
    return [
        (LABELS.get(algo, algo), [(p, list(c)) for p, c in groupby(rows, key=lambda c: c.pattern)])
        for algo, rows in groupby(clips, key=lambda c: c.algo)
    ]
