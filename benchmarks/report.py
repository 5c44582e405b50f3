"""Time ``python -m pipeline.report`` end to end on a synthetic store of 4,800 trials.

    python benchmarks/report.py

Rows are real rows (one trial simulated as a template) with algo, pattern, M, seed,
success, steps, path length and key drawn at random: 5 algorithms x 3 placements x
M in (1, 3, 5, 10) x 80 seeds. Fig. 1 re-simulates the quickest of them, whose stored
steps are invented, so its "does not reproduce" warnings are expected here.
"""

from __future__ import annotations

import datetime
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline import store
from pipeline.trials import TrialSpec, run_trial
from shepherding import ALGORITHMS, PATTERNS, Params

MS = (1, 3, 5, 10)
N_SEEDS = 80
TARGET_S = 20.0
SUCCESS = {"proposed": 0.97, "fat": 0.7, "fat_occ": 0.6, "ots": 0.3, "ots_strombom": 0.5}


def synthetic_store(results_dir: Path, seed: int = 0) -> int:
    """Write 5 x 3 x 4 x 80 = 4,800 realistic trial rows; returns how many."""
    rng = np.random.default_rng(seed)
    template = run_trial(TrialSpec("proposed", "top_right", 3, 0, Params()))
    template |= {
        "package_version": "0.1.0",
        "git_commit": None,
        "created_at": datetime.datetime.now(datetime.UTC),
    }
    n = 0
    for algo in ALGORITHMS:
        for pattern in PATTERNS:
            for M in MS:
                for s in range(N_SEEDS):
                    success = bool(rng.random() < SUCCESS[algo])
                    steps = int(rng.integers(150, 2500)) if success else template["max_steps"]
                    row = template | {
                        "algo": algo,
                        "pattern": pattern,
                        "M": M,
                        "seed": s,
                        "success": success,
                        "steps": steps,
                        "path_length": steps * rng.uniform(1.6, 2.4),
                        "sheep_in_goal": 50 if success else int(rng.integers(0, 50)),
                        "alpha": 1.0 if algo == "proposed" else 0.0,
                        "trial_key": rng.bytes(12).hex(),
                    }
                    store.write_trial(results_dir, row)
                    n += 1
    return n


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="report-bench-") as tmp:
        results, out = Path(tmp) / "results", Path(tmp) / "reports"
        start = time.perf_counter()
        n = synthetic_store(results)
        print(f"wrote {n} synthetic trials in {time.perf_counter() - start:.1f} s")
        command = [sys.executable, "-m", "pipeline.report", f"results_dir={results}"]
        times = []
        for run in (1, 2):
            start = time.perf_counter()
            proc = subprocess.run([*command, f"out_dir={out}"], capture_output=True, text=True)
            times.append(time.perf_counter() - start)
            if proc.returncode != 0:
                sys.exit(f"report failed (exit {proc.returncode}):\n{proc.stderr}")
            print(f"run {run}: python -m pipeline.report on {n} trials took {times[-1]:.1f} s")
        lines = proc.stderr.splitlines()
        replays = [line for line in lines if line.startswith("warning: re-simulating")]
        print("\n".join(line for line in lines if line not in replays))
        print(f"({len(replays)} fig1 'does not reproduce' warnings, expected: invented steps)")
        worst = max(times)
        verdict = "met" if worst <= TARGET_S else "NOT met"
        print(f"slowest run {worst:.1f} s: the {TARGET_S:.0f} s target is {verdict}")


if __name__ == "__main__":
    main()
