"""The report's figures, drawn from the summary table (and Fig. 1's re-run trajectories).

seaborn styling on the Agg backend, PNG with ``bbox_inches="tight"``. Every algorithm
keeps one colour, marker and line style across figures; OTS-Strombom, our addition to
the paper's baselines, is dashed and labelled "(ours)".
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pipeline.report.tables import value_column
from shepherding import PATTERNS, placement
from shepherding.algorithms import order, style
from shepherding.drawing import legend_handles, plot_trial
from shepherding.results import RATE, metric, summarised


class _ByAlgorithm(dict):
    """algorithm -> one part of its style, from the algorithm table (plug-ins included)."""

    def __init__(self, part: str, convert=lambda value: value):
        super().__init__()
        self.part, self.convert = part, convert

    def __missing__(self, algo: str):
        return self.convert(style(algo)[self.part])


LABELS, COLOURS, MARKERS = _ByAlgorithm("label"), _ByAlgorithm("colour"), _ByAlgorithm("marker")
LINESTYLES = _ByAlgorithm("dashed", lambda dashed: (0, (5, 2.5)) if dashed else "-")
PLACEMENTS = {name: row.label for name, row in placement.PLACEMENTS.items()}
DPI = 120


def _present(values, order) -> list[str]:
    return [v for v in order if v in set(values)]


def _line_style(algo: str) -> dict:
    return {
        "color": COLOURS[algo],
        "linestyle": LINESTYLES[algo],
        "marker": MARKERS[algo],
        "markersize": 4,
        "linewidth": 1.6,
        "label": LABELS[algo],
    }


def _band(ax, x, lo, hi, algo: str) -> None:
    """A light interval band with thin edges, so overlapping bands stay readable."""
    colour = COLOURS[algo]
    ax.fill_between(x, lo, hi, color=colour, alpha=0.08, linewidth=0)
    for edge in (lo, hi):
        ax.plot(x, edge, color=colour, linewidth=0.7, alpha=0.7, linestyle=LINESTYLES[algo])


def _legend_handles(algos: list[str]) -> list[Line2D]:
    return [Line2D([], [], **_line_style(a)) for a in algos]


def _styled(style: str):
    """Run a drawing function under a seaborn style, without changing global settings."""

    def wrap(draw):
        @functools.wraps(draw)
        def styled(*args, **kwargs):
            with sns.axes_style(style), sns.plotting_context("notebook"):
                return draw(*args, **kwargs)

        return styled

    return wrap


def _figure(nrows: int, ncols: int, figsize, **kwargs):
    """A Figure on the Agg canvas (no pyplot, no global backend) and its axes [nrows, ncols]."""
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(nrows, ncols, squeeze=False, **kwargs)


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")


@_styled("whitegrid")
def fig2_performance(summary: pd.DataFrame, path: Path, note: str) -> None:
    """The paper's Fig. 2: rows = placements; one panel per summarised metric (success
    rate with its Wilson band; completion time and path length with bootstrap bands,
    successful trials only) against M per algorithm."""
    patterns = _present(summary["pattern"], PATTERNS)
    algos = order(summary["algo"])
    Ms = sorted(summary["M"].unique())
    metrics = summarised()
    size = (14 * len(metrics) / 3, 3.4 * len(patterns) + 1)
    fig, axes = _figure(len(patterns), len(metrics), size, sharex=True)
    for i, pattern in enumerate(patterns):
        rows = summary[summary["pattern"] == pattern]
        for j, m in enumerate(metrics):
            ax = axes[i, j]
            for algo in algos:
                line = rows[rows["algo"] == algo].sort_values("M")
                ax.plot(line["M"], line[value_column(m)], **_line_style(algo))
                _band(ax, line["M"], line[f"{m.column}_lo"], line[f"{m.column}_hi"], algo)
            ax.set_title(f"{PLACEMENTS[pattern]}: {m.label}", fontsize=11)
            ax.set_ylabel(m.axis, fontsize=9)
            ax.set_xlabel("number of shepherds M" if i == len(patterns) - 1 else "")
            ax.set_xticks(Ms)
            if m.summary == RATE:
                ax.set_ylim(-0.03, 1.03)
    fig.legend(handles=_legend_handles(algos), loc="outside lower center", ncol=len(algos))
    fig.suptitle(
        f"Performance against the number of shepherds M (paper's Fig. 2)\n{note}\n"
        "Bands: 95% Wilson interval (success rate); 95% percentile bootstrap interval of "
        "the mean over successful trials (time, path), edged in the line's colour.",
        fontsize=13,
    )
    _save(fig, path)


@_styled("white")
def fig1_trajectories(replays: dict, patterns: list[str], algos: list[str], M: int, path: Path):
    """The paper's Fig. 1: rows = placements, columns = algorithms, each panel the quickest
    successful trial (``replays[(pattern, algo)]``, a Replay or None) drawn by
    :func:`shepherding.plot_trial`, all panels on the same scale."""
    size = (3.2 * len(algos), 3.2 * len(patterns) + 0.8)
    fig, axes = _figure(len(patterns), len(algos), size, sharex=True, sharey=True)
    limits = []
    for i, pattern in enumerate(patterns):
        for j, algo in enumerate(algos):
            ax, rep = axes[i, j], replays.get((pattern, algo))
            if rep is None:
                ax.text(
                    0.5,
                    0.5,
                    "no success",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    fontsize=12,
                    color="0.3",
                )
            else:
                plot_trial(rep.result, ax, legend=False)
                limits.append((ax.get_xlim(), ax.get_ylim()))
                if not rep.matches:
                    ax.text(
                        0.97,
                        0.12,
                        f"stored: {rep.stored_steps} steps",
                        transform=ax.transAxes,
                        ha="right",
                        fontsize=9,
                        color="darkorange",
                    )
            if i == 0:
                ax.set_title(LABELS[algo], color=COLOURS[algo], fontsize=12, fontweight="bold")
            if j == 0:
                ax.set_ylabel(f"{PLACEMENTS[pattern]}\ny", fontsize=11)
            if i == len(patterns) - 1:
                ax.set_xlabel("x")
    if limits:
        xs, ys = np.array([x for x, _ in limits]), np.array([y for _, y in limits])
        axes[0, 0].set_xlim(xs[:, 0].min(), xs[:, 1].max())
        axes[0, 0].set_ylim(ys[:, 0].min(), ys[:, 1].max())
    for ax in axes.flat:
        ax.set_aspect("equal", adjustable="box")
    fig.legend(handles=legend_handles(), loc="outside lower center", ncol=7, fontsize=9)
    fig.suptitle(
        f"Quickest successful trial per placement and algorithm (paper's Fig. 1), M = {M}.\n"
        "Corner of each panel: the number of steps that trial took to bring every sheep into "
        "the goal.",
        fontsize=12,
    )
    _save(fig, path)


ABLATION_METRICS = (metric("success"), metric("steps"))


@_styled("white")
def ablation(summary: pd.DataFrame, path: Path, M: int, note: str) -> None:
    """Heatmaps over alpha x d4 of the proposed rule's success rate and mean completion
    time, one row per placement (``summary`` holds only the cells to draw)."""
    patterns = _present(summary["pattern"], PATTERNS)
    fig, axes = _figure(len(patterns), 2, (11, 3.8 * len(patterns) + 0.6))
    panels = [_heatmap_panel(m, summary) for m in ABLATION_METRICS]
    for i, pattern in enumerate(patterns):
        rows = summary[summary["pattern"] == pattern]
        for j, (column, fmt, cmap, label, vmin, vmax) in enumerate(panels):
            ax = axes[i, j]
            grid = rows.pivot(index="d4", columns="alpha", values=column)
            sns.heatmap(
                grid,
                annot=True,
                fmt=fmt,
                cmap=cmap,
                vmin=vmin,
                vmax=vmax,
                ax=ax,
                cbar_kws={"label": label},
                linewidths=0.5,
                linecolor="white",
            )
            ax.invert_yaxis()
            ax.set_xlabel("alpha (closeness weight in Eq. 3)")
            ax.set_ylabel("d4 (shepherd repulsion gain)")
            blank = "" if column.endswith("_rate") else " (blank: no success)"
            ax.set_title(f"{PLACEMENTS[pattern]}: {label}{blank}", fontsize=11)
    fig.suptitle(f"Ablation of the proposed rule, M = {M}\n{note}", fontsize=11)
    _save(fig, path)


def _heatmap_panel(m, summary: pd.DataFrame) -> tuple:
    """(column, number format, colour map, label, vmin, vmax) of a metric's heatmap: a
    rate on 0..1, a mean over successes on the range of its cells."""
    column = value_column(m)
    if m.summary == RATE:
        return column, ".2f", "viridis", m.label, 0.0, 1.0
    values = summary[column]
    return column, ".0f", "magma_r", f"mean {m.label} ({m.unit})", values.min(), values.max()


M_LINESTYLES = ("-", (0, (5, 2)), (0, (1, 1.5)), (0, (6, 2, 1, 2)))
M_MARKERS = ("o", "s", "^", "D", "v", "P")
STUDY_METRICS = (metric("success"), metric("steps"))


def _study_style(algo: str, i: int, M: int) -> dict:
    """Colour by algorithm, line style and marker by the i-th M shown."""
    return {
        "color": COLOURS[algo],
        "linestyle": M_LINESTYLES[i % len(M_LINESTYLES)],
        "marker": M_MARKERS[i % len(M_MARKERS)],
        "markersize": 4,
        "linewidth": 1.6,
        "label": f"{LABELS[algo]}, M = {M}",
    }


@_styled("whitegrid")
def study(panels: dict, axis: str, xlabel: str, path: Path, title: str) -> None:
    """A robustness study: rows = placements; per entry of ``panels`` (a heading, e.g.
    resilience's fault mode, -> summary cells) success rate (Wilson band) and completion
    time (bootstrap band, successful trials only) against ``axis``; one line per
    algorithm and M."""
    cells = pd.concat(panels.values())
    patterns = _present(cells["pattern"], PATTERNS)
    algos = order(cells["algo"])
    Ms = sorted(cells["M"].unique())
    ncols = len(STUDY_METRICS) * len(panels)
    fig, axes = _figure(len(patterns), ncols, (5.2 * ncols, 3.4 * len(patterns) + 1.2))
    handles = []
    for p, pattern in enumerate(patterns):
        for c, (heading, rows) in enumerate(panels.items()):
            rows = rows[rows["pattern"] == pattern]
            for j, m in enumerate(STUDY_METRICS):
                ax = axes[p, len(STUDY_METRICS) * c + j]
                for algo in algos:
                    for i, M in enumerate(Ms):
                        line = rows[(rows["algo"] == algo) & (rows["M"] == M)].sort_values(axis)
                        if line.empty:
                            continue
                        style = _study_style(algo, i, M)
                        ax.plot(line[axis], line[value_column(m)], **style)
                        ax.fill_between(
                            line[axis],
                            line[f"{m.column}_lo"],
                            line[f"{m.column}_hi"],
                            color=COLOURS[algo],
                            alpha=0.12,
                            linewidth=0,
                        )
                        if p == c == j == 0:
                            handles.append(Line2D([], [], **style))
                ax.set_title(f"{PLACEMENTS[pattern]}: {m.label}{heading}", fontsize=11)
                ax.set_ylabel(m.axis, fontsize=9)
                ax.set_xlabel(xlabel if p == len(patterns) - 1 else "")
                ax.set_xticks(sorted(cells[axis].unique()))
                if m.summary == RATE:
                    ax.set_ylim(-0.03, 1.03)
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6))
    fig.suptitle(
        f"{title}. Bands: 95% Wilson interval (success rate), 95% percentile bootstrap of "
        "the mean over successful trials (time).",
        fontsize=11,
    )
    _save(fig, path)


@_styled("whitegrid")
def time_to_success(curves: dict, summary: pd.DataFrame, M: int, path: Path, note: str) -> None:
    """Top row: Kaplan-Meier curves S(t) = fraction of trials still running at step t at
    this M, failures censored at max_steps, one per algorithm with its pointwise 95% band
    (``curves``: (pattern, algo) -> SurvivalCurve). Bottom row: RMST (the area under
    each curve) against M with its 95% interval, from the summary cells."""
    patterns = _present(summary["pattern"], PATTERNS)
    algos = order(summary["algo"])
    fig, axes = _figure(2, len(patterns), (14, 7.6))
    for j, pattern in enumerate(patterns):
        top, bottom = axes[0, j], axes[1, j]
        rows = summary[summary["pattern"] == pattern]
        for algo in algos:
            curve = curves.get((pattern, algo))
            if curve is not None:
                top.plot(
                    curve.t,
                    curve.s,
                    drawstyle="steps-post",
                    color=COLOURS[algo],
                    linestyle=LINESTYLES[algo],
                    linewidth=1.4,
                )
                top.fill_between(
                    curve.t, curve.lo, curve.hi, step="post", color=COLOURS[algo], alpha=0.15
                )
            line = rows[rows["algo"] == algo].sort_values("M")
            bottom.plot(line["M"], line["rmst"], **_line_style(algo))
            bottom.fill_between(
                line["M"], line["rmst_lo"], line["rmst_hi"], color=COLOURS[algo], alpha=0.15
            )
        top.set_title(f"{PLACEMENTS[pattern]}, M = {M}: fraction still running", fontsize=11)
        top.set_ylim(-0.02, 1.02)
        top.set_xlabel("step t", fontsize=9)
        bottom.set_title(f"{PLACEMENTS[pattern]}: restricted mean time to success", fontsize=11)
        bottom.set_xlabel("number of shepherds M", fontsize=9)
        bottom.set_xticks(sorted(summary["M"].unique()))
    axes[0, 0].set_ylabel("P(not yet done by step t)", fontsize=9)
    axes[1, 0].set_ylabel("RMST (steps, failures count max_steps)", fontsize=9)
    fig.legend(handles=_legend_handles(algos), loc="outside lower center", ncol=len(algos))
    fig.suptitle(
        "Time to success, failures censored at max_steps. Top: Kaplan-Meier curves with "
        "pointwise 95% bands (log-log, Greenwood). Bottom: RMST = area under the curve up "
        f"to max_steps, 95% bootstrap interval over all trials.\n{note}",
        fontsize=11,
    )
    _save(fig, path)
