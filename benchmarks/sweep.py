"""Time the issue's 4,800-trial sweep through the real CLI, cold and warm.

    python benchmarks/sweep.py [--executor dask] [--seeds 100] [--before /work/wt-base]

cold: empty results (numba's cache warm, by a first tiny run); warm: everything stored.
Prints trials per second and the share of worker time spent outside the kernel (1 -
the trials' own simulate time / (elapsed x workers)). With ``--executor dask`` the same
cold sweep also runs on a 2-worker LocalCluster, and the throughput ratio is printed.
With ``--before DIR`` the same cold and warm sweeps also run with the code checked out
in DIR (e.g. main before a change), and the ratios are printed.
Targets on the 2-core machine: cold <= 180 s, warm <= 3 s, dask >= 80% of local.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pipeline import store

SWEEP = ["-m", "algo=proposed,fat,fat_occ,ots", "M=1,3,5,10"]
WORKERS = 2


def run(results: Path, *args: str, code: Path | None = None) -> float:
    """Seconds of one ``python -m pipeline.run`` (with the code in ``code`` if given)."""
    env = {**os.environ, "PYTHONPATH": str(code)} if code else None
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


def cold(results: Path, seeds: int, *extra: str) -> tuple[float, int, float]:
    """(seconds, trials, share outside the kernel) of a sweep into an empty store."""
    seconds = run(results, *SWEEP, f"n_seeds={seeds}", *extra)
    trials, _ = store.read_trials(results)
    outside = 1 - trials["wall_time_s"].sum() / (seconds * WORKERS)
    return seconds, len(trials), outside


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--executor", choices=["local", "dask"], default="local")
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--before", type=Path, help="also time the code in this checkout")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        run(tmp / "warmup", "algo=fat_occ", "M=2", "n_seeds=1")  # numba cache warm
        seconds, trials, outside = cold(tmp / "local", args.seeds)
        print(
            f"local cold: {trials} trials in {seconds:.1f} s = {trials / seconds:.1f} "
            f"trials/s; {outside:.1%} of worker time outside the kernel "
            f"(target <= 180 s: {'met' if seconds <= 180 else 'MISSED'})"
        )
        warm = run(tmp / "local", *SWEEP, f"n_seeds={args.seeds}")
        print(
            f"local warm: {warm:.1f} s, nothing to run "
            f"(target <= 3 s: {'met' if warm <= 3 else 'MISSED'})"
        )
        if args.before:
            sweep = [*SWEEP, f"n_seeds={args.seeds}"]
            old_cold = run(tmp / "before", *sweep, code=args.before.resolve())
            old_warm = run(tmp / "before", *sweep, code=args.before.resolve())
            print(
                f"before ({args.before}): cold {old_cold:.1f} s, warm {old_warm:.1f} s; "
                f"cold now / before = {seconds / old_cold:.2f} (target <= 1: "
                f"{'met' if seconds <= old_cold else 'MISSED'}), warm now / before = "
                f"{warm / old_warm:.2f}"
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


if __name__ == "__main__":
    main()
