"""Compaction killed (SIGKILL) at every step of its work loses nothing: the package's
readers count each trial once meanwhile, and the next compaction repairs the folder."""

from __future__ import annotations

import datetime
import subprocess
import sys

import pytest

from pipeline import compact, store
from tests.cli import raw_keys, table

# Run compaction in a child that kills itself at its n-th rename or deletion.
CHILD = """
import os, signal, sys
from pathlib import Path
from pipeline import compact
events, real_replace, real_unlink = [0], os.replace, Path.unlink
def step():
    if events[0] == int(sys.argv[2]):
        os.kill(os.getpid(), signal.SIGKILL)
    events[0] += 1
def replace(*a, **k):
    step(); return real_replace(*a, **k)
def unlink(self, *a, **k):
    step(); return real_unlink(self, *a, **k)
compact.os.replace, Path.unlink = replace, unlink
done = compact.compact_store(sys.argv[1])
print(events[0])
"""


def _rows(n: int, start: int = 0) -> list[dict]:
    return [
        {
            "algo": "fat",
            "pattern": "top_right",
            "M": 3,
            **dict.fromkeys(store.FILE_SCHEMA.names),
            "seed": seed,
            "success": True,
            "steps": 100 + seed,
            "path_length": 1.5 * seed,
            "sheep_in_goal": 50,
            "trial_key": f"{seed:024x}",
            "created_at": datetime.datetime(2026, 1, 1, tzinfo=datetime.UTC),
        }
        for seed in range(start, start + n)
    ]


def _store(results):
    """A compacted file of 4 trials and three segments (one repeating a trial)."""
    store.write_rows(results, _rows(4), prefix=store.COMPACTED_PREFIX)
    for start in (4, 6, 3):
        store.write_rows(results, _rows(2, start))
    return store.partition_dir(results, "fat", "top_right", 3)


def _child(results, kill_at: int) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", CHILD, str(results), str(kill_at)],
        capture_output=True,
        text=True,
        timeout=120,
    )


def _steps(tmp_path) -> int:
    _store(tmp_path)
    proc = _child(tmp_path, 10**6)
    assert proc.returncode == 0, proc.stderr
    return int(proc.stdout)


def test_compaction_counts_its_steps(tmp_path):
    # journal renamed into place, output renamed, 4 inputs deleted, journal deleted,
    # the output's key index renamed into place
    assert _steps(tmp_path) == 8


@pytest.mark.parametrize("kill_at", range(8))
def test_kill_9_at_any_step_of_compaction_loses_nothing(tmp_path, kill_at):
    folder = _store(tmp_path)
    expected = table(tmp_path)
    assert len(expected) == 8
    proc = _child(tmp_path, kill_at)
    assert proc.returncode == -9, proc.stderr
    pd_rows = table(tmp_path)  # the package's readers: every trial once, values unchanged
    assert pd_rows.equals(expected)
    seen = raw_keys(tmp_path)  # an outside reader: every trial, some perhaps twice
    assert set(seen) == set(expected["trial_key"])
    compact.compact_partition(tmp_path, folder)
    assert table(tmp_path).equals(expected)
    assert sorted(raw_keys(tmp_path)) == sorted(expected["trial_key"])
    left = sorted(p.name for p in folder.iterdir())
    assert len(left) == 3 and left[0] == ".lock" and left[2].startswith("part-"), left
    assert left[1] == f".{left[2][: -len('.parquet')]}.keys"  # its key index, rebuilt if lost
