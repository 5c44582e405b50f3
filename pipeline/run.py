"""``python -m pipeline.run``: run a sweep of trials, storing each once.

    python -m pipeline.run -m algo=proposed,fat,fat_occ,ots M=1,3,5,10
    python -m pipeline.run -m +experiment=paper

Each Hydra job looks up which of its trials are stored (reading the key column of its
folders), runs only the rest on the configured executor, writes arriving results in
batches (a segment file at least every 2 s), and compacts its folders at the end.
"""

from __future__ import annotations

import datetime
import functools
import os
import subprocess
import sys
import time
from pathlib import Path

import hydra
from tqdm import tqdm

import shepherding
from pipeline import compact, store
from pipeline.config import preflight, robustness_label, skip_note, trial_specs
from pipeline.executors import run_dask, run_local


def run_job(cfg) -> dict:
    """Run the missing trials of one job; returns counts {total, ran, stored, damaged}."""
    note = skip_note(cfg)
    if note is not None:
        print(note)
        return {"total": 0, "ran": 0, "stored": 0, "damaged": 0}
    specs = trial_specs(cfg)
    results_dir = Path(cfg.results_dir)
    folders = {
        p: store.partition_dir(results_dir, cfg.algo.name, p, cfg.M)
        for p in dict.fromkeys(s.pattern for s in specs)
    }
    keys = [s.key for s in specs]  # each a hash: computed once
    stored, damaged, loose = set(), {}, set()
    for folder in folders.values():
        found, scan = store.stored_keys(results_dir, folder, keys)
        stored |= found
        damaged[folder] = scan.damaged
        if scan.loose and os.access(folder, os.W_OK):  # e.g. an old store's one-trial files
            loose.add(folder)
        _name_once(scan)
    force = cfg.force  # a config lookup costs ~50 us: once, not per trial
    todo = [s for s, key in zip(specs, keys, strict=True) if force or key not in stored]
    label = " ".join([f"{cfg.algo.name} M={cfg.M}", *robustness_label(specs[0].params)])
    results = _execute(todo, cfg.executor)
    bar = tqdm(total=len(todo), desc=label, unit="trial", file=sys.stderr, disable=not todo)
    with bar, store.SegmentWriter(results_dir) as writer:
        for rows in results:
            writer.append({**row, **_provenance()} for row in rows)
            bar.update(len(rows))
    for folder in folders.values():
        if writer.stored or folder in loose:
            done = compact.compact_partition(results_dir, folder, damaged[folder])
            for line in done.lines():
                print(line, file=sys.stderr)
    counts = {
        "total": len(specs),
        "ran": len(todo),
        "stored": len(specs) - len(todo),
        "damaged": sum(map(len, damaged.values())),
    }
    print(
        f"{label}: {counts['total']} trials, {counts['ran']} ran, "
        f"{counts['stored']} already stored; results in {store.trials_root(results_dir)}"
    )
    return counts


_NAMED: set = set()


def _name_once(scan: store.Scan) -> None:
    """Say once per process which files of a folder are not counted, and why."""
    for path in scan.damaged:
        if path not in _NAMED:
            print(
                f"damaged trial file {path}: not counted; this job recomputes any of its "
                "trials it held, and compaction moves it to damaged/",
                file=sys.stderr,
            )
    for path in scan.misplaced:
        if path not in _NAMED:
            print(f"misplaced trial file {path}: another folder's; not counted", file=sys.stderr)
    for path in scan.foreign:
        if path not in _NAMED:
            print(f"{path}: not a trial file of this store; skipped", file=sys.stderr)
    _NAMED.update(scan.damaged + scan.misplaced + scan.foreign)


def _execute(todo, executor):
    if not todo:
        return iter(())
    if executor.name == "dask":
        return run_dask(
            todo, executor.address, executor.n_workers, executor.batch_size, executor.timeout
        )
    return run_local(todo, executor.n_jobs, executor.batch_size)


def _provenance() -> dict:
    return {
        "package_version": shepherding.__version__,
        "git_commit": _git_commit(),
        "created_at": datetime.datetime.now(datetime.UTC),
    }


@functools.cache
def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def _hydra_job(cfg) -> None:
    try:
        run_job(cfg)
    except ValueError as err:
        sys.exit(f"error: {err}")


def main() -> None:
    start = time.perf_counter()
    try:
        preflight(sys.argv[1:])
    except ValueError as err:
        sys.exit(f"error: {err}")
    _hydra_job()
    print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)


if __name__ == "__main__":
    main()
