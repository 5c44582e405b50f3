"""The default sensitivity study's cost, measured on a reduced study and on samples of the
full one, with the extrapolation printed beside what it rests on.

    python benchmarks/sensitivity.py [--base 16] [--seeds 2] [--results DIR] [--sample 300]

1. Runs ``+experiment=sensitivity sensitivity.base_samples=BASE
   sensitivity.seeds_per_point=SEEDS`` through the real CLI (into DIR, or a temporary
   store), then ``python -m pipeline.report`` on it: wall time, trials/s, peak memory.
2. Simulates SAMPLE trials drawn at random from the *full* default design (base 256,
   4 seeds, M = 3 and 10, three placements) in this process and takes their CPU time,
   which load from other users does not inflate the way it inflates wall time.
3. Builds the report's sensitivity section on a synthetic 110,592-trial table (the full
   design's trial keys and factor values, outcomes from the sample) and times it: trial
   matching, SALib's 18 analyses, the figure (the store's own read time is not included).

Targets (issue 13): the full study in under 30 minutes on 2 cores, its report under 60 s,
under 4 GB of memory.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from pipeline.report.output import ReportOutput
from pipeline.report.sensitivity import section
from pipeline.sensitivity import CONF_DIR, Study, make_design, study_dir, trial_specs, write_study
from pipeline.trial_rows import param_columns
from shepherding import MODEL_VERSION, Params, simulate
from shepherding.results import METRICS

FULL_MS, PATTERNS, CORES = (3, 10), ("bottom_left", "top_right", "surrounding"), 2
RUN_TARGET_S, REPORT_TARGET_S = 30 * 60, 60


def full_study(M: int) -> Study:
    conf = OmegaConf.load(CONF_DIR / "sensitivity" / "proposed.yaml")
    return Study(
        method="sobol",
        factors=tuple((n, float(lo), float(hi)) for n, (lo, hi) in conf.factors.items()),
        base_samples=conf.base_samples,
        seeds_per_point=conf.seeds_per_point,
        seed_offset=0,
        design_seed=conf.design_seed,
        second_order=conf.second_order,
        num_levels=conf.num_levels,
        algo="proposed",
        M=M,
        patterns=PATTERNS,
        params=Params(),
    )


def timed(command: list[str]) -> tuple[float, str]:
    """(wall seconds, stdout) of a command that must succeed."""
    start = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(command)} failed (exit {proc.returncode}):\n{proc.stderr}")
    return time.perf_counter() - start, proc.stdout


def reduced_run(results: Path, out: Path, base: int, seeds: int) -> None:
    study = [
        "+experiment=sensitivity",
        f"sensitivity.base_samples={base}",
        f"sensitivity.seeds_per_point={seeds}",
    ]
    n = sum(
        dataclasses.replace(full_study(M), base_samples=base, seeds_per_point=seeds).n_trials
        for M in FULL_MS
    )
    run, out_text = timed(
        [sys.executable, "-m", "pipeline.run", "-m", *study, f"results_dir={results}"]
    )
    ran = sum(
        int(line.split(" ran, ")[0].split()[-1])
        for line in out_text.splitlines()
        if " ran, " in line
    )
    memory = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    report, _ = timed(
        [sys.executable, "-m", "pipeline.report", f"results_dir={results}", f"out_dir={out}"]
    )
    print(f"reduced study (base {base}, {seeds} seeds): {n} trials through the CLI")
    print(f"  run {run:.1f} s wall for the {ran} not yet stored: {ran / run:.1f} trials/s")
    print(f"  report {report:.1f} s wall; peak memory of one process {memory:.0f} MB")


def sampled_cost(sample: int, rng: np.random.Generator) -> tuple[float, pd.DataFrame]:
    """(mean CPU seconds per trial, the sampled outcomes) over trials drawn from the
    full design of both M."""
    rows, cpu = [], 0.0
    simulate("proposed", 3, "top_right", 0, Params(max_steps=5))  # load the kernel
    for M in FULL_MS:
        study = full_study(M)
        specs = trial_specs(study, make_design(study))
        for i in rng.choice(len(specs), size=sample // len(FULL_MS), replace=False):
            spec = specs[i]
            start = time.process_time()
            res = simulate(spec.algo, spec.M, spec.pattern, spec.seed, spec.params)
            cpu += time.process_time() - start
            rows.append((res.success, res.steps, res.path_length))
    outcomes = pd.DataFrame(rows, columns=["success", "steps", "path_length"])
    return cpu / len(outcomes), outcomes


def write_cost(n: int) -> float:
    """CPU seconds the driver spends storing one trial (``store.write_trial``, the store of
    today: one file per trial)."""
    import datetime

    from pipeline import store

    study = full_study(3)
    specs = trial_specs(study, make_design(study))[:n]
    with tempfile.TemporaryDirectory(prefix="sensitivity-bench-") as tmp:
        start = time.process_time()
        for spec in specs:
            row = {
                **dict.fromkeys(m.name for m in METRICS),  # any other metric: blank
                "algo": spec.algo,
                "pattern": spec.pattern,
                "M": spec.M,
                "seed": spec.seed,
                "success": True,
                "steps": 100,
                "path_length": 1.0,
                "sheep_in_goal": 50,
                **param_columns(spec.params),
                "trial_key": spec.key,
                "model_version": MODEL_VERSION,
                "package_version": "bench",
                "git_commit": None,
                "created_at": datetime.datetime.now(datetime.UTC),
                "wall_time_s": 0.0,
            }
            store.write_trial(tmp, row)
        return (time.process_time() - start) / n


def synthetic_report(outcomes: pd.DataFrame, rng: np.random.Generator) -> float:
    """Seconds to build the sensitivity section of the full study's report on a synthetic
    trial table (outcomes resampled from the sample)."""
    with tempfile.TemporaryDirectory(prefix="sensitivity-bench-") as tmp:
        tables = []
        for M in FULL_MS:
            study = full_study(M)
            design = make_design(study)
            write_study(study_dir(tmp, study), study, design)
            specs = trial_specs(study, design)
            table = pd.DataFrame([param_columns(s.params) for s in specs])
            picks = outcomes.iloc[rng.integers(0, len(outcomes), len(specs))].reset_index(drop=True)
            tables.append(
                table.assign(
                    algo="proposed",
                    M=M,
                    pattern=[s.pattern for s in specs],
                    seed=[s.seed for s in specs],
                    trial_key=[s.key for s in specs],
                    model_version=MODEL_VERSION,
                    **{c: picks[c] for c in picks},
                )
            )
        trials = pd.concat(tables, ignore_index=True)
        staged = Path(tmp) / "report"
        staged.mkdir()
        start = time.perf_counter()
        section(trials, tmp, ReportOutput(staged), lambda message: None)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=int, default=16)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--sample", type=int, default=300)
    parser.add_argument("--results", type=Path)
    args = parser.parse_args()
    load = Path("/proc/loadavg").read_text().split()[:3]
    print(f"load average {' '.join(load)} on {CORES} cores (wall times are inflated by it)")
    with tempfile.TemporaryDirectory(prefix="sensitivity-bench-") as tmp:
        results = args.results or Path(tmp) / "results"
        reduced_run(results, Path(tmp) / "report", args.base, args.seeds)
    rng = np.random.default_rng(13)
    per_trial, outcomes = sampled_cost(args.sample, rng)
    n_full = sum(full_study(M).n_trials for M in FULL_MS)
    print(
        f"full design, {len(outcomes)} sampled trials: {per_trial * 1e3:.1f} ms CPU a trial, "
        f"{(~outcomes['success']).mean():.0%} fail (run to max_steps)"
    )
    write = write_cost(args.sample)
    compute = n_full * (per_trial + write) / CORES
    verdict = "met" if compute <= RUN_TARGET_S else "NOT met"
    print(
        f"full study: {n_full} trials x ({per_trial * 1e3:.1f} ms simulation + "
        f"{write * 1e3:.1f} ms the driver's store write) / {CORES} cores = "
        f"{compute / 60:.1f} min of CPU-bound work (target {RUN_TARGET_S // 60} min: {verdict})"
    )
    seconds = synthetic_report(outcomes, rng)
    verdict = "met" if seconds <= REPORT_TARGET_S else "NOT met"
    memory = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"report's sensitivity section on {n_full} synthetic trials: {seconds:.1f} s wall "
        f"(target {REPORT_TARGET_S} s with the store's read: {verdict} before that read); "
        f"this process's peak memory {memory:.0f} MB"
    )


if __name__ == "__main__":
    main()
