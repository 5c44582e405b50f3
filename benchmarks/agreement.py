"""How many whole trials the fast kernel and the NumPy reference agree on exactly.

    python benchmarks/agreement.py [seeds per cell, default 2]

Paper defaults, every algorithm, M in 1, 3, 10, placements bottom_left and surrounding.
Prints, per algorithm, trials with equal (success, steps) and with bit-equal path length.
"""

from __future__ import annotations

import itertools
import sys
import time

from shepherding import ALGORITHMS, simulate


def main(seeds: int) -> None:
    start = time.perf_counter()
    total_same = total = 0
    print(f"{'algorithm':<14}{'trials':>7}{'same outcome':>14}{'bit-equal path':>16}")
    for algorithm in ALGORITHMS:
        same = equal_path = n = 0
        cells = itertools.product([1, 3, 10], ["bottom_left", "surrounding"], range(seeds))
        for M, pattern, seed in cells:
            ref = simulate(algorithm, M, pattern, seed, backend="reference")
            fast = simulate(algorithm, M, pattern, seed)
            n += 1
            same += (ref.success, ref.steps) == (fast.success, fast.steps)
            equal_path += ref.path_length == fast.path_length
        print(f"{algorithm:<14}{n:>7}{same:>14}{equal_path:>16}", flush=True)
        total_same, total = total_same + same, total + n
    print(
        f"exact agreement {total_same}/{total} = {total_same / total:.3f} "
        f"({time.perf_counter() - start:.0f} s)"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
