"""Microseconds per step of the NumPy reference and the compiled kernel, in one run,
and numba's compile time from an empty cache.

    python benchmarks/kernel.py [--skip-compile]

Times are CPU seconds of this process (``time.process_time``), best of repeats, so a
busy machine slows them less than wall time would; the load average is printed at the
start and the end. Every trial is pattern bottom_left, seed 0, the paper's parameters
but N. Reference and kernel run the same steps (the reference over the first few, the
kernel over the same few, then over a whole trial of up to 3,000 steps, where the
flock gathers and neighbourhoods fill). "packed" is the flock at the end of that trial,
inside the goal disc (radius 20, so nearly every pair of sheep is within r = 20): the
expensive end, timed over the steps from there. From GRID_MIN_N sheep the kernel
finds sheep-sheep partners with a grid of cells of side r (shepherding.kernel_grid).

Targets (issue 16, on the 2-core machine): proposed, N = 50, M = 10 at most 7 us a step
and every algorithm at most 10 us; FAT-OCC within 1.5x FAT; proposed, M = 10, whole
trials: N = 200 at most 30 us, 1,000 at most 300 us, 2,000 at most 700 us; numba's
cold compile (fresh process, empty cache) under 30 s.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from functools import partial

import numba
import numpy as np
from machine_speed import speed_line

from shepherding import ALGORITHMS, Params, initial_state, simulate
from shepherding.kernel import simulate_fast
from shepherding.kernel_grid import GRID_MIN_N

PATTERN, SEED, M = "bottom_left", 0, 10
FULL_STEPS = 3000  # the whole-trial column (the paper's cap)
SMALL_REFERENCE_STEPS = 300  # N = 50: steps the reference is timed over
LARGE = {200: 20, 1000: 3, 2000: 2}  # N: steps the reference is timed over
TARGET_PROPOSED_US, TARGET_ANY_US, TARGET_OCC_RATIO = 7.0, 10.0, 1.5
TARGET_WHOLE_US = {200: 30.0, 1000: 300.0, 2000: 700.0}
TARGET_COMPILE_S = 30.0


def per_step(run, repeats: int = 1, min_seconds: float = 0.0) -> tuple[float, object]:
    """(best CPU seconds per step, the last result) over at least ``repeats`` runs and
    ``min_seconds`` in all."""
    best, spent, done = np.inf, 0.0, 0
    while done < repeats or spent < min_seconds:
        start = time.process_time()
        result = run()
        elapsed = time.process_time() - start
        best, spent, done = min(best, elapsed / result.steps), spent + elapsed, done + 1
    return best, result


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT met"


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + "; " + speed_line()


def small_flock_rows() -> list[dict]:
    """N = 50, every algorithm, M = 1 and 10: reference, kernel, ratio, whole trial."""
    header = (
        f"{'algorithm':<13}{'M':>4}{'steps':>7}{'reference us':>14}{'fast us':>10}"
        f"{'ratio':>8}{'fast us, whole trial':>24}"
    )
    print(f"\nN = 50\n{header}\n{'-' * len(header)}")
    rows = []
    for algorithm in ALGORITHMS:
        for m in (1, M):
            params = Params(N=50, max_steps=SMALL_REFERENCE_STEPS)
            sheep, shepherds = initial_state(PATTERN, m, SEED, params)
            reference, ref = per_step(
                partial(simulate, algorithm, m, PATTERN, SEED, params, backend="reference"),
                repeats=2,
            )
            fast, res = per_step(
                partial(simulate_fast, algorithm, sheep, shepherds, params),
                repeats=3,
                min_seconds=0.3,
            )
            assert res.steps == ref.steps, "the back ends ran different numbers of steps"
            whole = params.replace(max_steps=FULL_STEPS)
            full, full_res = per_step(
                partial(simulate_fast, algorithm, sheep, shepherds, whole),
                repeats=2,
                min_seconds=0.3,
            )
            row = dict(algorithm=algorithm, M=m, ref=reference * 1e6, fast=fast * 1e6)
            row.update(full=full * 1e6, full_steps=full_res.steps)
            rows.append(row)
            cell = f"{row['full']:.2f} ({full_res.steps} steps)"
            print(
                f"{algorithm:<13}{m:>4}{ref.steps:>7}{row['ref']:>14.1f}{row['fast']:>10.2f}"
                f"{row['ref'] / row['fast']:>7.0f}x{cell:>24}",
                flush=True,
            )
    return rows


def large_flock_rows() -> list[dict]:
    """proposed, M = 10, N = 200 .. 2,000: first steps against the reference, a whole
    trial, and the packed flock at its end."""
    header = (
        f"{'N':>6}{'ref steps':>10}{'reference us':>14}{'fast us':>10}{'ratio':>8}"
        f"{'whole trial us':>22}{'packed us':>11}{'pairs in r, packed':>20}"
    )
    print(f"\nproposed, M = {M} (grid from N = {GRID_MIN_N})\n{header}\n{'-' * len(header)}")
    rows = []
    for N, ref_steps in LARGE.items():
        params = Params(N=N, max_steps=ref_steps)
        sheep, shepherds = initial_state(PATTERN, M, SEED, params)
        reference, _ = per_step(
            partial(simulate, "proposed", M, PATTERN, SEED, params, backend="reference")
        )
        fast, _ = per_step(
            partial(simulate_fast, "proposed", sheep, shepherds, params), 3, min_seconds=0.3
        )
        whole = params.replace(max_steps=FULL_STEPS)
        full, trial = per_step(
            partial(simulate_fast, "proposed", sheep, shepherds, whole, record=True), 2
        )
        end_sheep, end_shepherds = trial.trajectory.sheep[-1], trial.trajectory.shepherds[-1]
        packed, _ = per_step(
            partial(simulate_fast, "proposed", end_sheep, end_shepherds, params), 3, 0.3
        )
        gaps = np.linalg.norm(end_sheep[:, None] - end_sheep[None], axis=-1)
        pairs = int(((gaps > 0) & (gaps < params.r)).sum() // 2)
        row = dict(N=N, ref=reference * 1e6, fast=fast * 1e6, full=full * 1e6)
        row.update(packed=packed * 1e6, steps=trial.steps)
        rows.append(row)
        cell = f"{row['full']:.0f} ({trial.steps} steps)"
        print(
            f"{N:>6}{ref_steps:>10}{row['ref']:>14.0f}{row['fast']:>10.1f}"
            f"{row['ref'] / row['fast']:>7.0f}x{cell:>22}{row['packed']:>11.0f}"
            f"{pairs:>12} of {N * (N - 1) // 2}",
            flush=True,
        )
    return rows


def cold_compile_seconds(code_dir: str | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds for a fresh process with an empty numba cache to import the
    package (the one in ``code_dir`` if given) and run one tiny trial of every algorithm,
    plain and with faults and noise (on a busy machine the CPU seconds are what a quiet
    one would take)."""
    script = (
        "from shepherding import ALGORITHMS, Params, simulate\n"
        "for a in ALGORITHMS:\n"
        "    simulate(a, 3, 'bottom_left', 0, Params(N=120, max_steps=2))\n"
        "    simulate(a, 3, 'bottom_left', 0, Params(N=5, max_steps=2, noise_sigma=1.0,"
        " fault_count=1, fault_step=0))\n"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        if code_dir is not None:
            env["PYTHONPATH"] = code_dir
        start, cpu = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([sys.executable, "-c", script], check=True, env=env, cwd=code_dir)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        used = (after.ru_utime - cpu.ru_utime) + (after.ru_stime - cpu.ru_stime)
        return time.perf_counter() - start, used


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-compile", action="store_true", help="skip the cold compile")
    args = parser.parse_args()
    started = time.perf_counter()
    print(
        f"numpy {np.__version__}, numba {numba.__version__}, python {platform.python_version()}, "
        f"{os.cpu_count()} cores; pattern {PATTERN}, seed {SEED}; {load()}"
    )
    compile_s = None if args.skip_compile else cold_compile_seconds()
    simulate("proposed", 2, PATTERN, SEED, Params(N=GRID_MIN_N, max_steps=2))  # warm
    small = small_flock_rows()
    large = large_flock_rows()

    print("\ntargets")
    at = {(r["algorithm"], r["M"]): r for r in small}
    proposed = at["proposed", M]
    worst = max(proposed["fast"], proposed["full"])
    print(
        f"  proposed N=50 M=10: {proposed['fast']:.2f} us/step, {proposed['full']:.2f} over a "
        f"whole trial; target <= {TARGET_PROPOSED_US:.0f}: {verdict(worst <= TARGET_PROPOSED_US)}"
    )
    for algorithm in ALGORITHMS:
        row = at[algorithm, M]
        worst = max(row["fast"], row["full"])
        print(
            f"  {algorithm} N=50 M=10: {worst:.2f} us/step (worse of the two columns); "
            f"target <= {TARGET_ANY_US:.0f}: {verdict(worst <= TARGET_ANY_US)}"
        )
    occ = at["fat_occ", M]["full"] / at["fat", M]["full"]
    print(
        f"  fat_occ / fat, N=50 M=10, whole trials: {occ:.2f}x; target <= "
        f"{TARGET_OCC_RATIO}x: {verdict(occ <= TARGET_OCC_RATIO)}"
    )
    for row in large:
        target = TARGET_WHOLE_US[row["N"]]
        print(
            f"  proposed N={row['N']} M=10 whole trial: {row['full']:.0f} us/step "
            f"({row['ref'] / row['fast']:.0f}x the reference over the first steps; packed "
            f"end {row['packed']:.0f} us); target <= {target:.0f}: "
            f"{verdict(row['full'] <= target)}"
        )
    if compile_s is not None:
        wall, cpu = compile_s
        print(
            f"  numba cold compile (fresh process, empty cache): {wall:.1f} s wall, {cpu:.1f} s "
            f"CPU; target < {TARGET_COMPILE_S:.0f}: {verdict(max(wall, cpu) < TARGET_COMPILE_S)}"
        )
    print(f"benchmark took {time.perf_counter() - started:.0f} s; {load()}")


if __name__ == "__main__":
    main()
