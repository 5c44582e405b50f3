"""Time the issue's 4,800-trial sweep through the real CLI, cold and warm.

    python benchmarks/sweep.py [--executor dask] [--seeds 100] [--before /work/wt-base]
                               [--rounds 3] [--inside 25] [--warm RESULTS]

cold: empty results (numba's cache warm, by a first tiny run); warm: everything stored.
Prints trials per second and the share of the workers' time spent outside the trials (1 -
the trials' own wall time / (elapsed x workers)). With ``--warm RESULTS`` (a store
holding the sweep) only warm reruns are timed, best of 3, and those of ``--before``.
With ``--executor dask`` the same cold sweep also runs on a 2-worker LocalCluster, and
the throughput ratio is printed.
With ``--before DIR`` cold sweeps of the code now and of the code checked out in DIR
(e.g. main before a change) alternate, ``--rounds`` of each (default 1), then DIR's warm
rerun; the ratios are printed.
With ``--inside N`` the first N seeds of the same sweep's trials are also run one after
another in this process, timing the kernel's ``run_steps`` against the whole
``trial_row`` (what a worker does per trial: placement, RNG set-up, Params, the result
row), so the share of a worker's trial time spent outside the kernel is printed.
Targets on the 2-core machine: cold <= 30 s (issue 16), warm <= 3 s (issue 15), dask >=
80% of local, worker time outside the kernel <= 15 %.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine_speed import speed_line

from pipeline import store

SWEEP = ["-m", "algo=proposed,fat,fat_occ,ots", "M=1,3,5,10"]
WORKERS = 2


def run(results: Path, *args: str, code: Path | None = None, env: dict | None = None) -> float:
    """Seconds of one ``python -m pipeline.run`` (with the code in ``code`` if given, and
    ``env`` added to the environment)."""
    if code or env:
        env = {**os.environ, **({"PYTHONPATH": str(code)} if code else {}), **(env or {})}
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "pipeline.run", *args, f"results_dir={results}"],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        cwd=code,
    )
    return time.perf_counter() - start


def cold(
    results: Path, seeds: int, *extra: str, code: Path | None = None
) -> tuple[float, int, float]:
    """(seconds, trials, share outside the trials) of a sweep into an empty store."""
    seconds = run(results, *SWEEP, f"n_seeds={seeds}", *extra, code=code)
    trials, _ = store.read_trials(results)
    outside = 1 - trials["wall_time_s"].sum() / (seconds * WORKERS)
    return seconds, len(trials), outside


def inside(seeds: int) -> tuple[str, float]:
    """Per trial of the sweep's first ``seeds`` seeds, run here: run_steps vs trial_row.
    Returns the line to print and the share of trial_row's time outside run_steps."""
    from hydra import compose, initialize_config_dir

    import shepherding.kernel as kernel
    from pipeline.config import CONF_DIR, trial_specs
    from pipeline.trial_rows import trial_rows

    algos, Ms = (a.split("=")[1].split(",") for a in SWEEP[1:])
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        specs = [
            spec
            for algo in algos
            for M in Ms
            for spec in trial_specs(
                compose("config", overrides=[f"algo={algo}", f"M={M}", f"n_seeds={seeds}"])
            )
        ]
    run_steps, spent = kernel.run_steps, [0.0]

    def timed(*args):
        start = time.process_time()
        try:
            return run_steps(*args)
        finally:
            spent[0] += time.process_time() - start

    for spec in specs:  # the sweep's main process hashes the keys; a worker gets them
        spec.key  # noqa: B018 - a cached property, computed here
    trial_rows(specs[:4])  # the kernel loaded and its first calls made
    kernel.run_steps, spent[0] = timed, 0.0
    try:
        start = time.process_time()
        trial_rows(specs)
        whole = time.process_time() - start
    finally:
        kernel.run_steps = run_steps
    outside = 1 - spent[0] / whole
    line = (
        f"inside a worker ({len(specs)} trials run in this process, CPU time): "
        f"{whole:.2f} s in trial_row, {spent[0]:.2f} s of it in the kernel's run_steps; "
        f"{outside:.1%} outside the kernel, {(whole - spent[0]) / len(specs) * 1e6:.0f} us a "
        "trial"
    )
    return line, outside


