"""``python -m pipeline.report``: tables and figures from the stored trials (never re-runs
the sweep; only Fig. 1's few quickest trials are re-simulated to draw their paths).

    python -m pipeline.report [results_dir=results] [out_dir=<results_dir>/report]
                              [algo=proposed,fat] [pattern=top_right] [M=1,3]
                              [fig1_M=5] [ablation_M=5] [baseline=proposed]

algo / pattern / M filter the stored trials (default: all); a comma gives a list.
fig1_M: the M of Fig. 1 (default: the largest stored M <= 5). ablation_M: the M of the
ablation heatmaps (default: the M whose proposed trials span most alpha x d4 pairs).
baseline: the algorithm the others are paired with, seed by seed, and whose alpha x d4
ablation is drawn (default proposed; a plug-in's stored name works too).
Writes summary.csv, summary.md, paired.csv, fig2_performance.png, fig1_trajectories.png
and, when the proposed trials vary both alpha and d4, ablation.png into out_dir; and the
robustness studies' resilience.png, noise.png and flock_size.png when the trials vary
the number of failing shepherds, the sensing noise or the flock size; and, for the
sensitivity studies stored under results_dir/sensitivity/, sensitivity.csv,
sensitivity_s2.csv and sensitivity.png (their trials are not summary cells). The files
are replaced as one unit, and report-manifest.json names them and the trials they cover
(the committed study is rebuilt with out_dir=reports).
"""

from __future__ import annotations

import dataclasses
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from pipeline import store
from pipeline.stopping import Interrupted, signals_raise_interrupted, write_error
from shepherding import ALGORITHMS
from shepherding.algorithms import BASELINE, PLUGIN_PATTERN
from shepherding.placement import PLACEMENTS

KEYS = ("results_dir", "out_dir", "algo", "pattern", "M", "fig1_M", "ablation_M", "baseline")
BAD_ARGUMENT, NOTHING_STORED, WRITE_FAILED = 2, 1, 1


