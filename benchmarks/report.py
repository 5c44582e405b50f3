"""Time ``python -m pipeline.report`` end to end on the 4,800 trials of the main sweep.

    python benchmarks/report.py [--results DIR]

Runs ``-m algo=proposed,fat,fat_occ,ots M=1,3,5,10`` (100 seeds) into a temporary store,
or uses DIR if it already holds that sweep, then times the report: as the sweep leaves
it draws the page's animations), and again (animations found in the report folder; every
trial file is still read in full, page checksums verified). Target: at most 10 s without
drawing animations, with the time-to-success columns and time_to_success.png.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SWEEP = ["-m", "algo=proposed,fat,fat_occ,ots", "M=1,3,5,10", "n_seeds=100"]
TARGET_S = 10.0


def timed(command: list[str]) -> float:
    start = time.perf_counter()
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(command)} failed (exit {proc.returncode}):\n{proc.stderr}")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="report-bench-") as tmp:
        results = args.results or Path(tmp) / "results"
        run = [sys.executable, "-m", "pipeline.run", *SWEEP, f"results_dir={results}"]
        print(f"sweep (runs only what is missing): {timed(run):.1f} s")
        report = [
            sys.executable,
            "-m",
            "pipeline.report",
            f"results_dir={results}",
            "algo=proposed,fat,fat_occ,ots",
            "M=1,3,5,10",
            f"out_dir={Path(tmp) / 'out'}",
        ]
        times = {"after the sweep, drawing animations": timed(report), "again": timed(report)}
        made = Path(tmp) / "out" / "time_to_success.png"
        print(f"time_to_success.png written: {made.is_file() and made.stat().st_size > 0}")
        for label, seconds in times.items():
            print(f"report on 4,800 trials, {label}: {seconds:.1f} s")
        worst = times["again"]
        verdict = "met" if worst <= TARGET_S else "NOT met"
        drawing = times["after the sweep, drawing animations"] - times["again"]
        print(f"drawing the page's animations added {drawing:.1f} s to the first build")
        print(f"slowest without drawing {worst:.1f} s: the {TARGET_S:.0f} s target is {verdict}")


if __name__ == "__main__":
    main()
