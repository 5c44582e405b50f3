"""Where the grid starts to pay: CPU us per step over whole trials (M = 10, bottom_left,
seed 0) with the sheep-sheep candidates from one list of every sheep and from the grid,
for N around ``GRID_MIN_N``, in one run.

    python benchmarks/grid_threshold.py [ROUNDS] [N ...]

Each way is this checkout's package copied to a temporary directory with GRID_MIN_N set
to 10^9 (one list always) or 1 (the grid always), so both compile from an empty cache
first (about 25 s each). The copies alternate round by round (default 3), each in a
fresh process; the best of the rounds is kept. Both give the same steps and path lengths
(the kernel is bit-equal either way), which the table checks.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

from kernel_compare import timings_of
from machine_speed import speed_line

PACKAGE = Path(__file__).resolve().parents[1] / "shepherding"
SETTING = "GRID_MIN_N = "
WAYS = {"one list": 10**9, "grid": 1}
ALGORITHMS = ("proposed", "ots_strombom")


def copy_with(threshold: int, into: Path) -> str:
    """The package copied into ``into`` with GRID_MIN_N = threshold; returns its parent."""
    shutil.copytree(PACKAGE, into / "shepherding", ignore=shutil.ignore_patterns("__pycache__"))
    grid = into / "shepherding" / "kernel_grid.py"
    lines = grid.read_text().splitlines(keepends=True)
    at = [k for k, line in enumerate(lines) if line.startswith(SETTING)]
    if len(at) != 1:
        sys.exit(f"{grid}: expected one line starting {SETTING!r}, found {len(at)}")
    lines[at[0]] = f"{SETTING}{threshold}\n"
    grid.write_text("".join(lines))
    return str(into)


def main() -> None:
    args = [int(a) for a in sys.argv[1:]]
    rounds = args[0] if args else 3
    sizes = args[1:] or [50, 100, 150, 175, 200]
    cases = [(algorithm, N, 10) for N in sizes for algorithm in ALGORITHMS]
    print(f"load average at start: {os.getloadavg()[0]:.1f}; {speed_line()}")
    with tempfile.TemporaryDirectory() as scratch:
        dirs = {
            way: copy_with(value, Path(scratch) / way.replace(" ", "_"))
            for way, value in WAYS.items()
        }
        best: dict[str, dict] = {way: {} for way in WAYS}
        for _ in range(rounds):
            for way, code_dir in dirs.items():
                for case, value in timings_of(code_dir, cases).items():
                    kept = best[way].get(case)
                    best[way][case] = value if kept is None or value[0] < kept[0] else kept
    print(f"{'N, case':<26}{'one list us':>12}{'grid us':>10}{'grid/list':>11}  same steps, path")
    for case, listed in best["one list"].items():
        grid, (algorithm, N, M) = best["grid"][case], case
        same = listed[1:] == grid[1:]
        name, ratio = f"N={N} {algorithm} M={M}", grid[0] / listed[0]
        print(f"{name:<26}{listed[0]:>12.2f}{grid[0]:>10.2f}{ratio:>10.3f}x  {same}")
    print(f"load average at end: {os.getloadavg()[0]:.1f}; {speed_line()}")


if __name__ == "__main__":
    main()
