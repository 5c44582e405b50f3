"""Running the pipeline's CLI in a subprocess, and reading back what it stored."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd

from pipeline import store

SMALL = ["n_seeds=2", "world.max_steps=150"]
# 240 trials of 0.09 s on 2 workers (10.6 s of trials for 120 of them in session 8, and
# half that when the machine ran quick): the store's first timed flush (2 s after the
# first result) comes seconds before the end, so a signal or kill sent once trials are
# stored lands mid-sweep. (With 120, a quick phase let CI's kill test find all 120 stored
# at its first look; with 36, the first flush came after the end.)
MID_SWEEP = ["algo=fat", "M=1", "n_seeds=80", "sheep.N=200", "world.max_steps=1500"]
MID_SWEEP_TRIALS = 240
RESULT_COLUMNS = [
    "algo",
    "pattern",
    "M",
    "seed",
    "trial_key",
    "success",
    "steps",
    "path_length",
    "sheep_in_goal",
]


def pipeline_cli(module: str, *args: str, check: bool = False) -> subprocess.CompletedProcess:
    """``python -m pipeline.<module> <args>``; with ``check``, it must exit 0."""
    proc = subprocess.run(
        [sys.executable, "-m", f"pipeline.{module}", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def run_cli(results: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    """``python -m pipeline.run <args> results_dir=<results>``."""
    return pipeline_cli("run", *args, f"results_dir={results}", check=check)


def run_report(results: Path, out: Path, check: bool = True) -> subprocess.CompletedProcess:
    """``python -m pipeline.report`` of ``results`` into ``out``."""
    return pipeline_cli("report", f"results_dir={results}", f"out_dir={out}", check=check)


def table(results: Path) -> pd.DataFrame:
    df, damaged = store.read_trials(results)
    assert damaged == []
    return df.sort_values("trial_key").reset_index(drop=True)


def ran_counts(stdout: str) -> list[int]:
    """The 'N ran' figure of every job's final line."""
    return [
        int(line.split(" ran")[0].split()[-1]) for line in stdout.splitlines() if " ran, " in line
    ]


def tool_cli(module: str, results: Path) -> subprocess.CompletedProcess:
    """``python -m pipeline.<module> results_dir=<results>`` (compact, verify, report)."""
    return pipeline_cli(module, f"results_dir={results}")


def raw_keys(results: Path) -> list[str]:
    """Every trial key as an outside reader (pyarrow.dataset) sees the tree."""
    import pyarrow.dataset as ds

    tree = ds.dataset(store.trials_root(results), format="parquet", partitioning="hive")
    return tree.to_table(columns=["trial_key"])["trial_key"].to_pylist()