def cold_rounds(tmp: Path, seeds: int, before: Path, rounds: int) -> Path:
    """Cold sweeps of the code now and of the checkout ``before``, alternating (the order
    swapped each round), ``rounds`` of each: each printed, then the best of each.
    Returns the store of ``before``'s first sweep."""
    codes = {"now": None, f"before ({before})": before.resolve()}
    seen = {name: [] for name in codes}
    for r in range(rounds):
        for name in list(codes)[::-1] if r % 2 == 0 else list(codes):
            seconds, _, outside = cold(
                tmp / f"cold-{len(seen[name])}-{name[:3]}", seeds, code=codes[name]
            )
            seen[name].append(seconds)
            print(
                f"cold {name}, round {r + 1}: {seconds:.1f} s, {outside:.1%} of the workers' "
                "time outside the trials",
                flush=True,
            )
    now, old = (min(seen[name]) for name in codes)
    print(
        f"cold best of {rounds}: now {now:.1f} s, before {old:.1f} s; now / before = "
        f"{now / old:.2f} (target <= 1: {'met' if now <= old else 'MISSED'})"
    )
    return tmp / f"cold-0-{list(codes)[1][:3]}"


def warm_only(results: Path, seeds: int, before: Path | None) -> None:
    """Warm reruns into ``results`` (which holds the sweep), alternating with the code in
    ``before`` when given; the best of three of each."""
    sweep = [*SWEEP, f"n_seeds={seeds}"]
    codes = {"now": None, **({f"before ({before})": before.resolve()} if before else {})}
    seen = {name: [] for name in codes}
    for _ in range(3):
        for name, code in codes.items():
            seen[name].append(run(results, *sweep, code=code))
    best = {name: min(times) for name, times in seen.items()}
    for name, seconds in best.items():
        print(
            f"warm {name}: {seconds:.2f} s (best of 3; target <= 3 s: "
            f"{'met' if seconds <= 3 else 'MISSED'})"
        )
    if before:
        print(f"warm now / before = {best['now'] / best[f'before ({before})']:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--executor", choices=["local", "dask"], default="local")
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--before", type=Path, help="also time the code in this checkout")
    parser.add_argument(
        "--rounds", type=int, default=1, help="with --before: cold sweeps of each, alternating"
    )
    parser.add_argument("--inside", type=int, metavar="SEEDS", help="time a worker's trials")
    parser.add_argument(
        "--warm", type=Path, metavar="RESULTS", help="only warm reruns into this stored sweep"
    )
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores); {speed_line()}")
    if args.warm:
        warm_only(args.warm, args.seeds, args.before)
        print(f"load average at end: {os.getloadavg()[0]:.1f}; {speed_line()}")
        return
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run(tmp / "warmup", "algo=fat_occ", "M=2", "n_seeds=1")  # numba cache warm
        seconds, trials, outside = cold(tmp / "local", args.seeds)
        print(
            f"local cold: {trials} trials in {seconds:.1f} s = {trials / seconds:.1f} "
            f"trials/s; {outside:.1%} of the workers' time outside the trials (dispatch, "
            "idle between jobs) "
            f"(target <= 30 s: {'met' if seconds <= 30 else 'MISSED'})"
        )
        warm = run(tmp / "local", *SWEEP, f"n_seeds={args.seeds}")
        print(
            f"local warm: {warm:.1f} s, nothing to run "
            f"(target <= 3 s: {'met' if warm <= 3 else 'MISSED'})"
        )
        if args.before:
            stored_before = cold_rounds(tmp, args.seeds, args.before, args.rounds)
            sweep = [*SWEEP, f"n_seeds={args.seeds}"]
            old_warm = run(stored_before, *sweep, code=args.before.resolve())
            print(
                f"before ({args.before}): warm {old_warm:.1f} s; "
                f"now / before = {warm / old_warm:.2f}"
            )
        if args.inside:
            line, in_trial = inside(args.inside)
            in_all = 1 - (1 - outside) * (1 - in_trial)
            print(line, flush=True)
            print(
                f"in all: {in_all:.1%} of the workers' time outside the kernel (outside the "
                f"trials, or in a trial outside run_steps) (target <= 15%: "
                f"{'met' if in_all <= 0.15 else 'MISSED'})",
                flush=True,
            )
        if args.executor == "dask":
            dask_s, dask_n, dask_out = cold(tmp / "dask", args.seeds, "executor=dask")
            ratio = (dask_n / dask_s) / (trials / seconds)
            print(
                f"dask cold (LocalCluster, {WORKERS} workers): {dask_n} trials in "
                f"{dask_s:.1f} s = {dask_n / dask_s:.1f} trials/s; {dask_out:.1%} outside "
                f"the kernel; {ratio:.0%} of local "
                f"(target >= 80%: {'met' if ratio >= 0.8 else 'MISSED'})"
            )
    print(f"load average at end: {os.getloadavg()[0]:.1f}; {speed_line()}")


if __name__ == "__main__":
    main()
