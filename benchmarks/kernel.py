"""Microseconds per step of the NumPy reference and the compiled kernel, in one run.

    python benchmarks/kernel.py

Both back ends run the same trial (pattern bottom_left, seed 0, the paper's parameters
but N) with the same max_steps, and the time is divided by the steps actually run (a
trial may finish early). The reference runs once per row (twice for N = 50, best kept);
the kernel, warmed up first, runs until it has taken 0.2 s, best repeat kept. The last
column is the kernel over a whole trial (up to 3000 steps), where the flock is gathered
and neighbourhoods are fuller. Targets: proposed, N = 50, M = 10 at <= 20 us per step
and >= 30 times the reference.
"""

from __future__ import annotations

import os
import platform
import time

import numba
import numpy as np

from shepherding import ALGORITHMS, Params, initial_state, simulate
from shepherding.kernel import simulate_fast

PATTERN, SEED = "bottom_left", 0
REFERENCE_STEPS = {50: 300, 200: 100, 1000: 10}  # steps the reference is timed over
FULL_STEPS = 3000  # the whole-trial column (the paper's cap)
TARGET_US, TARGET_RATIO = 20.0, 30.0


def rows() -> list[tuple[str, int, int]]:
    """(algorithm, N, M) for every row of the table."""
    table = [(algorithm, 50, M) for algorithm in ALGORITHMS for M in (1, 10)]
    return table + [("proposed", 200, 10), ("proposed", 1000, 10)]


def per_step(run, repeats: int = 1, min_seconds: float = 0.0) -> tuple[float, int]:
    """(best seconds per step, steps per run) over at least ``repeats`` runs and
    ``min_seconds`` in all."""
    best, spent, done = np.inf, 0.0, 0
    while done < repeats or spent < min_seconds:
        start = time.perf_counter()
        result = run()
        elapsed = time.perf_counter() - start
        best, spent, done = min(best, elapsed / result.steps), spent + elapsed, done + 1
    return best, result.steps


def measure(algorithm: str, N: int, M: int) -> dict:
    """One row: the reference and the kernel on the same trial, and a whole kernel trial."""
    params = Params(N=N, max_steps=REFERENCE_STEPS[N])
    sheep, shepherds = initial_state(PATTERN, M, SEED, params)
    reference, steps = per_step(
        lambda: simulate(algorithm, M, PATTERN, SEED, params, backend="reference"),
        repeats=2 if N == 50 else 1,
    )
    fast, fast_steps = per_step(
        lambda: simulate_fast(algorithm, sheep, shepherds, params), repeats=3, min_seconds=0.2
    )
    assert fast_steps == steps, "the back ends ran different numbers of steps"
    whole = params.replace(max_steps=FULL_STEPS)
    full, full_steps = per_step(
        lambda: simulate_fast(algorithm, sheep, shepherds, whole), repeats=2, min_seconds=0.2
    )
    return dict(
        algorithm=algorithm,
        N=N,
        M=M,
        steps=steps,
        reference=reference * 1e6,
        fast=fast * 1e6,
        ratio=reference / fast,
        full=full * 1e6,
        full_steps=full_steps,
    )


def warm_up() -> None:
    """Compile (or load from the cache) every kernel before anything is timed."""
    params = Params(N=5, max_steps=2)
    sheep, shepherds = initial_state(PATTERN, 2, SEED, params)
    for algorithm in ALGORITHMS:
        simulate_fast(algorithm, sheep, shepherds, params)


def main() -> None:
    started = time.perf_counter()
    warm_up()
    print(
        f"numpy {np.__version__}, numba {numba.__version__}, python {platform.python_version()}, "
        f"{os.cpu_count()} cores; pattern {PATTERN}, seed {SEED}"
    )
    header = (
        f"{'algorithm':<13}{'N':>6}{'M':>4}{'steps':>7}{'reference us':>14}{'fast us':>10}"
        f"{'ratio':>8}{'fast us, whole trial':>24}"
    )
    print(header)
    print("-" * len(header))
    results = []
    for algorithm, N, M in rows():
        row = measure(algorithm, N, M)
        results.append(row)
        whole = f"{row['full']:.2f} ({row['full_steps']} steps)"
        print(
            f"{algorithm:<13}{N:>6}{M:>4}{row['steps']:>7}{row['reference']:>14.1f}"
            f"{row['fast']:>10.2f}{row['ratio']:>7.0f}x{whole:>24}",
            flush=True,
        )
    target = next(r for r in results if (r["algorithm"], r["N"], r["M"]) == ("proposed", 50, 10))
    fast_ok = max(target["fast"], target["full"]) <= TARGET_US
    ratio_ok = target["ratio"] >= TARGET_RATIO
    print(
        f"\nproposed N=50 M=10: {target['fast']:.2f} us/step ({target['full']:.2f} over a whole"
        f" trial), target <= {TARGET_US:.0f}: {'met' if fast_ok else 'NOT met'}; "
        f"{target['ratio']:.0f}x the reference, target >= {TARGET_RATIO:.0f}x: "
        f"{'met' if ratio_ok else 'NOT met'}"
    )
    print(f"benchmark took {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
