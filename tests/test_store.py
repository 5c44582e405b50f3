"""The store through its API: trial keys across the robustness extension, segments and
their writer, one row per trial key, and stores of the old one-file-per-trial layout
read as they are and migrated by compaction with every key and value unchanged."""

from __future__ import annotations

import datetime
import os
import time
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipeline import compact, store
from pipeline.trial_rows import TrialSpec, params_from_columns, trial_row
from shepherding import Params
from shepherding.params import EXTENSION_DEFAULTS
from tests.cli import ran_counts, raw_keys, run_cli, table, tool_cli

# The key of this trial before the robustness fields existed (commit 1336cfc).
PLAIN_KEY = "1e1ec7a3023a64f465a4d4ac"
PROVENANCE = {"package_version": "test", "git_commit": None}


def test_a_plain_trial_keeps_its_key():
    assert TrialSpec("proposed", "bottom_left", 5, 0, Params()).key == PLAIN_KEY
    # a fault count of zero or a zero sigma is the plain model, whatever else is said
    same = Params(fault_count=0, fault_step=7, fault_mode="remove", noise_sigma=-0.0)
    assert TrialSpec("proposed", "bottom_left", 5, 0, same).key == PLAIN_KEY


@pytest.mark.parametrize(
    "changes",
    [
        {"fault_count": 1},
        {"fault_count": 1, "fault_step": 0},
        {"fault_count": 1, "fault_mode": "remove"},
        {"noise_sigma": 1.0},
    ],
)
def test_a_robustness_setting_is_a_different_trial(changes):
    keys = {TrialSpec("proposed", "bottom_left", 5, 0, Params(**changes)).key, PLAIN_KEY}
    assert len(keys) == 2


def test_keys_tell_every_robustness_setting_apart():
    settings = [
        Params(fault_count=k, fault_step=t, fault_mode=m)
        for k in (1, 2)
        for t in (0, 100)
        for m in ("freeze", "remove")
    ] + [Params(noise_sigma=s) for s in (0.5, 1, 2)]
    keys = {TrialSpec("fat", "top_right", 5, 3, p).key for p in settings}
    assert len(keys) == len(settings)


def _row(spec: TrialSpec, when=None) -> dict:
    when = when or datetime.datetime.now(datetime.UTC)
    return {**trial_row(spec), **PROVENANCE, "created_at": when}


OLD_NAMES = [n for n in store.FILE_SCHEMA.names if n not in EXTENSION_DEFAULTS]


def write_legacy(results, row: dict, old_schema: bool = False):
    """The old layout's writer, reproduced: one Parquet file per trial, named by its key,
    no footer metadata; ``old_schema`` leaves out the robustness columns (older still)."""
    folder = store.partition_dir(results, row["algo"], row["pattern"], row["M"])
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{k: row[k] for k in store.FILE_SCHEMA.names}], store.FILE_SCHEMA)
    path = folder / f"{row['trial_key']}.parquet"
    pq.write_table(table.select(OLD_NAMES) if old_schema else table, path, write_page_checksum=True)
    return path


SPECS = [
    TrialSpec("fat", p, 3, seed, Params(max_steps=60, alpha=0.0))
    for p in ("top_right", "surrounding")
    for seed in range(3)
]


@pytest.fixture(scope="module")
def rows():
    return [_row(s) for s in SPECS]


@pytest.fixture()
def old_store(tmp_path, rows):
    """The old layout: one file per trial (some in the schema before the robustness
    columns), the old row cache beside it, a temporary its writer left."""
    paths = [write_legacy(tmp_path, r, old_schema=i % 2 == 0) for i, r in enumerate(rows)]
    cache = tmp_path / "cache" / paths[0].parent.relative_to(store.trials_root(tmp_path))
    cache.mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows + rows), cache / "rows.parquet")  # doubled: ignored
    (paths[0].parent / f".tmp-1-{paths[0].name}.part").write_bytes(b"half")
    os.utime(paths[0].parent / f".tmp-1-{paths[0].name}.part", (1, 1))
    return tmp_path


def test_old_layout_is_read_as_it_is(old_store, rows):
    df = table(old_store)
    assert sorted(df["trial_key"]) == sorted(r["trial_key"] for r in rows)
    for name, value in EXTENSION_DEFAULTS.items():
        assert (df[name] == value).all(), name
    for _, stored in df.iterrows():
        spec = SPECS[[s.key for s in SPECS].index(stored["trial_key"])]
        assert params_from_columns(stored) == spec.params


