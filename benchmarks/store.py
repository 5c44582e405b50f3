"""The store at 10^4, 10^5 and 10^6 trials: synthetic but schema-valid rows written through
the store API the way the driver writes them, then every figure of issue 15's targets.

    python benchmarks/store.py [--trials 10000 100000 1000000] [--keep DIR]

Rows: jobs of 300 trials (3 placements x 100 seeds) over 5 algorithms x 4 M (60
folders) x 10 values of d4, later jobs taking the next 100 seeds; each job's rows arrive
in batches of 16 through its own :class:`pipeline.store.SegmentWriter`, as in
``run_job``. The first 40 jobs also compact their folders at their end, as ``run_job``
does (that cost is printed apart); the rest of the store is compacted at the end by
:func:`pipeline.compact.compact_store`, as ``python -m pipeline.compact`` does. Keys are
random 24-hex strings (a real key's entropy; computing 10^6 real keys would time
hashing, not the store). Times are wall seconds on this machine; memory is the peak RSS
of the child process. DuckDB and Polars are optional
(``pip install duckdb polars``); without them their lines say so.
"""

from __future__ import annotations

import argparse
import datetime
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline import compact, store
from pipeline.trial_rows import param_columns
from shepherding import MODEL_VERSION, Params
from shepherding.results import METRICS

ALGOS = ("proposed", "fat", "fat_occ", "ots", "ots_strombom")
MS = (1, 3, 5, 10)
PATTERNS = ("top_right", "bottom_left", "surrounding")
SEEDS, BATCH = 100, 16
TARGETS = {
    "bytes per compacted trial": 300,
    "files at 10^6": 20_000,
    "write trials/s": 20_000,
    "lookup all s": 2.0,
    "verify s": 60.0,
    "report s": 30.0,
    "report GB": 4.0,
    "pandas s": 10.0,
    "pandas GB": 2.0,
    "duckdb s": 2.0,
}


