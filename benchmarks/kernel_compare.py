"""Two checkouts' kernels in one run: CPU us per step of ``simulate_fast`` over whole
trials (bottom_left, seed 0, N = 50), every algorithm, M = 1 and 10, and whether both
give the same steps and path length; with ``--large`` also ``proposed`` at M = 10 and
N = 200, 1,000 and 2,000 (issue 16's flocks). The checkouts alternate, each in a fresh
process with its own code on the path, the one that goes first swapped each round (two
copies of the same code printed up to 1.056x when the second always went second); the
best of the rounds is kept.

    python benchmarks/kernel_compare.py BEFORE_DIR AFTER_DIR [ROUNDS] [--large]

Issue 10's check: no algorithm more than 5 % slower than before.
"""

import json
import os
import subprocess
import sys

from machine_speed import speed_line

from shepherding.algorithms import ALGORITHMS

CHILD = r"""
import json, sys, time
from shepherding import Params, initial_state
from shepherding.kernel import simulate_fast
out = []
for algo, N, M in json.loads(sys.argv[1]):
    p = Params(N=N)
    sheep, shepherds = initial_state("bottom_left", M, 0, p)
    simulate_fast(algo, sheep, shepherds, p)
    best, spent = float("inf"), 0.0
    while spent < 0.6:
        t = time.process_time(); r = simulate_fast(algo, sheep, shepherds, p)
        e = time.process_time() - t; spent += e; best = min(best, e / r.steps)
    out.append((best * 1e6, int(r.steps), float(r.path_length)))
print(json.dumps(out))
"""


def timings_of(code_dir: str, cases: list[tuple[str, int, int]]) -> dict:
    """{(algorithm, N, M): (us per step, steps, path length)} of whole trials (bottom_left,
    seed 0), measured by ``code_dir``'s own code in a fresh process."""
    env = dict(os.environ, PYTHONPATH=code_dir)
    done = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(cases)],
        env=env,
        cwd=code_dir,
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        sys.exit(f"{code_dir}: the timing run failed: {done.stderr.strip().splitlines()[-1]}")
    values = json.loads(done.stdout.strip().splitlines()[-1])
    return {tuple(case): tuple(value) for case, value in zip(cases, values, strict=True)}


def timings(code_dir: str, large: bool) -> dict:
    """{case name: (us per step, steps, path length)} of this script's cases."""
    cases = [(algo, 50, M) for algo in ALGORITHMS for M in (1, 10)]
    if large:
        cases += [("proposed", N, 10) for N in (200, 1000, 2000)]
    named = {}
    for (algo, N, M), value in timings_of(code_dir, cases).items():
        named[f"{algo} M={M}" if N == 50 else f"{algo} M={M} N={N}"] = value
    return named


def main() -> None:
    large = "--large" in sys.argv[1:]
    args = [a for a in sys.argv[1:] if a != "--large"]
    if len(args) not in (2, 3):
        usage = next(line for line in __doc__.splitlines() if "kernel_compare.py" in line)
        sys.exit("usage: " + usage.strip())
    before, after = args[0], args[1]
    rounds = int(args[2]) if len(args) == 3 else 3
    print(f"load average at start: {os.getloadavg()[0]:.1f}; {speed_line()}")
    best = {before: {}, after: {}}
    for r in range(rounds):  # the order swapped each round: neither always runs second
        for code_dir in (before, after) if r % 2 == 0 else (after, before):
            for case, value in timings(code_dir, large).items():
                kept = best[code_dir].get(case)
                best[code_dir][case] = value if kept is None or value[0] < kept[0] else kept
    print(f"{'case':<22}{'before us':>10}{'after us':>10}{'after/before':>14}  same steps, path")
    for case, b in best[before].items():
        a = best[after][case]
        same = b[1] == a[1] and b[2] == a[2]
        print(f"{case:<22}{b[0]:>10.2f}{a[0]:>10.2f}{a[0] / b[0]:>13.4f}x  {same}")
    print(f"load average at end: {os.getloadavg()[0]:.1f}; {speed_line()}")


if __name__ == "__main__":
    main()