class ReportError(Exception):
    """A one-line problem to show the user, with the exit code to end with."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Options:
    results_dir: Path = Path("results")
    out_dir: Path | None = None  # default: <results_dir>/report
    algo: tuple[str, ...] | None = None
    pattern: tuple[str, ...] | None = None
    M: tuple[int, ...] | None = None
    fig1_M: int | None = None  # noqa: N815 (the CLI key)
    ablation_M: int | None = None  # noqa: N815
    baseline: str = BASELINE  # the reference algorithm of the paired differences

    def filter_text(self) -> str:
        given = [(k, getattr(self, k)) for k in ("algo", "pattern", "M")]
        text = " ".join(f"{k}={','.join(map(str, v))}" for k, v in given if v is not None)
        return text or "no filter"


def parse_args(argv: list[str]) -> Options:
    """key=value arguments into Options; a one-line ReportError naming any bad one."""
    values = {}
    for arg in argv:
        key, sep, text = arg.partition("=")
        if not sep:
            raise ReportError(
                f"argument {arg!r} is not key=value: use {', '.join(KEYS)}", BAD_ARGUMENT
            )
        if key not in KEYS:
            raise ReportError(
                f"{key!r} is not a setting: use one of {', '.join(KEYS)}", BAD_ARGUMENT
            )
        if key in values:
            raise ReportError(f"{key} is given twice", BAD_ARGUMENT)
        values[key] = _value(key, text)
    options = Options(**values)
    if options.out_dir is None:
        options = dataclasses.replace(options, out_dir=options.results_dir / "report")
    return options


def _value(key: str, text: str):
    if key in ("results_dir", "out_dir"):
        if not text:
            raise ReportError(f"{key}='' is not allowed: give a folder", BAD_ARGUMENT)
        return Path(text)
    items = [text] if key == "baseline" else text.split(",")
    if key in ("algo", "pattern", "baseline"):
        allowed = tuple(PLACEMENTS) if key == "pattern" else ALGORITHMS
        for item in items:
            if item not in allowed and not (key != "pattern" and PLUGIN_PATTERN.match(item)):
                raise ReportError(
                    f"{key}={item!r} is not known: use one of {', '.join(allowed)}", BAD_ARGUMENT
                )
        return items[0] if key == "baseline" else tuple(dict.fromkeys(items))
    numbers = []
    for item in items if key == "M" else [text]:
        if not (item.isdigit() and int(item) >= 1):
            what = "whole numbers >= 1, comma-separated" if key == "M" else "a whole number >= 1"
            raise ReportError(f"{key}={item!r} is not allowed: need {what}", BAD_ARGUMENT)
        numbers.append(int(item))
    return tuple(dict.fromkeys(numbers)) if key == "M" else numbers[0]


def progress(message: str) -> None:
    print(f"report: {message}", file=sys.stderr, flush=True)


def load(options: Options):
    """(the stored trials matching the filter, the damaged files skipped)."""
    root = store.trials_root(options.results_dir)
    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trials, damaged = store.read_trials(options.results_dir)
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    total = len(trials)
    for key in ("algo", "pattern", "M"):
        wanted = getattr(options, key)
        if wanted is not None:
            trials = trials[trials[key].isin(wanted)]
    if trials.empty:
        where = f"{root}" + ("" if root.is_dir() else " (no such folder)")
        looked = "" if options.filter_text() == "no filter" else f" with {options.filter_text()}"
        raise ReportError(f"no stored trials{looked} in {where}", NOTHING_STORED)
    took = time.perf_counter() - start
    progress(f"read {total} stored trials from {root} in {took:.1f} s; {len(trials)} match")
    return trials.reset_index(drop=True), damaged


def check_choices(options: Options, trials) -> None:
    """fig1_M must be a stored M; ablation_M an M whose proposed trials vary alpha and d4."""
    from pipeline.report.select import (
        ABLATION_AXES,
        ablation_candidates,
        at_setting,
        figure_setting,
    )

    stored = sorted(int(m) for m in trials["M"].unique())
    if options.fig1_M is not None and options.fig1_M not in stored:
        raise ReportError(
            f"fig1_M={options.fig1_M} is not stored: use one of {', '.join(map(str, stored))}",
            BAD_ARGUMENT,
        )
    if options.ablation_M is not None:
        proposed = at_setting(
            trials[trials["algo"] == options.baseline], figure_setting(trials), free=ABLATION_AXES
        )
        Ms = ablation_candidates(proposed)
        if options.ablation_M not in Ms:
            allowed = f"use one of {', '.join(map(str, Ms))}" if Ms else "no M has such trials"
            raise ReportError(
                f"ablation_M={options.ablation_M} has no proposed trials varying "
                f"both alpha and d4: {allowed}",
                BAD_ARGUMENT,
            )


def main(argv: list[str] | None = None) -> int:
    start = time.perf_counter()
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    options = None
    try:
        with signals_raise_interrupted():
            options = parse_args(argv)
            trials, damaged = load(options)
            check_choices(options, trials)
            from pipeline.report.build import build

            build(trials, damaged, options, progress)
    except ReportError as err:
        print(f"error: {err}", file=sys.stderr)
        return err.code
    except Interrupted as stop:
        kept = "" if options is None else f"; {options.out_dir} holds the previous report"
        print(f"interrupted: report not written{kept}", file=sys.stderr)
        return stop.exit_code
    except OSError as err:
        if write_error(err) is None or options is None:
            raise
        print(
            f"error: cannot write {options.out_dir}: {write_error(err)}; the previous "
            "report there is unchanged (give a writable out_dir=)",
            file=sys.stderr,
        )
        return WRITE_FAILED
    progress(f"done in {time.perf_counter() - start:.1f} s; wrote {options.out_dir}")
    return 0
