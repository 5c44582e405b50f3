"""Where a cold sweep's time outside the trials goes: a timeline of its processes.

    python benchmarks/sweep_timeline.py [--seeds 100] [--rounds 1]

Runs benchmarks/sweep.py's 4,800-trial sweep into an empty store (numba's cache warm, by
a first tiny run) with every process stamping, through a ``sitecustomize`` put on
PYTHONPATH, when each batch of trials starts and ends in a worker and when the sweep's
own process reaches its exit handlers. Prints, in seconds from the launch: when each
worker's first batch started, how long it was idle between batches, when its last ended,
when the sweep's process reached its exit and when it had ended; then what share of the
workers' time (elapsed x workers) lies before the first batches, between batches and
after the last. The stamps add an import of the package (numpy) to each process's start.
"""

from __future__ import annotations

import argparse
import itertools
import os
import tempfile
import time
from pathlib import Path

from machine_speed import speed_line
from sweep import SWEEP, WORKERS, run

STAMPS = """
import atexit, functools, os, time

_where = os.environ.get("SWEEP_TIMELINE_DIR")
if _where:
    import pipeline.trial_rows as _module

    _batch = _module.trial_rows

    @functools.wraps(_batch)
    def trial_rows(specs):
        start = time.time()
        rows = _batch(specs)
        with open(os.path.join(_where, f"batches-{os.getpid()}.txt"), "a") as f:
            f.write(f"{start} {time.time()}\\n")
        return rows

    _module.trial_rows = trial_rows
    if os.getppid() == int(os.environ["SWEEP_TIMELINE_PARENT"]):
        atexit.register(lambda: open(os.path.join(_where, "exit.txt"), "w").write(str(time.time())))
"""


def timeline(seeds: int, tmp: Path) -> None:
    """One cold sweep into ``tmp``/results, its stamps in ``tmp``/stamps; prints its timeline."""
    stamps, site = tmp / "stamps", tmp / "site"
    stamps.mkdir()
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(STAMPS)
    env = {
        "PYTHONPATH": os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")])),
        "SWEEP_TIMELINE_DIR": str(stamps),
        "SWEEP_TIMELINE_PARENT": str(os.getpid()),
    }
    launched = time.time()
    elapsed = run(tmp / "results", *SWEEP, f"n_seeds={seeds}", env=env)
    exit_at = float((stamps / "exit.txt").read_text()) - launched
    workers = sorted(stamps.glob("batches-*.txt"))
    before = between = after = 0.0
    for n, path in enumerate(workers, 1):
        runs = sorted(tuple(float(v) - launched for v in line.split()) for line in path.open())
        idle = sum(later[0] - earlier[1] for earlier, later in itertools.pairwise(runs))
        before, between, after = before + runs[0][0], between + idle, after + elapsed - runs[-1][1]
        print(
            f"  worker {n}: first batch at {runs[0][0]:.2f} s, idle {idle:.2f} s between its "
            f"{len(runs)} batches, last batch ended at {runs[-1][1]:.2f} s"
        )
    print(f"  the sweep's process: at its exit handlers {exit_at:.2f} s, ended {elapsed:.2f} s")
    whole = elapsed * WORKERS
    print(
        f"  of {WORKERS} x {elapsed:.2f} s of workers' time: {before:.2f} s before the first "
        f"batches ({before / whole:.1%}), {between:.2f} s between batches "
        f"({between / whole:.1%}), {after:.2f} s after the last ({after / whole:.1%})"
    )
    if len(workers) != WORKERS:
        print(f"  ({len(workers)} processes ran batches, not {WORKERS})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores); {speed_line()}")
    with tempfile.TemporaryDirectory() as tmp:
        run(Path(tmp) / "warmup", "algo=fat_occ", "M=2", "n_seeds=1")  # numba's cache warm
        for r in range(args.rounds):
            print(f"cold sweep {r + 1} of {args.rounds}, {args.seeds} seeds:")
            (Path(tmp) / f"round-{r}").mkdir()
            timeline(args.seeds, Path(tmp) / f"round-{r}")
    print(f"load average at end: {os.getloadavg()[0]:.1f}; {speed_line()}")


if __name__ == "__main__":
    main()
