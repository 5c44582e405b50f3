"""Build every output of the report from the stored trials already read and filtered."""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

from pipeline.report import figures
from pipeline.report.markdown import markdown_table, render
from pipeline.report.select import (
    ABLATION_AXES,
    at_setting,
    choose_ablation_m,
    choose_fig1_m,
    departures,
    figure_setting,
    quickest,
)
from pipeline.report.studies import studies
from pipeline.report.survival import km_curves
from pipeline.report.tables import PROPOSED, ordered, paired, summarise, varying_params
from pipeline.report.trajectories import replay
from pipeline.store import trials_root
from shepherding import ALGORITHMS, PATTERNS

SETTING_RULE = (
    "Figures show the latest model version and, for each parameter that varies among the "
    "trials, one value: the paper's if stored, else the most common (alpha per algorithm: "
    "1 for proposed, 0 for the baselines, which ignore it). The tables keep every cell.\n"
)


def build(trials: pd.DataFrame, damaged: list[Path], options, progress) -> None:
    """Write the tables, figures and summary.md into ``options.out_dir``."""
    out = Path(options.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    progress(f"summarising {len(trials)} trials")
    summary, pairs = summarise(trials), paired(trials)
    summary.to_csv(out / "summary.csv", index=False)
    pairs.to_csv(out / "paired.csv", index=False)
    setting = figure_setting(trials)
    shown = at_setting(trials, setting)
    note = f"model_version {shown['model_version'].max()}; parameters: {departures(shown)}"
    progress("drawing fig2_performance.png")
    figures.fig2_performance(at_setting(summary, setting), out / "fig2_performance.png", note)
    notes = [
        SETTING_RULE,
        f"- `fig2_performance.png`: {note}.\n",
        _fig1(trials, shown, options.fig1_M, out, progress),
        _ablation(summary, trials, setting, options.ablation_M, out, progress),
        _time_to_success(at_setting(summary, setting), shown, note, out, progress),
        *studies(summary, trials, setting, out, progress),
    ]
    info = {
        "root": trials_root(options.results_dir),
        "n_trials": len(trials),
        "filter": f"filter: {options.filter_text()}",
        "versions": ", ".join(map(str, sorted(trials["model_version"].unique()))),
        "damaged": damaged,
        "varying": varying_params(trials),
        "figures": notes,
    }
    (out / "summary.md").write_text(render(info, summary, pairs), encoding="utf-8")


def _fig1(trials, shown, requested, out: Path, progress) -> str:
    """Re-simulate the quickest successful trial per placement x algorithm and draw them."""
    M = choose_fig1_m(trials, requested)
    chosen = quickest(shown[shown["M"] == M])
    progress(f"re-simulating {len(chosen)} quickest trials for fig1_trajectories.png (M={M})")
    replays, rows = {}, []
    for _, row in chosen.iterrows():
        rep = replay(row)
        replays[(rep.pattern, rep.algo)] = rep
        if not rep.matches:
            print(
                f"warning: re-simulating algo={rep.algo} pattern={rep.pattern} M={M} "
                f"seed={rep.seed} gave success={rep.success} steps={rep.steps}, but the "
                f"store says success at steps={rep.stored_steps}",
                file=sys.stderr,
            )
        rows.append(
            [
                rep.algo,
                rep.pattern,
                M,
                rep.seed,
                rep.stored_steps,
                rep.steps,
                "yes" if rep.matches else "**no**",
            ]
        )
    patterns = [p for p in PATTERNS if p in set(trials["pattern"])]
    algos = [a for a in ALGORITHMS if a in set(trials["algo"])]
    first = shown.iloc[0]
    goal = (first["goal_x"], first["goal_y"])
    target = out / "fig1_trajectories.png"
    figures.fig1_trajectories(replays, patterns, algos, goal, first["goal_radius"], M, target)
    columns = ["algo", "pattern", "M", "seed", "stored steps", "re-run steps", "reproduced"]
    table = ordered(pd.DataFrame(rows, columns=columns), ["pattern", "algo"])
    return (
        f"- `fig1_trajectories.png`: M = {M} (`fig1_M=`; default the largest stored M <= 5), "
        "same parameters as Fig. 2; per placement x algorithm the quickest successful trial "
        "(fewest steps, lowest seed on ties), re-simulated from its stored seed and "
        f"parameters (stopping at its stored steps):\n\n{markdown_table(table)}"
    )


def _time_to_success(summary, shown, note: str, out: Path, progress) -> str:
    """Kaplan-Meier curves at the M of Fig. 1's default rule, and RMST against M."""
    M = choose_fig1_m(shown, None)
    progress(f"drawing time_to_success.png (M={M})")
    curves = km_curves(shown[shown["M"] == M])
    figures.time_to_success(curves, summary, M, out / "time_to_success.png", note)
    return (
        f"- `time_to_success.png`: Kaplan-Meier fraction of trials still running at M = {M} "
        f"(the largest stored M <= 5), and RMST against M; same trials as Fig. 2 ({note}).\n"
    )


def _ablation(summary, trials, setting, requested, out: Path, progress) -> str:
    """Heatmaps over alpha x d4 for the proposed rule, when both vary; else no file."""
    target = out / "ablation.png"
    proposed = at_setting(trials[trials["algo"] == PROPOSED], setting, free=ABLATION_AXES)
    M = choose_ablation_m(proposed, requested)
    if M is None:
        target.unlink(missing_ok=True)
        return "- `ablation.png`: not made: no M has proposed trials varying both alpha and d4.\n"
    progress(f"drawing ablation.png (M={M})")
    cells = summary[(summary["algo"] == PROPOSED) & (summary["M"] == M)]
    cells = at_setting(cells, setting, free=ABLATION_AXES)
    shown = proposed[proposed["M"] == M]
    note = (
        f"model_version {shown['model_version'].max()}; other parameters: "
        f"{departures(shown, skip=ABLATION_AXES)}"
    )
    figures.ablation(cells, target, M, note)
    return (
        f"- `ablation.png`: proposed rule, M = {M} (`ablation_M=`; default the M with the most "
        f"alpha x d4 pairs), {note}.\n"
    )
