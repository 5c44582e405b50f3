"""Microseconds per step of the compiled kernel for flock sizes 10 to 2,000, plain, with
failing shepherds and with noisy sensing.

    python benchmarks/robustness.py

Each row runs the proposed rule with M = 10 from the bottom_left placement of seed 0 for
a fixed number of steps (the trial's max_steps; time divided by the steps actually run)
and keeps the best of repeats lasting at least 0.3 s. "faults" fails 5 of the 10 from
step 0 (so every timed step has them), "noise" is sigma = 2; "noise draw" is the part of
the noise column spent drawing the Gaussian errors in NumPy (M (N + M) 2 values a step).
From GRID_MIN_N sheep the sheep forces look for partners in a grid of cells of side r,
so a spread flock costs about N times its neighbours a step (a flock packed into the
goal still has nearly every pair within r: benchmarks/kernel.py times that end); the
shepherds' part is O(M (N + M)). Times are CPU seconds of this process (best of
repeats), and the load average is printed, as the machine may be busy.
"""

from __future__ import annotations

import os
import platform
import time

import numba
import numpy as np

from shepherding import Params, simulate
from shepherding.sensing import noise_blocks

ALGORITHM, M, PATTERN, SEED = "proposed", 10, "bottom_left", 0
STEPS = {10: 1000, 50: 1000, 200: 300, 1000: 40, 2000: 20}
SETTINGS = {
    "plain": {},
    "freeze 5": {"fault_count": 5, "fault_step": 0, "fault_mode": "freeze"},
    "remove 5": {"fault_count": 5, "fault_step": 0, "fault_mode": "remove"},
    "noise 2": {"noise_sigma": 2.0},
}


def per_step(run, min_seconds: float = 0.3, repeats: int = 3) -> float:
    """Best seconds per step over at least ``repeats`` runs and ``min_seconds`` in all."""
    best, spent, done = np.inf, 0.0, 0
    while done < repeats or spent < min_seconds:
        start = time.process_time()
        steps = run()
        elapsed = time.process_time() - start
        best, spent, done = min(best, elapsed / steps), spent + elapsed, done + 1
    return best


def load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def drawing(N: int, steps: int) -> float:
    """Seconds per step spent drawing sigma = 2 noise for ``steps`` steps."""

    def draw() -> int:
        blocks, drawn = noise_blocks(SEED, N, M, 2.0), 0
        while drawn < steps:
            drawn += len(next(blocks))
        return steps

    return per_step(draw)


def main() -> None:
    started = time.perf_counter()
    simulate(ALGORITHM, M, PATTERN, SEED, Params(N=5, max_steps=2, noise_sigma=1.0))  # compile
    print(
        f"numpy {np.__version__}, numba {numba.__version__}, python {platform.python_version()}, "
        f"{os.cpu_count()} cores; {ALGORITHM}, M = {M}, {PATTERN}, seed {SEED}; {load()}"
    )
    header = f"{'N':>6}{'steps':>7}" + "".join(f"{name + ' us':>14}" for name in SETTINGS)
    header += f"{'noise draw us':>15}"
    print(header)
    print("-" * len(header))
    for N, steps in STEPS.items():
        cells = []
        for changes in SETTINGS.values():
            params = Params(N=N, max_steps=steps, **changes)
            cells.append(per_step(lambda p=params: simulate(ALGORITHM, M, PATTERN, SEED, p).steps))
        line = f"{N:>6}{steps:>7}" + "".join(f"{c * 1e6:>14.1f}" for c in cells)
        print(line + f"{drawing(N, steps) * 1e6:>15.1f}", flush=True)
    print(f"benchmark took {time.perf_counter() - started:.0f} s; {load()}")


if __name__ == "__main__":
    main()
