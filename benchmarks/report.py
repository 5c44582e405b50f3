"""Time ``python -m pipeline.report`` end to end: on the 4,800 trials of the main sweep, or
on a synthetic store of 10^6 trials (issue 15's target: at most 30 s and 4 GB).

    python benchmarks/report.py [--results DIR]
    python benchmarks/report.py --store DIR [--trials 1000000] [--before /work/main]

Without --store: runs ``-m algo=proposed,fat,fat_occ,ots M=1,3,5,10`` (100 seeds) into a
temporary store, or uses DIR if it already holds that sweep, then times the report: as
the sweep leaves it (it draws the page's animations), and again (animations found in the
report folder; every trial file is still read in full, page checksums verified). Target:
at most 10 s without drawing animations.

With --store: DIR holds a synthetic store (``benchmarks/store.py``'s rows; written there
first, with --trials rows, when DIR has no trials). The report is built once to draw its
animations (a fixed cost: 60 re-simulated trials, whatever the store's size), then timed
rebuilding with those animations found; with --before, the same rebuild with the code in
that checkout, in the same run. Prints wall seconds, peak memory and the ratio.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SWEEP = ["-m", "algo=proposed,fat,fat_occ,ots", "M=1,3,5,10", "n_seeds=100"]
TARGET_S, LARGE_TARGET_S, LARGE_TARGET_GB = 10.0, 30.0, 4.0


def timed(command: list[str], code: Path | None = None) -> tuple[float, float, float]:
    """(wall seconds, peak RSS GB, CPU seconds) of ``command``, run with the code in
    ``code`` if given (CPU time says more than wall time on a loaded machine). From
    ``code`` itself: ``python -m`` puts the working folder ahead of PYTHONPATH, so run
    from another checkout it would time that one's code."""
    env = {**os.environ, "PYTHONPATH": str(code)} if code else None
    start = time.perf_counter()
    proc = subprocess.Popen(
        command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env, cwd=code
    )
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"{' '.join(command)} failed:\n{err}")
    return time.perf_counter() - start, usage.ru_maxrss / 2**20, usage.ru_utime + usage.ru_stime


def sweep_report(results_arg: Path | None) -> None:
    with tempfile.TemporaryDirectory(prefix="report-bench-") as tmp:
        results = results_arg or Path(tmp) / "results"
        run = [sys.executable, "-m", "pipeline.run", *SWEEP, f"results_dir={results}"]
        print(f"sweep (runs only what is missing): {timed(run)[0]:.1f} s")
        report = [
            sys.executable,
            "-m",
            "pipeline.report",
            f"results_dir={results}",
            "algo=proposed,fat,fat_occ,ots",
            "M=1,3,5,10",
            f"out_dir={Path(tmp) / 'out'}",
        ]
        times = {"after the sweep, drawing animations": timed(report)[0], "again": timed(report)[0]}
        made = Path(tmp) / "out" / "time_to_success.png"
        print(f"time_to_success.png written: {made.is_file() and made.stat().st_size > 0}")
        for label, seconds in times.items():
            print(f"report on 4,800 trials, {label}: {seconds:.1f} s")
        worst = times["again"]
        verdict = "met" if worst <= TARGET_S else "NOT met"
        drawing = times["after the sweep, drawing animations"] - times["again"]
        print(f"drawing the page's animations added {drawing:.1f} s to the first build")
        print(f"slowest without drawing {worst:.1f} s: the {TARGET_S:.0f} s target is {verdict}")


def large_report(store: Path, trials: int, before: Path | None) -> None:
    if not (store / "trials").is_dir():
        sys.path.insert(0, str(Path(__file__).parent))
        from store import write_store  # benchmarks/store.py

        start = time.perf_counter()
        write_store(store, trials)
        print(
            f"wrote a synthetic store of ~{trials} trials into {store} in "
            f"{time.perf_counter() - start:.0f} s"
        )
    out = store.parent / f"{store.name}-report"
    report = [sys.executable, "-m", "pipeline.report", f"results_dir={store}"]
    if not (out / "animations").is_dir():
        seconds, _, _ = timed([*report, f"out_dir={out}"])
        print(f"first build (draws the animations): {seconds:.1f} s")
    rows = {"now": timed([*report, f"out_dir={out}"])}
    if before:
        old = store.parent / f"{store.name}-report-before"
        shutil.rmtree(old, ignore_errors=True)
        old.mkdir()
        shutil.copytree(out / "animations", old / "animations")
        rows[f"before ({before})"] = timed([*report, f"out_dir={old}"], code=before.resolve())
    for name, (seconds, gb, cpu) in rows.items():
        print(
            f"report {name}, animations found: {seconds:.1f} s, {cpu:.1f} s CPU "
            f"({'met' if seconds <= LARGE_TARGET_S else 'MISSED'}: <= {LARGE_TARGET_S:g}), "
            f"{gb:.2f} GB ({'met' if gb <= LARGE_TARGET_GB else 'MISSED'}: <= {LARGE_TARGET_GB:g})"
        )
    if before:
        then = rows[f"before ({before})"]
        print(f"now / before = {rows['now'][0] / then[0]:.2f} (CPU {rows['now'][2] / then[2]:.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path)
    parser.add_argument("--store", type=Path, help="a synthetic store (written if empty)")
    parser.add_argument("--trials", type=int, default=1_000_000)
    parser.add_argument("--before", type=Path, help="also time the code in this checkout")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores)")
    if args.store:
        large_report(args.store.absolute(), args.trials, args.before)
    else:
        sweep_report(args.results)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
