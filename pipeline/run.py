"""``python -m pipeline.run``: run a sweep of trials, storing each once.

    python -m pipeline.run -m algo=proposed,fat,fat_occ,ots M=1,3,5,10
    python -m pipeline.run -m +experiment=paper

Each Hydra job looks up which of its trials are stored, runs only the rest on the
configured executor, and writes each result atomically as it arrives.
"""

from __future__ import annotations

import datetime
import functools
import subprocess
import sys
import time
from pathlib import Path

import hydra
from tqdm import tqdm

import shepherding
from pipeline import replication, store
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
    stored, damaged = set(), []
    for folder in folders.values():
        store.remove_temporaries(folder)
        rows, bad = store.load_partition(results_dir, folder)
        stored |= set(rows["trial_key"])
        damaged += bad
    for path in damaged:
        print(f"damaged trial file {path}: recomputing", file=sys.stderr)
    todo = [s for s in specs if cfg.force or s.key not in stored]
    label = " ".join([f"{cfg.algo.name} M={cfg.M}", *robustness_label(specs[0].params)])
    results = _execute(todo, cfg.executor)
    with tqdm(total=len(todo), desc=label, unit="trial", file=sys.stderr, disable=not todo) as bar:
        written = {pattern: [] for pattern in folders}
        try:
            for rows in results:
                for row in rows:
                    row = {**row, **_provenance()}
                    store.write_trial(results_dir, row)
                    written[row["pattern"]].append(row)
                bar.update(len(rows))
        finally:
            for pattern, rows in written.items():
                store.remember(results_dir, folders[pattern], rows)
    counts = {
        "total": len(specs),
        "ran": len(todo),
        "stored": len(specs) - len(todo),
        "damaged": len(damaged),
    }
    print(
        f"{label}: {counts['total']} trials, {counts['ran']} ran, "
        f"{counts['stored']} already stored; results in {store.trials_root(results_dir)}"
    )
    return counts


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
        if cfg.replication.name == "precision" and skip_note(cfg) is None:
            run_job(replication.pilot_cfg(cfg))
            for job in replication.second_stage(cfg):
                run_job(job)
        else:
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
