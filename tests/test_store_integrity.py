"""The store's integrity defects of the one-file-per-trial layout (issue 15, 1-7), each
reproduced through the real CLI (run, report, verify, compact) on a real store."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipeline import store
from pipeline.report.cli import main as report_main
from tests.cli import RESULT_COLUMNS, SMALL, ran_counts, raw_keys, run_cli, table, tool_cli
from tests.test_store import write_legacy

SWEEP = ["-m", "algo=fat,proposed", "M=1", *SMALL]  # 2 jobs x 3 placements x 2 seeds


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("base")
    run_cli(results, *SWEEP)
    return results


@pytest.fixture()
def results(base, tmp_path) -> Path:
    copy = tmp_path / "results"
    shutil.copytree(base, copy)
    return copy


def _tree(results: Path) -> dict:
    """Every entry under trials/ with its size and mtime."""
    root = store.trials_root(results)
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(root.rglob("*"))}


def _summary(results: Path, out: Path, capsys) -> pd.DataFrame:
    assert report_main([f"results_dir={results}", f"out_dir={out}"]) == 0
    capsys.readouterr()
    return pd.read_csv(out / "summary.csv")


OVERLAP = ["-m", "algo=fat,proposed", "M=1,2", "n_seeds=3", "world.max_steps=100"]


@pytest.fixture(scope="module")
def alone(tmp_path_factory) -> pd.DataFrame:
    results = tmp_path_factory.mktemp("alone")
    run_cli(results, *OVERLAP)
    return table(results)


@pytest.mark.parametrize("n_sweeps", [2, 4])
def test_1_2_overlapping_sweeps_all_succeed_and_store_each_trial_once(tmp_path, alone, n_sweeps):
    procs = []
    for _ in range(n_sweeps):
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "pipeline.run",
                    *OVERLAP,
                    "executor.n_jobs=1",
                    f"results_dir={tmp_path}",
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        )
        time.sleep(0.5)
    for proc in procs:
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
    df = table(tmp_path)
    assert len(df) == len(alone) == 36 and df["trial_key"].is_unique
    pd.testing.assert_frame_equal(df[RESULT_COLUMNS], alone[RESULT_COLUMNS])
    assert sorted(raw_keys(tmp_path)) == sorted(df["trial_key"])  # once on disk, too


def test_2_a_trial_stored_twice_is_counted_once(results, tmp_path, capsys):
    once = _summary(results, tmp_path / "once", capsys)
    rows = table(results).to_dict("records")
    store.write_rows(results, rows)  # what an overlapping sweep leaves before compaction
    assert len(raw_keys(results)) == 2 * len(rows)
    twice = _summary(results, tmp_path / "twice", capsys)
    pd.testing.assert_frame_equal(twice, once)
    assert once["n_trials"].sum() == 12
    assert tool_cli("compact", results).returncode == 0
    assert len(raw_keys(results)) == len(rows)


def _flip_a_data_byte(path: Path, column: str = "steps") -> None:
    """Change the last byte of ``column``'s data in place, keeping size and mtime."""
    before = path.stat()
    chunk = (
        pq.ParquetFile(path).metadata.row_group(0).column(pq.read_schema(path).names.index(column))
    )
    offset = (
        (chunk.dictionary_page_offset or chunk.data_page_offset) + chunk.total_compressed_size - 1
    )
    data = bytearray(path.read_bytes())
    data[offset] ^= 0xFF
    path.write_bytes(bytes(data))
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert path.stat().st_size == before.st_size


def test_3_damage_in_place_with_mtime_restored_is_found_and_recomputed(results, capsys):
    folder = store.partition_dir(results, "fat", "top_right", 1)
    (victim,) = folder.glob("*.parquet")
    _flip_a_data_byte(victim)
    with pytest.warns(UserWarning, match=f"skipping damaged trial file {victim}"):
        assert len(store.read_trials(results)[0]) == 10
    proc = tool_cli("verify", results)
    assert proc.returncode == 1 and f"damaged trial file {victim}" in proc.stderr
    assert not victim.exists() and (results / "damaged").is_dir()
    assert ran_counts(run_cli(results, *SWEEP).stdout) == [2, 0]
    assert len(table(results)) == 12 and tool_cli("verify", results).returncode == 0