def job_rows(job: int, rng: np.random.Generator) -> list[dict]:
    """One job's 300 rows: algo, M, d4 and the seeds' offset by job number."""
    cells = len(ALGOS) * len(MS)
    algo, M = ALGOS[job % len(ALGOS)], MS[(job // len(ALGOS)) % len(MS)]
    d4, offset = 1.0 + (job // cells) % 10, SEEDS * (job // (cells * 10))
    params = param_columns(Params(d4=d4, alpha=1.0 if algo == "proposed" else 0.0))
    now = datetime.datetime.now(datetime.UTC)
    rows = []
    for pattern in PATTERNS:
        success = rng.random(SEEDS) < 0.8
        steps = rng.integers(100, 3000, SEEDS)
        for seed in range(SEEDS):
            rows.append(
                {
                    **dict.fromkeys(m.name for m in METRICS),  # any other metric: blank
                    "algo": algo,
                    "pattern": pattern,
                    "M": M,
                    "seed": offset + seed,
                    "success": bool(success[seed]),
                    "steps": int(steps[seed]) if success[seed] else 3000,
                    "path_length": float(rng.random() * 500),
                    "sheep_in_goal": 50 if success[seed] else int(rng.integers(0, 50)),
                    **params,
                    "trial_key": os.urandom(12).hex(),
                    "model_version": MODEL_VERSION,
                    "package_version": "0.1.0",
                    "git_commit": "c41e0ba" + "0" * 33,
                    "created_at": now,
                    "wall_time_s": float(rng.random()),
                }
            )
    return rows


COMPACTING_JOBS = 40


def write_store(results: Path, trials: int) -> tuple[float, float, float, dict]:
    """(seconds in the writers, seconds of the first jobs' own compactions, seconds of
    the final compaction, {folder: its keys})."""
    rng = np.random.default_rng(0)
    writing = compacting = 0.0
    jobs = {}
    for job in range(max(1, trials // (SEEDS * len(PATTERNS)))):
        rows = job_rows(job, rng)
        start = time.perf_counter()
        with store.SegmentWriter(results) as writer:
            for i in range(0, len(rows), BATCH):
                writer.append(rows[i : i + BATCH])
        writing += time.perf_counter() - start
        start = time.perf_counter()
        for pattern in PATTERNS if job < COMPACTING_JOBS else ():
            compact.compact_partition(
                results, store.partition_dir(results, rows[0]["algo"], pattern, rows[0]["M"])
            )
        compacting += time.perf_counter() - start
        for row in rows:
            folder = store.partition_dir(results, row["algo"], row["pattern"], row["M"])
            jobs.setdefault(folder, []).append(row["trial_key"])
    start = time.perf_counter()
    compact.compact_store(results)
    return writing, compacting, time.perf_counter() - start, jobs


def verdict(value: float, target: float, most: bool = True) -> str:
    ok = value <= target if most else value >= target
    return f"{'met' if ok else 'MISSED'} ({'<=' if most else '>='} {target:g})"


def measure(trials: int, root: Path) -> dict:
    results = root / f"store-{trials}"
    writing, compacting, final, keys = write_store(results, trials)
    n = sum(map(len, keys.values()))
    files = [p for p in store.trials_root(results).rglob("*") if p.is_file()]
    data = [p for p in files if p.suffix == ".parquet"]
    figures = {"trials": n, "files": len(files), "parquet files": len(data)}
    figures["bytes per trial"] = sum(p.stat().st_size for p in data) / n
    figures["write trials/s"] = n / writing
    sample = min(n, COMPACTING_JOBS * SEEDS * len(PATTERNS))
    figures["job compaction ms"] = compacting / (sample / (SEEDS * len(PATTERNS))) * 1e3
    figures["final compaction s"] = final
    start = time.perf_counter()
    found = sum(len(store.stored_keys(results, f, k)[0]) for f, k in keys.items())
    figures["lookup all s"] = time.perf_counter() - start
    assert found == n, (found, n)
    start = time.perf_counter()  # job 0's own lookup: its 3 folders, its 300 keys
    for pattern in PATTERNS:
        folder = store.partition_dir(results, ALGOS[0], pattern, MS[0])
        assert len(store.stored_keys(results, folder, keys[folder][:SEEDS])[0]) == SEEDS
    figures["job lookup ms"] = (time.perf_counter() - start) * 1e3
    figures["folder trials"] = n / (len(ALGOS) * len(MS) * len(PATTERNS))
    print(f"  ({n} trials written and looked up: {figures})", flush=True)
    tree = store.trials_root(results)
    for name, code in {
        "verify": f"from pipeline.verify import main; main(['results_dir={results}'])",
        "report": (
            "import sys; from pipeline.report.cli import main; "
            f"sys.exit(main(['results_dir={results}', 'out_dir={root / 'report'}']))"
        ),
        "pandas": f"{CLOCK}import pandas as pd; n = len(pd.read_parquet('{tree}')){TOLD}",
        "duckdb": (
            f'{CLOCK}import duckdb; n = duckdb.sql("SELECT algo, count(*) FROM read_parquet('
            f"'{tree}/**/*.parquet', hive_partitioning=true) GROUP BY algo\").fetchall(){TOLD}"
        ),
        "polars": (
            f"{CLOCK}import polars as pl; n = pl.scan_parquet('{tree}/**/*.parquet', "
            f"hive_partitioning=True).group_by('algo').len().collect().shape{TOLD}"
        ),
    }.items():
        seconds, peak, out = timed_child(code)
        figures[f"{name} s"], figures[f"{name} GB"], figures[f"{name} out"] = seconds, peak, out
        print(f"  ({name}: {seconds:.1f} s, {peak:.2f} GB, {out[:60]})", flush=True)
    return figures


# The children time themselves from their import on (Python's own start-up excluded).
CLOCK = "import time; start = time.perf_counter(); "
TOLD = "; print(n); print(time.perf_counter() - start)"


def timed_child(code: str) -> tuple[float, float, str]:
    """(wall seconds, peak RSS GB, last stdout line or the failure) of ``python -c code``."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    out = proc.stdout.read()
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - start
    if os.waitstatus_to_exitcode(status) != 0:
        last = err.strip().splitlines()[-1] if err.strip() else ""
        return seconds, usage.ru_maxrss / 2**20, f"FAILED: {last}"
    lines = out.strip().splitlines()
    if TOLD in code:  # timed itself: its own figure, and its result
        return float(lines[-1]), usage.ru_maxrss / 2**20, lines[-2]
    return seconds, usage.ru_maxrss / 2**20, (lines or [""])[-1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    parser.add_argument("--keep", type=Path, help="keep the stores in this folder")
    args = parser.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="store-bench-"))
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores)")
    rows = []
    try:
        for trials in args.trials:
            rows.append(measure(trials, root))
            print_row(rows[-1], rows[0])
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")


def print_row(f: dict, first: dict) -> None:
    n = f["trials"]
    growth = f["job lookup ms"] / first["job lookup ms"]
    lines = [
        f"== {n} trials ({f['folder trials']:.0f} per folder)",
        f"on disk: {f['bytes per trial']:.0f} bytes/trial "
        + verdict(f["bytes per trial"], TARGETS["bytes per compacted trial"]),
        f"files: {f['files']} ({f['parquet files']} Parquet)"
        + (f" {verdict(f['files'], TARGETS['files at 10^6'])}" if n >= 1_000_000 else ""),
        f"write through the driver: {f['write trials/s']:.0f} trials/s "
        + verdict(f["write trials/s"], TARGETS["write trials/s"], most=False)
        + f"; a job's compaction of its 3 folders {f['job compaction ms']:.0f} ms; "
        f"compacting the rest at the end {f['final compaction s']:.1f} s",
        f"lookup of all stored keys: {f['lookup all s']:.2f} s "
        + verdict(f["lookup all s"], TARGETS["lookup all s"]),
        f"one job's lookup (300 keys, 3 folders): {f['job lookup ms']:.1f} ms, "
        f"{growth:.1f}x the first store's (target: not growing with other jobs' trials)",
        f"verify in full: {f['verify s']:.1f} s " + verdict(f["verify s"], TARGETS["verify s"]),
        f"report: {f['report s']:.1f} s "
        + verdict(f["report s"], TARGETS["report s"])
        + f", {f['report GB']:.2f} GB "
        + verdict(f["report GB"], TARGETS["report GB"])
        + (f" [{f['report out']}]" if f["report out"].startswith("FAILED") else ""),
        f"pandas.read_parquet: {f['pandas s']:.1f} s "
        + verdict(f["pandas s"], TARGETS["pandas s"])
        + f", {f['pandas GB']:.2f} GB "
        + verdict(f["pandas GB"], TARGETS["pandas GB"])
        + f" (import included) [{f['pandas out']} rows]",
        f"DuckDB SELECT algo, count(*): {f['duckdb s']:.2f} s (import included) "
        + verdict(f["duckdb s"], TARGETS["duckdb s"])
        + f" [{f['duckdb out'][:60]}]",
        f"Polars scan + group_by: {f['polars s']:.2f} s (import included) [{f['polars out'][:60]}]",
    ]
    print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
