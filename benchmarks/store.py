"""The store at 10^4, 10^5 and 10^6 trials: synthetic but schema-valid rows written through
the store API the way the driver writes them, then every figure of issue 15's targets.

    python benchmarks/store.py [--trials 10000 100000 1000000] [--keep DIR]

Rows: jobs of 300 trials (3 placements x 100 seeds) over 5 algorithms x 4 M (60
folders) x 10 values of d4, later jobs taking the next 100 seeds; each job looks up
its keys, its rows arrive in batches of 16 through its own
:class:`pipeline.store.SegmentWriter` and it compacts a folder when
:func:`pipeline.compact.due` says so, as ``run_job`` does; the folders left loose are
compacted at the end, as the end of a sweep does. Then: writer throughput with fsync of
every segment (durability), and a job's lookup in one folder grown to each size. Keys
are the real ones, so verify's recomputation of every key is part of its figure. Times
are wall seconds on this machine; memory is the peak RSS of the child process. The
report is timed as a rebuild: the first build of each store (which also draws its
trajectory animations, found by later builds) is run untimed before it. DuckDB
and Polars are optional (``pip install duckdb polars``); without them their lines say
so. ``--skip report`` (or verify, pandas, duckdb, polars) leaves a figure out.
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
import pyarrow as pa
import pyarrow.compute as pc

from pipeline import compact, store, verify
from pipeline.trial_rows import TrialSpec, param_columns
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
    """One job's 300 rows: algo, M, d4 and the seeds' offset by job number; their trial
    keys are the real ones (hashed from one prefix per placement, as verify does)."""
    cells = len(ALGOS) * len(MS)
    algo, M = ALGOS[job % len(ALGOS)], MS[(job // len(ALGOS)) % len(MS)]
    d4, offset = 1.0 + (job // cells) % 10, SEEDS * (job // (cells * 10))
    seeds = list(range(offset, offset + SEEDS))
    now = datetime.datetime.now(datetime.UTC)
    rows = []
    for pattern in PATTERNS:
        spec = TrialSpec(algo, pattern, M, 0, Params(d4=d4, alpha=1.0))
        keys = verify.trial_keys({"algo": algo, "pattern": pattern, "M": M}, spec.params, seeds)
        params = param_columns(spec.params)
        success = rng.random(SEEDS) < 0.8
        steps = rng.integers(100, 3000, SEEDS)
        for i, seed in enumerate(seeds):
            rows.append(
                {
                    **dict.fromkeys(m.name for m in METRICS),  # any other metric: blank
                    "algo": algo,
                    "pattern": pattern,
                    "M": M,
                    "seed": seed,
                    "success": bool(success[i]),
                    "steps": int(steps[i]) if success[i] else 3000,
                    "path_length": float(rng.random() * 500),
                    "sheep_in_goal": 50 if success[i] else int(rng.integers(0, 50)),
                    **params,
                    "trial_key": keys[i],
                    "model_version": MODEL_VERSION,
                    "package_version": "0.1.0",
                    "git_commit": "c41e0ba" + "0" * 33,
                    "created_at": now,
                    "wall_time_s": float(rng.random()),
                }
            )
    return rows


def write_store(results: Path, trials: int) -> tuple[dict, dict]:
    """Jobs as ``run_job`` runs them: the lookup of its keys in its 3 folders, a
    SegmentWriter fed in batches, a folder compacted at the job's end when
    :func:`pipeline.compact.due` says so, the others at the end of the sweep
    (:func:`pipeline.compact.compact_deferred`). ({phase: seconds}, {folder: its keys})."""
    rng = np.random.default_rng(0)
    seconds = dict.fromkeys(["lookup", "writing", "compacting"], 0.0)
    rewritten = 0  # rows the compactions wrote
    jobs = {}
    n_jobs = max(1, trials // (SEEDS * len(PATTERNS)))
    for job in range(n_jobs):
        rows = job_rows(job, rng)
        keys = [row["trial_key"] for row in rows]
        folders = [store.partition_dir(results, rows[0]["algo"], p, rows[0]["M"]) for p in PATTERNS]
        start = time.perf_counter()
        scans = {folder: store.stored_keys(results, folder, keys)[1] for folder in folders}
        seconds["lookup"] += time.perf_counter() - start
        start = time.perf_counter()
        with store.SegmentWriter(results) as writer:
            for i in range(0, len(rows), BATCH):
                writer.append(rows[i : i + BATCH])
        seconds["writing"] += time.perf_counter() - start
        start = time.perf_counter()
        for folder, scan in scans.items():
            if compact.due(scan, writer.segments.get(folder, 0)):
                rewritten += compact.compact_partition(results, folder).rows
            else:
                compact.defer(results, folder)
        seconds["compacting"] += time.perf_counter() - start
        for row in rows:
            folder = store.partition_dir(results, row["algo"], row["pattern"], row["M"])
            jobs.setdefault(folder, []).append(row["trial_key"])
    seconds["jobs"] = n_jobs
    start = time.perf_counter()
    rewritten += compact.compact_deferred().rows
    seconds["sweep end"] = time.perf_counter() - start
    seconds["rewritten"] = rewritten
    return seconds, jobs


def fsync_cost(root: Path, n_jobs: int = 20) -> dict:
    """Writer throughput without and with fsync of every segment and its folder
    (``SegmentWriter(sync=True)``), jobs alternating between the two, and one fsync."""
    rng = np.random.default_rng(1)
    seconds = {False: 0.0, True: 0.0}
    for job in range(2 * n_jobs):
        rows, sync = job_rows(job, rng), bool(job % 2)
        start = time.perf_counter()
        with store.SegmentWriter(root / f"sync-{sync}", sync=sync) as writer:
            for i in range(0, len(rows), BATCH):
                writer.append(rows[i : i + BATCH])
        seconds[sync] += time.perf_counter() - start
    segments = sorted((root / "sync-True").rglob("seg-*.parquet"))
    start = time.perf_counter()
    for path in segments:
        store.fsync(path)
    one = (time.perf_counter() - start) / len(segments)
    n = n_jobs * SEEDS * len(PATTERNS)
    shutil.rmtree(root / "sync-False"), shutil.rmtree(root / "sync-True")
    return {"plain": n / seconds[False], "sync": n / seconds[True], "one fsync ms": one * 1e3}


def folder_growth(root: Path, sizes: list[int]) -> list[tuple[int, float, float]]:
    """One folder grown to each of ``sizes`` trials (compacted, as a run leaves it): (its
    trials, a job's lookup of 300 keys (100 stored) in ms with the key index, the same
    by reading the folder's key column as before the index)."""
    results = root / "growth"
    folder = store.partition_dir(results, "proposed", "top_right", 1)
    base = pa.Table.from_pylist(job_rows(0, np.random.default_rng(2))[:SEEDS], store.FILE_SCHEMA)
    meta = store.partition_meta("proposed", "top_right", 1)
    held, figures = 0, []
    for size in sorted(set(sizes)):
        while held < size:
            n = min(size - held, store.MAX_FILE_ROWS)
            hexes = os.urandom(12 * n).hex()
            keys = [hexes[i : i + 24] for i in range(0, 24 * n, 24)]
            chunk = pa.concat_tables([base] * -(-n // SEEDS)).slice(0, n)
            chunk = chunk.set_column(0, "seed", pa.array(range(held, held + n), pa.int64()))
            i = chunk.schema.get_field_index("trial_key")
            chunk = chunk.set_column(i, "trial_key", pa.array(keys, pa.string()))
            temp = store.write_temp(chunk, folder, meta)
            store.publish(temp, folder / store.new_name(store.SEGMENT_PREFIX))
            held += n
        compact.compact_partition(results, folder)
        job = keys[:SEEDS] + [os.urandom(12).hex() for _ in range(2 * SEEDS)]
        with_index = _best(store.stored_keys, results, folder, job)
        before = _best(_key_column_lookup, results, folder, job)
        assert len(store.stored_keys(results, folder, job)[0]) == SEEDS
        figures.append((held, with_index * 1e3, before * 1e3))
    shutil.rmtree(results)
    return figures


def _key_column_lookup(results: Path, folder: Path, keys: list[str]) -> set:
    column = store.scan_partition(results, folder, ["trial_key"]).table["trial_key"]
    wanted = pa.array(keys, pa.string())
    return set(wanted.filter(pc.is_in(wanted, value_set=column)).to_pylist())


def _best(action, *args, repeat: int = 5) -> float:
    """The least wall time of ``repeat`` calls (the others waited for a shared machine)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        action(*args)
        times.append(time.perf_counter() - start)
    return min(times)


def verdict(value: float, target: float, most: bool = True) -> str:
    ok = value <= target if most else value >= target
    return f"{'met' if ok else 'MISSED'} ({'<=' if most else '>='} {target:g})"


CHILDREN = {  # figure: the start of its printed line
    "verify": "verify in full",
    "report": "report",
    "pandas": "pandas.read_parquet",
    "duckdb": "DuckDB",
    "polars": "Polars",
}


def measure(trials: int, root: Path, skip: list[str]) -> dict:
    results = root / f"store-{trials}"
    seconds, keys = write_store(results, trials)
    n = sum(map(len, keys.values()))
    files = [p for p in store.trials_root(results).rglob("*") if p.is_file()]
    data = [p for p in files if p.suffix == ".parquet"]
    figures = {"trials": n, "files": len(files), "parquet files": len(data)}
    figures["bytes per trial"] = sum(p.stat().st_size for p in data) / n
    figures["index bytes per trial"] = (
        sum(p.stat().st_size for p in files if p.suffix == ".keys") / n
    )
    figures["write trials/s"] = n / seconds["writing"]
    figures["driver trials/s"] = n / (seconds["writing"] + seconds["compacting"])
    figures["job compaction ms"] = seconds["compacting"] / seconds["jobs"] * 1e3
    figures["job lookup before ms"] = seconds["lookup"] / seconds["jobs"] * 1e3
    figures["sweep end s"] = seconds["sweep end"]
    figures["rewrites per trial"] = seconds["rewritten"] / n
    start = time.perf_counter()
    found = sum(len(store.stored_keys(results, f, k)[0]) for f, k in keys.items())
    figures["lookup all s"] = time.perf_counter() - start
    assert found == n, (found, n)
    job = [store.partition_dir(results, ALGOS[0], p, MS[0]) for p in PATTERNS]  # job 0's
    for folder in job:
        assert len(store.stored_keys(results, folder, keys[folder][:SEEDS])[0]) == SEEDS
    figures["job lookup ms"] = 1e3 * _best(
        lambda: [store.stored_keys(results, f, keys[f][:SEEDS]) for f in job]
    )
    figures["folder trials"] = n / (len(ALGOS) * len(MS) * len(PATTERNS))
    print(f"  ({n} trials written and looked up: {figures})", flush=True)
    tree = store.trials_root(results)
    for name, code in {
        "verify": f"from pipeline.verify import main; main(['results_dir={results}'])",
        "report": (
            "import sys; from pipeline.report.cli import main; "
            f"sys.exit(main(['results_dir={results}', 'out_dir={root / f'report-{trials}'}']))"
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
        if name in skip:
            figures[f"{name} s"] = figures[f"{name} GB"] = float("nan")
            figures[f"{name} out"] = "skipped"
            continue
        if name == "report":  # a first build also draws the store's trajectory animations
            seconds, _, _ = timed_child(code)
            print(f"  (report: a first build, drawing its animations, {seconds:.1f} s)")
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
    parser.add_argument("--skip", nargs="*", default=[], choices=CHILDREN, help="leave out")
    args = parser.parse_args()
    root = args.keep or Path(tempfile.mkdtemp(prefix="store-bench-"))
    print(f"load average at start: {os.getloadavg()[0]:.1f} (2 cores)")
    rows = []
    try:
        for trials in args.trials:
            rows.append(measure(trials, root, args.skip))
            print_row(rows[-1], rows[0])
        cost = fsync_cost(root)
        print(
            f"== durability: the writer at {cost['plain']:.0f} trials/s as it is (no fsync of "
            f"segments), {cost['sync']:.0f} trials/s with fsync of every segment and its "
            f"folder; one fsync of a segment {cost['one fsync ms']:.1f} ms (compaction fsyncs "
            "its outputs and their folder before deleting its inputs: included above)"
        )
        print("== a job's lookup (300 keys, 100 stored) as its folder grows (compacted)")
        for held, with_index, before in folder_growth(root, [10**4, 10**5, *args.trials]):
            print(
                f"{held} trials in the folder: {with_index:.1f} ms with the key index, "
                f"{before:.1f} ms reading the folder's key column (before the index)"
            )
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
        + verdict(f["bytes per trial"], TARGETS["bytes per compacted trial"])
        + f" (+ {f['index bytes per trial']:.0f} bytes/trial of key index)",
        f"files: {f['files']} ({f['parquet files']} Parquet)"
        + (f" {verdict(f['files'], TARGETS['files at 10^6'])}" if n >= 1_000_000 else ""),
        f"write through the driver: {f['write trials/s']:.0f} trials/s "
        + verdict(f["write trials/s"], TARGETS["write trials/s"], most=False)
        + f"; with the jobs' own compactions {f['driver trials/s']:.0f} trials/s "
        + verdict(f["driver trials/s"], TARGETS["write trials/s"], most=False)
        + f" ({f['job compaction ms']:.1f} ms a job); the sweep's end compacting what the "
        f"jobs left loose {f['sweep end s']:.1f} s; a job's lookup before writing "
        f"{f['job lookup before ms']:.1f} ms; compaction wrote each trial "
        f"{f['rewrites per trial']:.2f} times",
        f"lookup of all stored keys: {f['lookup all s']:.2f} s "
        + verdict(f["lookup all s"], TARGETS["lookup all s"]),
        f"one job's lookup (300 keys, 3 folders; least of 5): {f['job lookup ms']:.1f} ms, "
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
    for name, start in CHILDREN.items():
        if f[f"{name} out"] == "skipped":
            lines = [f"{start}: skipped" if line.startswith(start) else line for line in lines]
    print("\n".join(lines), flush=True)


if __name__ == "__main__":
    main()
