"""Time the report's readings section (issue 17) on the full readings study.

    python benchmarks/readings.py [--results DIR] [--background 100000]

Without --results: a synthetic table of the study's design (every reading's distinct trials:
4 algorithms x its placements x M = 1, 3, 5, 10 x 100 seeds, schema-valid rows with
random outcomes) plus ``--background`` trials of other settings that the section must
filter out (d4 varied, as the ablation stores). With --results: the trials of that store,
read as the report reads them. Then the section is timed as the report runs it
(membership, every claim's numbers, readings.md, readings.png, staged into a temporary
report folder). Target: at most 10 s. The machine's load average is printed: on a shared
machine the wall time is inflated, the CPU time much less.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline import store
from pipeline.report import readings
from pipeline.report.output import report_output
from pipeline.report.select import figure_setting
from pipeline.trial_rows import TrialSpec, param_columns
from shepherding import MODEL_VERSION, Params
from shepherding.algorithms import lookup

TARGET_S = 10.0


def design_rows(rng: np.random.Generator, background: int) -> pd.DataFrame:
    """The study's distinct trials, then ``background`` trials at d4 = 3 .. 7 (the paper's is 2)."""
    specs = {}
    for reading in readings.READINGS:
        for algo in readings.ALGOS:
            wanted = {
                n: readings.wanted(reading, n)
                for n in readings.READING_FIELDS
                if readings.reads_field(algo, n)
            }
            params = lookup(algo).canonical(Params(**wanted))
            for pattern in reading.patterns:
                for M in readings.MS:
                    for seed in range(readings.SEEDS):
                        spec = TrialSpec(algo, pattern, M, seed, params)
                        specs.setdefault(spec.key, spec)
    rows = [_row(spec, key) for key, spec in specs.items()]
    study = pd.DataFrame(rows)
    extra = study.sample(background, replace=True, random_state=1).reset_index(drop=True)
    extra = extra.assign(
        d4=3.0 + np.arange(background) % 5, trial_key=[f"bg{i}" for i in range(background)]
    )
    trials = pd.concat([study, extra], ignore_index=True)
    n = len(trials)
    success = rng.random(n) < 0.9
    steps = np.where(success, rng.integers(100, 2000, n), 3000)
    return trials.assign(success=success, steps=steps, path_length=steps * rng.uniform(1.5, 2.5, n))


def _row(spec: TrialSpec, key: str) -> dict:
    return {
        "algo": spec.algo,
        "pattern": spec.pattern,
        "M": spec.M,
        "seed": spec.seed,
        **param_columns(spec.params),
        "trial_key": key,
        "model_version": MODEL_VERSION,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path)
    parser.add_argument("--background", type=int, default=100_000)
    args = parser.parse_args()
    start = time.perf_counter()
    if args.results:
        trials, _ = store.read_trials(args.results)
        what = f"{len(trials)} stored trials of {args.results}"
    else:
        trials = design_rows(np.random.default_rng(17), args.background)
        what = f"{len(trials)} synthetic trials ({args.background} outside the study)"
    print(f"{what}, ready in {time.perf_counter() - start:.1f} s")
    setting = figure_setting(trials)
    importlib.import_module("pipeline.report.figures")  # seaborn: loaded before the section
    with tempfile.TemporaryDirectory(prefix="readings-bench-") as tmp:
        with report_output(tmp, {}) as out:
            start, cpu = time.perf_counter(), time.process_time()
            notes = readings.section(trials, setting, out, lambda message: None)
            took, cpu = time.perf_counter() - start, time.process_time() - cpu
        if not notes:
            sys.exit("no trial beyond our reading: the section was not written")
        counts = {name: len(t) for name, t in readings.memberships(trials, setting).items()}
    print("trials per reading: " + ", ".join(f"{k} {v}" for k, v in counts.items()))
    verdict = "met" if took <= TARGET_S else "NOT met"
    print(f"readings section: {took:.1f} s ({cpu:.1f} s CPU); {TARGET_S:.0f} s target {verdict}")
    print(f"load average at the end: {', '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
