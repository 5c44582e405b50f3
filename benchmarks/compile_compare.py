"""Two checkouts' cold compiles in one run: ``benchmarks/kernel.py``'s cold compile (a
fresh process, an empty numba cache, one tiny trial of every algorithm) of each, in turn,
the one that goes first swapped each round; each printed, then the best of each.

    python benchmarks/compile_compare.py BEFORE_DIR AFTER_DIR [ROUNDS]

The machine's speed drifts by more than most changes to the compile time (issue 16:
under 30 s), so a change is judged against the code before it in the same run.
"""

from __future__ import annotations

import sys

from kernel import cold_compile_seconds
from machine_speed import speed_line


def main() -> None:
    if len(sys.argv) not in (3, 4):
        sys.exit("usage: python benchmarks/compile_compare.py BEFORE_DIR AFTER_DIR [ROUNDS]")
    dirs, rounds = sys.argv[1:3], int(sys.argv[3]) if len(sys.argv) == 4 else 2
    print(speed_line())
    best = {d: float("inf") for d in dirs}
    for r in range(rounds):
        for code_dir in dirs if r % 2 == 0 else dirs[::-1]:
            wall, cpu = cold_compile_seconds(code_dir)
            best[code_dir] = min(best[code_dir], wall)
            print(f"round {r + 1}, {code_dir}: {wall:.1f} s wall, {cpu:.1f} s CPU", flush=True)
    before, after = (best[d] for d in dirs)
    print(f"best of {rounds}: {before:.1f} s before, {after:.1f} s after ({after / before:.3f}x)")
    print(speed_line())


if __name__ == "__main__":
    main()
