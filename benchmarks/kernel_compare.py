"""Two checkouts' kernels in one run: CPU us per step of ``simulate_fast`` over whole
trials (bottom_left, seed 0, N = 50), every algorithm, M = 1 and 10, and whether both
give the same steps and path length. The checkouts alternate round by round, each in a
fresh process with its own code on the path; the best of the rounds is kept.

    python benchmarks/kernel_compare.py BEFORE_DIR AFTER_DIR [ROUNDS]

Issue 10's check: no algorithm more than 5 % slower than before.
"""

import json
import os
import subprocess
import sys

CHILD = r"""
import json, time
from shepherding import ALGORITHMS, Params, initial_state
from shepherding.kernel import simulate_fast
out = {}
for algo in ALGORITHMS:
    for M in (1, 10):
        p = Params()
        sheep, shepherds = initial_state("bottom_left", M, 0, p)
        simulate_fast(algo, sheep, shepherds, p)
        best, spent = float("inf"), 0.0
        while spent < 0.6:
            t = time.process_time(); r = simulate_fast(algo, sheep, shepherds, p)
            e = time.process_time() - t; spent += e; best = min(best, e / r.steps)
        out[f"{algo} M={M}"] = (best * 1e6, int(r.steps), float(r.path_length))
print(json.dumps(out))
"""


def timings(code_dir: str) -> dict:
    """{case: (us per step, steps, path length)} measured by ``code_dir``'s own code."""
    env = dict(os.environ, PYTHONPATH=code_dir)
    done = subprocess.run(
        [sys.executable, "-c", CHILD], env=env, cwd=code_dir, capture_output=True, text=True
    )
    if done.returncode != 0:
        sys.exit(f"{code_dir}: the timing run failed: {done.stderr.strip().splitlines()[-1]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__.strip().splitlines()[3].strip())
    before, after = sys.argv[1], sys.argv[2]
    rounds = int(sys.argv[3]) if len(sys.argv) == 4 else 3
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    best = {before: {}, after: {}}
    for _ in range(rounds):
        for code_dir in (before, after):
            for case, value in timings(code_dir).items():
                kept = best[code_dir].get(case)
                best[code_dir][case] = value if kept is None or value[0] < kept[0] else kept
    print(f"{'case':<22}{'before us':>10}{'after us':>10}{'after/before':>14}  same steps, path")
    for case, b in best[before].items():
        a = best[after][case]
        same = b[1] == a[1] and b[2] == a[2]
        print(f"{case:<22}{b[0]:>10.2f}{a[0]:>10.2f}{a[0] / b[0]:>13.4f}x  {same}")
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