def test_compact_migrates_the_old_layout_with_keys_and_values_unchanged(old_store):
    before = table(old_store)
    proc = tool_cli("compact", old_store)
    assert proc.returncode == 0, proc.stderr
    assert "6 files merged into 2 holding 6 trials" in proc.stdout
    after = table(old_store)
    pd.testing.assert_frame_equal(after, before)
    for folder in store.partitions(old_store):
        names = sorted(p.name for p in folder.iterdir())
        (data,) = [n for n in names if not n.startswith(".")]
        assert data.startswith("part-")  # the abandoned temporary is gone; the key index made
        assert names == [".lock", f".{data[: -len('.parquet')]}.keys", data]
    assert sorted(raw_keys(old_store)) == sorted(before["trial_key"])
    assert tool_cli("verify", old_store).returncode == 0


def test_a_sweep_over_an_old_store_runs_nothing_again(tmp_path):
    args = ["algo=fat", "M=1", "n_seeds=2", "world.max_steps=150"]
    run_cli(tmp_path / "new", *args)
    for _, row in table(tmp_path / "new").iterrows():
        write_legacy(tmp_path / "old", {**row.to_dict(), "git_commit": row["git_commit"]})
    before = table(tmp_path / "old")
    assert ran_counts(run_cli(tmp_path / "old", *args).stdout) == [0]
    pd.testing.assert_frame_equal(table(tmp_path / "old"), before)


def test_writer_flushes_by_count_by_time_and_on_close(tmp_path, rows):
    with store.SegmentWriter(tmp_path, max_rows=2, max_seconds=0.2) as writer:
        writer.append(rows[:3])  # two partitions' rows: one segment each
        assert writer.stored == 3 and len(raw_keys(tmp_path)) == 3
        writer.append(rows[3:4])
        deadline = time.monotonic() + 10
        while writer.stored < 4:  # nothing else happens: the timer writes it
            assert time.monotonic() < deadline
            time.sleep(0.05)
        writer.append(rows[4:] + rows[:2])  # keys already written are not written again
    assert writer.stored == 6 and sorted(raw_keys(tmp_path)) == sorted(s.key for s in SPECS)


def test_a_failed_write_raises_and_leaves_no_file(tmp_path, rows):
    folder = store.partition_dir(tmp_path, "fat", "top_right", 3)
    folder.parent.mkdir(parents=True)
    folder.write_text("a file where the folder goes")
    with pytest.raises(OSError):
        with store.SegmentWriter(tmp_path, max_rows=2) as writer:
            writer.append([rows[3], rows[0]])  # surrounding is written, top_right fails
    other = store.partition_dir(tmp_path, "fat", "surrounding", 3)
    assert writer.stored == 1
    assert store.scan_partition(tmp_path, other).table["trial_key"].to_pylist() == [
        rows[3]["trial_key"]
    ]
    assert [p.name for p in folder.parent.iterdir()] == ["M=3"]
    assert [p.name for p in other.iterdir() if not p.name.startswith("seg-")] == []


def test_one_row_per_key_keeps_the_latest(tmp_path, rows):
    early = datetime.datetime(2026, 1, 1, tzinfo=datetime.UTC)
    store.write_rows(tmp_path, rows)
    store.write_rows(tmp_path, [{**r, "created_at": early, "wall_time_s": -1.0} for r in rows])
    assert len(raw_keys(tmp_path)) == 12
    df = table(tmp_path)
    assert len(df) == 6 and (df["wall_time_s"] >= 0).all()
    assert store.count_trials(tmp_path) == 6
    folder = store.partition_dir(tmp_path, "fat", "top_right", 3)
    assert store.scan_partition(tmp_path, folder).duplicates == 3
    compact.compact_partition(tmp_path, folder)
    assert len(list(folder.glob("*.parquet"))) == 1 and len(raw_keys(tmp_path)) == 9
    pd.testing.assert_frame_equal(table(tmp_path), df)


