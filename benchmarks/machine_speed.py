"""How fast this machine is at the moment: CPU seconds for 10^7 plain Python additions,
and nanoseconds a quotient for NumPy's vectorised division.

    python benchmarks/machine_speed.py

A virtual machine's share of a busy host can change speed from minute to minute, and not
evenly: on session 7's machine the Python loop took from 0.46 to 1.28 s within the hour,
and the kernel once ran at half speed while the loop was at its quickest. So the
kernel, sweep and pair-floor benchmarks print both figures before and after their own:
a figure is read with the speeds it was taken at, and only figures from one run are
compared.
"""

from __future__ import annotations

import time

import numpy as np


def python_loop_seconds(n: int = 10**7) -> float:
    """CPU seconds this process takes to add up range(n) in a plain loop."""
    start = time.process_time()
    total = 0
    for i in range(n):
        total += i
    return time.process_time() - start


def division_ns(n: int = 1 << 16, repeats: int = 200) -> float:
    """Best CPU nanoseconds a quotient of np.divide over n numbers (in the L2 cache)."""
    a, b = np.linspace(1.0, 2.0, n), np.linspace(2.0, 3.0, n)
    out, best = np.empty(n), np.inf
    for _ in range(repeats):
        start = time.process_time()
        np.divide(a, b, out=out)
        best = min(best, time.process_time() - start)
    return best / n * 1e9


def speed_line() -> str:
    return (
        f"machine speed: 10^7 Python additions {python_loop_seconds():.2f} s, "
        f"np.divide {division_ns():.2f} ns a quotient"
    )


if __name__ == "__main__":
    print(speed_line())