def test_3_7_an_old_cache_edited_or_a_directory_is_never_read(results, tmp_path, capsys):
    good = _summary(results, tmp_path / "good", capsys)
    rows = table(results)
    edited = rows.assign(steps=1, success=True)
    cache = results / "cache" / "algo=fat" / "pattern=top_right" / "M=1"
    cache.mkdir(parents=True)
    pq.write_table(pa.Table.from_pandas(pd.concat([edited, edited])), cache / "rows.parquet")
    as_dir = results / "cache" / "algo=proposed" / "pattern=top_right" / "M=1" / "rows.parquet"
    as_dir.mkdir(parents=True)
    (as_dir.parent / ".tmp-1-rows.parquet.part").write_bytes(b"x")
    assert ran_counts(run_cli(results, *SWEEP).stdout) == [0, 0]
    pd.testing.assert_frame_equal(_summary(results, tmp_path / "after", capsys), good)


def test_4_a_placement_named_twice_is_refused_before_any_trial(tmp_path):
    proc = run_cli(tmp_path, "pattern.names=[top_right,top_right]", *SMALL, check=False)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode != 0 and len(lines) == 1, proc.stderr
    assert "top_right more than once" in lines[0] and "Traceback" not in proc.stderr
    assert not store.trials_root(tmp_path).exists()


@pytest.mark.filterwarnings("ignore:skipping misplaced")
def test_5_a_file_in_another_algorithms_folder_is_misplaced_not_counted_not_deleted(results):
    source = store.partition_dir(results, "fat", "top_right", 1)
    target = store.partition_dir(results, "proposed", "top_right", 1)
    (compacted,) = source.glob("*.parquet")
    copied = target / compacted.name
    shutil.copy2(compacted, copied)
    fat = table(results).query("algo == 'fat'").iloc[0].to_dict()
    legacy = write_legacy(results, {**fat, "algo": "proposed"})
    before = table(results)
    with pytest.warns(UserWarning, match="misplaced"):
        df, _ = store.read_trials(results)
    assert len(df) == 12 and (df.groupby("algo").size() == 6).all()
    proc = tool_cli("verify", results)
    assert proc.returncode == 1
    assert f"misplaced trial file {copied}" in proc.stderr and str(legacy) in proc.stderr
    assert ran_counts(run_cli(results, *SWEEP).stdout) == [0, 0]
    assert tool_cli("compact", results).returncode == 0
    assert copied.exists() and legacy.exists()
    pd.testing.assert_frame_equal(table(results), before)


def test_6_stray_files_are_named_once_skipped_and_never_recomputed(results, tmp_path, capsys):
    folder = store.partition_dir(results, "fat", "top_right", 1)
    garbage, other, directory = folder / "foo.parquet", folder / "bar.parquet", folder / "x.parquet"
    garbage.write_bytes(b"not parquet at all")
    pq.write_table(pa.table({"x": [1, 2]}), other)
    directory.mkdir()
    for attempt in range(2):
        proc = run_cli(results, *SWEEP)
        assert ran_counts(proc.stdout) == [0, 0] and "recomput" not in proc.stderr
        for path in (garbage, other, directory):
            assert proc.stderr.count(f"{path}: not a trial file of this store") == 1
    assert len(_summary(results, tmp_path / "out", capsys)) > 0
    proc = tool_cli("verify", results)
    assert proc.returncode == 1 and "3 files not counted" in proc.stdout
    assert garbage.exists() and other.exists() and directory.is_dir()


def test_report_verify_and_a_warm_run_write_nothing_into_the_store(results, tmp_path, capsys):
    before = _tree(results)
    _summary(results, tmp_path / "out", capsys)
    assert tool_cli("verify", results).returncode == 0
    assert ran_counts(run_cli(results, *SWEEP).stdout) == [0, 0]
    assert _tree(results) == before
