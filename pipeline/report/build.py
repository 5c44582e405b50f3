"""Build every output of the report from the stored trials already read and filtered."""

from __future__ import annotations

import hashlib
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.report import figures, gallery, page, readings
from pipeline.report import sensitivity as sensitivity_section
from pipeline.report.markdown import markdown_table, render
from pipeline.report.output import ReportOutput, report_output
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
from pipeline.report.tables import fixed_width, ordered, paired, summarise, varying_params
from pipeline.report.trajectories import replay
from pipeline.store import trials_root
from shepherding import PATTERNS
from shepherding.algorithms import order

SETTING_RULE = (
    "Figures show the latest model version and, for each parameter that varies among the "
    "trials, one value: the paper's if stored, else the most common (a parameter only some "
    "algorithms read, such as alpha, per algorithm that reads it; the others store it at a "
    "fixed value). The tables keep every cell.\n"
)


def build(trials: pd.DataFrame, damaged: list[Path], options, progress) -> None:
    """Write the tables, figures, summary.md, the animations and index.html into
    ``options.out_dir``, as one unit (:mod:`pipeline.report.output`)."""
    covers = {
        "results_dir": str(trials_root(options.results_dir)),
        "filter": options.filter_text(),
        "n_trials": len(trials),
        "trial_keys_sha256": keys_digest(trials["trial_key"]),
        "damaged_files_skipped": len(damaged),
    }
    with report_output(options.out_dir, covers) as out:
        _build(trials, damaged, options, progress, out)


def _build(trials, damaged, options, progress, out: ReportOutput) -> None:
    n_read = len(trials)
    trials, studied = sensitivity_section.section(trials, options.results_dir, out, progress)
    if trials.empty:  # every trial belongs to a sensitivity study
        text = (
            f"# Shepherding report\n\n{n_read} trials, all in sensitivity studies. "
            f"Damaged trial files skipped: {len(damaged)}.\n\n"
        )
        out.write_text("summary.md", text + "\n".join(studied))
        return
    progress(f"summarising {len(trials)} trials")
    with ThreadPoolExecutor(max_workers=1) as pool:  # both tables at once: the bootstrap's
        pairing = pool.submit(paired, trials, options.baseline)  # loops release the GIL
        summary = summarise(trials)
        pairs = pairing.result()
    summary.to_csv(out.path("summary.csv"), index=False)
    pairs.to_csv(out.path("paired.csv"), index=False)
    setting = figure_setting(trials)
    shown = at_setting(trials, setting)
    note = f"model_version {shown['model_version'].max()}; parameters: {departures(shown)}"
    progress("drawing fig2_performance.png")
    figures.fig2_performance(
        at_setting(summary, setting), out.path("fig2_performance.png"), in_words(shown)
    )
    notes = [
        SETTING_RULE,
        f"- `fig2_performance.png`: {note}.\n",
        _fig1(trials, shown, options.fig1_M, out, progress),
        _ablation(summary, trials, setting, options, out, progress),
        _time_to_success(at_setting(summary, setting), shown, note, out, progress),
        *studies(summary, trials, setting, out, progress),
        *readings.section(trials, setting, out, progress),
        *studied,
    ]
    info = {
        "root": trials_root(options.results_dir),
        "n_trials": n_read,
        "filter": f"filter: {options.filter_text()}",
        "versions": ", ".join(map(str, sorted(trials["model_version"].unique()))),
        "damaged": damaged,
        "varying": varying_params(trials),
        "figures": notes,
    }
    out.write_text("summary.md", render(info, summary, pairs))
    clips = gallery.make_clips(shown, Path(options.out_dir), out, progress)
    progress("writing index.html")
    out.write_text("index.html", page.render(info, summary, pairs, list(out.names), clips))


def keys_digest(keys: pd.Series) -> str:
    """SHA-256 of the keys sorted and joined by newlines; sorted as bytes of one width
    when they allow it (:func:`fixed_width`): 0.4 s instead of 1.9 s on 10^6 keys."""
    fixed = fixed_width(keys)
    if fixed is None:
        return hashlib.sha256("\n".join(sorted(keys)).encode()).hexdigest()
    width = fixed.dtype.itemsize
    rows = np.full((len(fixed), width + 1), ord("\n"), np.uint8)
    rows[:, :width] = np.sort(fixed).view(np.uint8).reshape(-1, width)
    return hashlib.sha256(rows.tobytes()[:-1]).hexdigest()


def in_words(shown: pd.DataFrame) -> str:
    """The figure setting of ``shown`` trials as a sentence for a figure's title."""
    words = departures(shown)
    version = f"model version {shown['model_version'].max()}"
    if words == "the paper's values":
        return f"All trials at the paper's parameter values (Section 4.1); {version}."
    changed = words.removeprefix("differs from the paper's in ")
    return f"Parameters as in the paper except {changed}; {version}."


def _fig1(trials, shown, requested, out: ReportOutput, progress) -> str:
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
    stored = set(trials["pattern"].unique())  # not set(column): 10^6 strings took 4 s
    patterns = [p for p in PATTERNS if p in stored]
    algos = order(trials["algo"].unique())
    figures.fig1_trajectories(replays, patterns, algos, M, out.path("fig1_trajectories.png"))
    columns = ["algo", "pattern", "M", "seed", "stored steps", "re-run steps", "reproduced"]
    table = ordered(pd.DataFrame(rows, columns=columns), ["pattern", "algo"])
    return (
        f"- `fig1_trajectories.png`: M = {M} (`fig1_M=`; default the largest stored M <= 5), "
        "same parameters as Fig. 2; per placement x algorithm the quickest successful trial "
        "(fewest steps, lowest seed on ties), re-simulated from its stored seed and "
        f"parameters (stopping at its stored steps):\n\n{markdown_table(table)}"
    )


def _time_to_success(summary, shown, note: str, out: ReportOutput, progress) -> str:
    """Kaplan-Meier curves at the M of Fig. 1's default rule, and RMST against M."""
    M = choose_fig1_m(shown, None)
    progress(f"drawing time_to_success.png (M={M})")
    curves = km_curves(shown[shown["M"] == M])
    figures.time_to_success(curves, summary, M, out.path("time_to_success.png"), note)
    return (
        f"- `time_to_success.png`: Kaplan-Meier fraction of trials still running at M = {M} "
        f"(the largest stored M <= 5), and RMST against M; same trials as Fig. 2 ({note}).\n"
    )


def _ablation(summary, trials, setting, options, out: ReportOutput, progress) -> str:
    """Heatmaps over alpha x d4 for the reference algorithm (``baseline=``, default the
    proposed rule), when both vary; else no file."""
    reference = options.baseline
    proposed = at_setting(trials[trials["algo"] == reference], setting, free=ABLATION_AXES)
    M = choose_ablation_m(proposed, options.ablation_M)
    if M is None:
        return "- `ablation.png`: not made: no M has proposed trials varying both alpha and d4.\n"
    progress(f"drawing ablation.png (M={M})")
    cells = summary[(summary["algo"] == reference) & (summary["M"] == M)]
    cells = at_setting(cells, setting, free=ABLATION_AXES)
    shown = proposed[proposed["M"] == M]
    note = (
        f"model_version {shown['model_version'].max()}; other parameters: "
        f"{departures(shown, skip=ABLATION_AXES)}"
    )
    figures.ablation(cells, out.path("ablation.png"), M, note)
    return (
        f"- `ablation.png`: proposed rule, M = {M} (`ablation_M=`; default the M with the most "
        f"alpha x d4 pairs), {note}.\n"
    )