def test_stored_keys_and_rows_of_a_job(tmp_path, rows):
    store.write_rows(tmp_path, rows)
    folder = store.partition_dir(tmp_path, "fat", "top_right", 3)
    wanted = [SPECS[0].key, SPECS[1].key, SPECS[4].key, "0" * 24]  # SPECS[4]: another folder
    found, scan = store.stored_keys(tmp_path, folder, wanted)
    assert found == {SPECS[0].key, SPECS[1].key} and scan.damaged == []
    got = store.stored_rows(tmp_path, folder, wanted).to_pylist()
    assert sorted(r["trial_key"] for r in got) == sorted(found)
    assert {r["steps"] for r in got} == {r["steps"] for r in rows[:2]}


def test_compaction_sorts_by_seed_and_grows_files_geometrically(tmp_path, rows):
    folder = store.partition_dir(tmp_path, "fat", "top_right", 3)
    for row in rows[2::-1]:  # seeds 2, 1, 0, one segment each
        store.write_rows(tmp_path, [row])
    compact.compact_partition(tmp_path, folder)
    (only,) = folder.glob("*.parquet")
    assert pq.read_table(only)["seed"].to_pylist() == [0, 1, 2]
    assert pq.ParquetFile(only).metadata.row_group(0).column(0).compression == "ZSTD"
    big = [{**rows[0], "seed": s, "trial_key": f"{s:024x}"} for s in range(100)]
    store.write_rows(tmp_path, big, prefix=store.COMPACTED_PREFIX)  # a large compacted file
    compact.compact_partition(tmp_path, folder)  # nothing new: nothing rewritten
    assert len(list(folder.glob("*.parquet"))) == 2
    sizes = []
    for seed in (7, 8, 9):  # one new row at a time
        store.write_rows(tmp_path, [{**rows[0], "seed": seed, "trial_key": f"{seed:024x}"[::-1]}])
        compact.compact_partition(tmp_path, folder)
        sizes.append(sorted(pq.ParquetFile(p).metadata.num_rows for p in folder.glob("*.parquet")))
    # the 3-row file is carried along only once K - 1 = 3 files are of its size; never the 100
    assert sizes == [[1, 3, 100], [1, 1, 3, 100], [6, 100]]
    store.write_rows(tmp_path, [{**big[50], "wall_time_s": 9.0}])  # a trial stored again
    compact.compact_partition(tmp_path, folder)  # takes the file holding it along
    assert sorted(pq.ParquetFile(p).metadata.num_rows for p in folder.glob("*.parquet")) == [6, 100]
    assert pq.read_table(folder).to_pandas()["trial_key"].is_unique


def test_compaction_carries_files_like_a_counter_in_base_4():
    a, b, c, d, e = (Path(f"part-{x}.parquet") for x in "abcde")
    assert store.TIER_FANIN == 4
    assert compact.carried([], 10) == []
    assert compact.carried([(10, a), (30, b)], 10) == []  # two of its size: not yet
    assert compact.carried([(10, a), (30, b), (39, c)], 10) == [a, b, c]
    assert compact.carried([(10, a), (30, b), (40, c)], 10) == []  # 40 is the next size
    # 10 + 10 + 10 + 10 = 40 rows, then on to the next size (40 to 159 rows) if 3 are there
    sizes = [(10, a), (10, b), (10, c), (40, d), (150, e)]
    assert compact.carried([*sizes, (160, Path("f"))], 10) == [a, b, c]
    assert compact.carried([*sizes, (159, Path("g"))], 10) == [a, b, c, d, e, Path("g")]
    assert compact.carried([(0, a), (store.MAX_FILE_ROWS, b)], 10 * store.MAX_FILE_ROWS) == [a]
    # smaller than the new rows: cheaper to rewrite than they are, so taken along at once
    assert compact.carried([(5, a), (100, b)], 10) == [a]
    assert compact.carried([(5, a), (100, b)], 200) == [a, b]


def test_abandoned_temporaries_are_only_those_of_dead_writers(tmp_path):
    live = tmp_path / f".tmp-{os.getpid()}-0123abcd-{store.HOST}.part"
    dead = tmp_path / f".tmp-999999999-0123abcd-{store.HOST}.part"
    other_host = tmp_path / ".tmp-999999999-0123abcd-elsewhere.part"
    for path in (live, dead, other_host):
        path.write_bytes(b"x")
    assert not compact.abandoned(live) and compact.abandoned(dead)
    assert not compact.abandoned(other_host)
    assert compact.abandoned(other_host, now=time.time() + store.TEMP_MAX_AGE_S + 1)
    assert not compact.abandoned(tmp_path / "gone.part")
