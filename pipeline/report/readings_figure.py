"""readings.png: one row per reading, one panel per deciding number of the paper's three
claims, each with its 95% interval and coloured by the claim's verdict; our reading is
the shaded row. Drawn from the table of :func:`pipeline.report.readings.claims`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

from pipeline.report.figures import DPI
from pipeline.report.readings import (
    FAILS,
    HOLDS,
    INCOMPLETE,
    PARTLY,
    PROPOSED,
    READINGS,
    SUCCESS_FLOOR,
)

VERDICT_COLOURS = {HOLDS: "#2ca02c", PARTLY: "#ff7f0e", FAILS: "#d62728", INCOMPLETE: "#8c8c8c"}
PATTERN_MARKERS = {
    "bottom_left": "o",
    "top_right": "s",
    "surrounding": "D",
    "ring_bottom_left": "o",
    "ring_top_right": "s",
}
PANELS = (  # (claim, quantity, title, x label)
    (1, "success_worst", "(1) worst cell's success, proposed", "success rate"),
    (2, "time_gap_smallest", "(2) smallest time gap", "baseline − proposed (steps)"),
    (2, "path_gap_smallest", "(2) smallest path gap", "baseline − proposed (distance)"),
    (3, "time", "(3) proposed time, M = 1 → 10", "time (steps, log)"),
    (3, "path", "(3) proposed path, M = 1 → 10", "path per shepherd (log)"),
)


def draw(table: pd.DataFrame, path: Path) -> None:
    with sns.axes_style("whitegrid"), sns.plotting_context("notebook", font_scale=0.8):
        fig = Figure(figsize=(15, 1.3 + 0.5 * len(READINGS)), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, len(PANELS), sharey=True)
        for ax, (claim, quantity, title, xlabel) in zip(axes, PANELS, strict=True):
            rows = table[(table["claim"] == claim) & (table["quantity"] == quantity)]
            for y, reading in enumerate(READINGS):
                mine = rows[rows["reading"] == reading.name]
                if y == 0:
                    ax.axhspan(-0.45, 0.45, color="#fff3c4", zorder=0)
                if mine.empty:
                    ax.text(0.5, y, "no trials", transform=ax.get_yaxis_transform(), ha="center",
                            va="center", color="#8c8c8c", fontsize=8)  # fmt: skip
                    continue
                if claim == 3:
                    _fall(ax, y, mine[mine["algo"] == PROPOSED])
                else:
                    _point(ax, y, mine.iloc[0])
                    _share(ax, y, table, reading.name, quantity)
            _axis(ax, claim, quantity, title, xlabel)
        axes[0].set_yticks(range(len(READINGS)), [r.name for r in READINGS])
        axes[0].set_ylim(len(READINGS) - 0.5, -0.5)
        handles = [Line2D([], [], color=c, marker="o", linestyle="", label=v)
                   for v, c in VERDICT_COLOURS.items()]  # fmt: skip
        handles += [
            Line2D([], [], color="k", marker="o", fillstyle="none", linestyle="", label="M = 1"),
            Line2D([], [], color="k", marker="o", linestyle="", label="M = 10"),
        ]
        handles += [
            Line2D([], [], color="k", marker=m, linestyle="", markersize=4, label=label)
            for label, m in (
                ("(ring_)bottom_left", "o"),
                ("(ring_)top_right", "s"),
                ("surrounding", "D"),
            )
        ]
        fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), frameon=False)
        fig.suptitle(
            "Do the paper's claims survive its ambiguities? (95% intervals; colour: the "
            "claim's verdict; shaded: our reading; criteria in readings.md)"
        )
        fig.savefig(path, dpi=DPI, bbox_inches="tight")


def _point(ax, y: float, x) -> None:
    colour = VERDICT_COLOURS[x.verdict]
    err = None if np.isnan(x.lo) else [[x.value - x.lo], [x.hi - x.value]]
    ax.errorbar(x.value, y, xerr=err, color=colour, marker="o", capsize=3, linewidth=1.4)


def _share(ax, y: float, table: pd.DataFrame, reading: str, quantity: str) -> None:
    """Beside a claim-2 gap, how many cells are ahead: e.g. "36/36 quicker"."""
    if quantity == "success_worst":
        return
    measure, word = ("time", "quicker") if quantity.startswith("time") else ("path", "shorter")
    share = table[(table["reading"] == reading) & (table["quantity"] == f"{measure}_share_{word}")]
    x = share.iloc[0]
    ax.text(0.98, y - 0.22, f"{round(x.value * x.n):.0f}/{x.n:.0f} {word}", ha="right",
            va="center", fontsize=7, transform=ax.get_yaxis_transform())  # fmt: skip


def _fall(ax, y: float, rows: pd.DataFrame) -> None:
    """Per placement a short sub-row: M = 1 hollow, M = 10 filled, joined by a line."""
    patterns = list(dict.fromkeys(rows["pattern"]))
    for i, pattern in enumerate(patterns):
        at = y + (i - (len(patterns) - 1) / 2) * 0.25
        cell = rows[rows["pattern"] == pattern].set_index("M")
        colour = VERDICT_COLOURS[rows["verdict"].iloc[0]]
        marker = PATTERN_MARKERS.get(pattern, "o")
        ends = [M for M in (1, 10) if M in cell.index and not np.isnan(cell.loc[M, "value"])]
        if len(ends) == 2:
            ax.plot(cell.loc[ends, "value"], [at, at], color=colour, linewidth=0.8)
        for M in ends:
            x = cell.loc[M]
            err = None if np.isnan(x.lo) else [[x.value - x.lo], [x.hi - x.value]]
            ax.errorbar(x.value, at, xerr=err, color=colour, marker=marker, markersize=4,
                        fillstyle="none" if M == 1 else "full", capsize=2, linewidth=1)  # fmt: skip


def _axis(ax, claim: int, quantity: str, title: str, xlabel: str) -> None:
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    if claim == 1:
        ax.axvline(SUCCESS_FLOOR, color="#555", linestyle="--", linewidth=0.8)
        ax.set_xlim(right=1.01)
    elif claim == 2:
        ax.axvline(0, color="#555", linestyle="--", linewidth=0.8)
    else:
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(subs=(1, 2, 5)))
        ax.xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(axis="y", visible=False)
