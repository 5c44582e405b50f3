"""How fast a bit-equal kernel could be at large N: the near pairs' arithmetic alone,
at this machine's own vector division and square-root throughput.

    python benchmarks/pair_floor.py

Eq. (1) gives every pair of sheep within r of each other a sqrt and four quotients
(psi's two and phi's two), and bit-equality with the reference forbids replacing a
quotient by a product with a reciprocal. So over a whole trial a step costs at least
(near pairs) x (4 divisions + 1 sqrt), even with every one of them in a vector
instruction and nothing else done. This script runs issue 16's whole trials (proposed,
M = 10, pattern bottom_left, seed 0), counts the near pairs of every step, measures
the throughput of long vectorised division and sqrt loops in numba (CPU time, best of
repeats) and prints that floor beside the target of ``benchmarks/kernel.py``.
"""

from __future__ import annotations

import os
import time

import numpy as np
from machine_speed import speed_line
from numba import njit

from shepherding import Params, initial_state
from shepherding.kernel import simulate_fast

TARGET_WHOLE_US = {200: 30.0, 1000: 300.0, 2000: 700.0}
PATTERN, SEED, M = "bottom_left", 0, 10


@njit(cache=True)
def near_pairs(path, r):
    """Pairs i < j with 0 < |p_i - p_j| < r in each row of path [T, N, 2]."""
    counts = np.zeros(path.shape[0], np.int64)
    for t in range(path.shape[0]):
        for i in range(path.shape[1]):
            for j in range(i + 1, path.shape[1]):
                dx, dy = path[t, j, 0] - path[t, i, 0], path[t, j, 1] - path[t, i, 1]
                d = np.sqrt(dx * dx + dy * dy)
                counts[t] += 0.0 < d < r
    return counts


@njit(cache=True, error_model="numpy")  # no zero check: the loop vectorises
def divide(a, b, out):
    for i in range(a.shape[0]):
        out[i] = a[i] / b[i]


@njit(cache=True, error_model="numpy")
def square_root(a, out):
    for i in range(a.shape[0]):
        out[i] = np.sqrt(a[i])


def seconds_each(run, n: int, repeats: int = 200) -> float:
    """Best CPU seconds per element of ``run`` over n elements."""
    run()
    best = np.inf
    for _ in range(repeats):
        start = time.process_time()
        run()
        best = min(best, time.process_time() - start)
    return best / n


def main() -> None:
    print(speed_line())
    n = 8192  # three arrays of 64 KB: in the L2 cache
    rng = np.random.default_rng(0)
    a, b, out = rng.random(n) + 1.0, rng.random(n) + 1.0, np.empty(n)
    per_division = seconds_each(lambda: divide(a, b, out), n)
    per_sqrt = seconds_each(lambda: square_root(a, out), n)
    per_pair = 4 * per_division + per_sqrt
    print(
        f"{os.cpu_count()} cores; vectorised: {per_division * 1e9:.2f} ns a division, "
        f"{per_sqrt * 1e9:.2f} ns a sqrt, so {per_pair * 1e9:.2f} ns a near pair"
    )
    header = f"{'N':>6}{'steps':>7}{'near pairs a step':>19}{'floor us':>10}{'target us':>11}"
    print(f"\nproposed, M = {M}, whole trials\n{header}\n{'-' * len(header)}")
    for N, target in TARGET_WHOLE_US.items():
        params = Params(N=N)
        sheep, shepherds = initial_state(PATTERN, M, SEED, params)
        trial = simulate_fast("proposed", sheep, shepherds, params, record=True)
        pairs = near_pairs(trial.trajectory.sheep[:-1], params.r).mean()
        floor = pairs * per_pair * 1e6
        verdict = "below the target" if floor <= target else "above the target"
        print(f"{N:>6}{trial.steps:>7}{pairs:>19,.0f}{floor:>10.0f}{target:>11.0f}  {verdict}")
    print(speed_line())


if __name__ == "__main__":
    main()
