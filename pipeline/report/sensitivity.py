"""The report's sensitivity section: the indices of every study stored under results_dir
(:mod:`pipeline.sensitivity`), rebuilt from its stored design and stored trials alone.

Writes ``sensitivity.csv`` (per study, placement, output measure and factor: Sobol' S1 and
ST with SALib's 95% bootstrap intervals, or Morris mu* with its interval, mu and sigma;
and the share of the measure's trial-to-trial variance that is the flock's randomness),
``sensitivity_s2.csv`` (Sobol' S2 per factor pair, second-order designs) and a figure per
method, ``sensitivity.png`` (Sobol') / ``sensitivity_morris.png``. A study's trials are
analysed here only, not as cells of the summary tables (thousands of one-point cells).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import seaborn as sns
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from pipeline.report.figures import DPI, PLACEMENTS
from pipeline.report.markdown import markdown_table
from pipeline.sensitivity import (
    MEASURES,
    Study,
    analysis_seed,
    indices,
    point_outputs,
    seed_share,
    stored_studies,
    study_trials,
    time_to_success,
)
from shepherding import PATTERNS, Params

FIGURES = {"sobol": "sensitivity.png", "morris": "sensitivity_morris.png"}
LABELS = {
    "success_rate": "success rate",
    "completion_time": "completion time (RMST, steps)",
    "path_length": "path length per shepherd",
}
# Per method: (the index the bars sort by, its partner drawn beside it).
BARS = {"sobol": ("ST", "S1"), "morris": ("mu_star", "sigma")}
COLUMNS = (
    "study",
    "method",
    "algo",
    "M",
    "pattern",
    "measure",
    "factor",
    "S1",
    "S1_lo",
    "S1_hi",
    "ST",
    "ST_lo",
    "ST_hi",
    "mu_star",
    "mu_star_lo",
    "mu_star_hi",
    "mu",
    "sigma",
    "seed_share",
    "base_samples",
    "seeds_per_point",
    "n_points",
)


def section(trials: pd.DataFrame, results_dir, out, progress) -> tuple[pd.DataFrame, list]:
    """Analyse every stored study whose trials are all among ``trials`` (per placement);
    write the tables and figures. Returns (the trials that belong to no study, summary.md's
    notes)."""
    studies, problems = stored_studies(results_dir)
    for problem in problems:
        print(f"warning: {problem}", file=sys.stderr)
    if not studies:
        return trials, ["- `sensitivity.csv`: not made: no sensitivity study stored.\n"]
    used = pd.Series(False, index=trials.index)
    analyses, missing = [], []
    for study, design in studies:
        progress(f"matching the {study.n_trials} trials of sensitivity study {study.folder_name}")
        mine = trials[(trials["algo"] == study.algo) & (trials["M"] == study.M)]
        matched = study_trials(study, design, mine)
        used |= trials["trial_key"].isin(matched["trial_key"])
        for pattern in study.patterns:
            rows = matched[matched["pattern"] == pattern]
            expected = study.n_points * study.seeds_per_point
            if len(rows) == expected:
                analyses.append((study, design, pattern, rows))
            else:
                missing.append((study, pattern, len(rows), expected))
    order = {p: i for i, p in enumerate(PATTERNS)}
    analyses.sort(key=lambda a: (a[0].method, a[0].algo, a[0].M, order[a[2]], a[0].id))
    progress(f"computing sensitivity indices of {len(analyses)} analyses")
    first, pairs = _tables(analyses)
    first.to_csv(out.path("sensitivity.csv"), index=False)
    pairs.to_csv(out.path("sensitivity_s2.csv"), index=False)
    notes = [_note(first, pairs, missing)]
    for method, name in FIGURES.items():
        shown = _figure_study(analyses, method)
        if shown:
            progress(f"drawing {name}")
            draw(shown, first, out.path(name))
            notes.append(_figure_note(name, shown))
    return trials[~used.to_numpy()], notes


def _tables(analyses) -> tuple[pd.DataFrame, pd.DataFrame]:
    firsts, pairs = [], []
    for study, design, pattern, rows in analyses:
        outputs = point_outputs(rows, by=["point"]).reindex(range(study.n_points))
        shares = seed_share(rows)
        about = {
            "study": study.id,
            "method": study.method,
            "algo": study.algo,
            "M": study.M,
            "pattern": pattern,
        }
        for measure in MEASURES:
            seed = analysis_seed(study, pattern, measure)
            per_factor, per_pair = indices(study, design, outputs[measure].to_numpy(), seed)
            about_measure = {**about, "measure": measure}
            firsts.append(
                per_factor.assign(
                    **about_measure,
                    seed_share=shares[measure],
                    base_samples=study.base_samples,
                    seeds_per_point=study.seeds_per_point,
                    n_points=study.n_points,
                )
            )
            if per_pair is not None:
                pairs.append(per_pair.assign(**about_measure))
    first = pd.concat(firsts, ignore_index=True) if firsts else pd.DataFrame()
    for name in ("S1", "ST", "mu_star"):
        if f"{name}_conf" in first:
            first[f"{name}_lo"] = first[name] - first[f"{name}_conf"]
            first[f"{name}_hi"] = first[name] + first[f"{name}_conf"]
    first = first.reindex(columns=list(COLUMNS))
    pair_columns = ["study", "method", "algo", "M", "pattern", "measure", "factor_1", "factor_2"]
    pair = pd.concat(pairs, ignore_index=True) if pairs else pd.DataFrame()
    return first, pair.reindex(columns=[*pair_columns, "S2", "S2_conf"])


def _figure_study(analyses, method: str) -> list:
    """The analyses of one study per M for the figure (in the order given): among the
    stored studies of ``method`` that differ only in M, the family with the most analysed
    trials."""
    families = {}
    for item in analyses:
        study = item[0]
        if study.method == method:
            key = json.dumps({k: v for k, v in study.record().items() if k != "M"}, sort_keys=True)
            families.setdefault(key, []).append(item)
    if not families:
        return []
    return max(families.values(), key=lambda items: sum(len(i[3]) for i in items))


def draw(shown: list, first: pd.DataFrame, path: Path) -> None:
    """Rows: M x placement. Per output measure, bars of the factors (sorted by ST, or mu*)
    with their 95% intervals; last, each trial's time to success against the factor that
    matters most for it, coloured by success (where the rule fails)."""
    method = shown[0][0].method
    main, partner = BARS[method]
    with sns.axes_style("whitegrid"), sns.plotting_context("notebook"):
        fig = Figure(figsize=(19, 3.3 * len(shown) + 1.2), layout="constrained")
        FigureCanvasAgg(fig)
        axes = fig.subplots(len(shown), len(MEASURES) + 1, squeeze=False)
        for row, (study, _, pattern, trials) in enumerate(shown):
            cell = first[(first["study"] == study.id) & (first["pattern"] == pattern)]
            where = f"M = {study.M}, {PLACEMENTS[pattern]}"
            for col, measure in enumerate(MEASURES):
                bars = cell[cell["measure"] == measure]
                _bars(axes[row, col], bars, main, partner, f"{where}: {LABELS[measure]}")
            time = cell[cell["measure"] == "completion_time"]
            _scatter(axes[row, -1], study, trials, time, main, where)
        what = (
            "Sobol' first-order S1 and total-order ST"
            if method == "sobol"
            else "Morris mu* (mean |elementary effect|) and sigma"
        )
        first_study = shown[0][0]
        fig.suptitle(
            f"Global sensitivity of {first_study.algo}: {what}, 95% bootstrap intervals "
            f"(SALib), factors sorted by {main}; base {first_study.base_samples}, "
            f"{first_study.n_points} points x {first_study.seeds_per_point} seeds a placement",
            fontsize=12,
        )
        fig.savefig(path, dpi=DPI)  # constrained layout: no second, "tight" pass


def _bars(ax, bars: pd.DataFrame, main: str, partner: str, title: str) -> None:
    bars = bars.sort_values(main, ascending=False, na_position="last", kind="stable")
    x = np.arange(len(bars))
    for offset, name, colour in ((-0.2, partner, "#9ecae1"), (0.2, main, "#08519c")):
        values = bars[name].to_numpy(float)
        lo, hi = bars.get(f"{name}_lo"), bars.get(f"{name}_hi")
        err = None
        if lo is not None and lo.notna().any():
            err = np.vstack([values - lo.to_numpy(float), hi.to_numpy(float) - values])
        ax.bar(x + offset, values, 0.4, yerr=err, color=colour, label=name, capsize=2)
    ax.set_xticks(x, bars["factor"], rotation=45, fontsize=9)
    ax.axhline(0, color="black", linewidth=0.6)
    ax.set_title(title, fontsize=10)
    if bars[main].isna().all():
        ax.text(0.5, 0.5, "constant output: no variance", transform=ax.transAxes, ha="center")
    ax.legend(fontsize=8, loc="upper right")


def _scatter(ax, study: Study, trials: pd.DataFrame, time: pd.DataFrame, main, where) -> None:
    ranked = time.dropna(subset=[main]).sort_values(main, ascending=False, kind="stable")
    factor = ranked["factor"].iloc[0] if len(ranked) else study.names[0]
    won = trials["success"].to_numpy(bool)
    steps = time_to_success(trials)
    x = trials[factor].to_numpy()
    kinds = ((won, "#1f77b4", 3, "success"), (~won, "#d62728", 9, "failure"))
    for mask, colour, size, label in kinds:
        ax.scatter(
            x[mask],
            steps[mask],
            s=size,
            alpha=0.4,
            color=colour,
            linewidths=0,
            label=f"{label} ({mask.sum()} trials)",
            rasterized=True,
        )
    paper = getattr(Params(), factor)
    ax.axvline(paper, color="black", linestyle="--", linewidth=1, label="paper's value")
    ax.set_xlabel(factor)
    ax.set_ylabel("time to success (steps; failures at max_steps)", fontsize=9)
    ax.set_title(f"{where}: most influential on time", fontsize=10)
    ax.legend(fontsize=8, loc="upper right", markerscale=4)


def _note(first: pd.DataFrame, pairs: pd.DataFrame, missing: list) -> str:
    """summary.md's sensitivity section: what was analysed, the top factors, what is missing."""
    lines = [
        "- `sensitivity.csv`: per stored sensitivity study, placement and output measure "
        "(success rate; completion time as the restricted mean time to success up to "
        "max_steps, defined at every design point; mean path length over all trials), each "
        "factor's Sobol' S1 and ST (or Morris mu*, mu, sigma) with SALib's 95% bootstrap "
        "intervals (index -/+ 1.96 bootstrap standard errors), and `seed_share`: the share "
        "of the measure's trial-to-trial variance that lies between seeds at one design "
        "point (the flock's randomness) rather than between points. "
        f"`sensitivity_s2.csv`: Sobol' S2 per factor pair ({len(pairs)} rows). "
        "These trials are not cells of the summary tables.\n"
    ]
    if len(first):
        lines.append("\n" + markdown_table(_ranking(first)))
    for study, pattern, have, want in missing:
        lines.append(
            f"- sensitivity study `{study.folder_name}`, {pattern}: {have} of {want} trials "
            "stored (or matching the filter): not analysed; rerun the study's command to "
            "finish it.\n"
        )
    return "\n".join(lines)


def _ranking(first: pd.DataFrame) -> pd.DataFrame:
    """Per analysis and measure: the three factors with the largest ST (or mu*)."""
    rows = []
    keys = ["study", "method", "M", "pattern", "measure"]
    for values, cell in first.groupby(keys, sort=False):
        main = BARS[values[1]][0]
        top = cell.dropna(subset=[main]).sort_values(main, ascending=False, kind="stable")
        ranked = ", ".join(f"{r.factor} {getattr(r, main):.2f}" for r in top.head(3).itertuples())
        share = cell["seed_share"].iloc[0]
        rows.append([*values, f"{main}: {ranked or '(constant)'}", share])
    return pd.DataFrame(rows, columns=[*keys, "largest", "seed_share"])


def _figure_note(name: str, shown: list) -> str:
    study = shown[0][0]
    Ms = ", ".join(str(m) for m in sorted({s.M for s, *_ in shown}))
    return (
        f"- `{name}`: study `{study.method}-{study.algo}` (base {study.base_samples}, "
        f"{study.seeds_per_point} seeds a point) at M = {Ms}; rows: M x placement.\n"
    )
