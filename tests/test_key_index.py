"""The key index beside each compacted file: a job's lookup reads it instead of the key
column, and an index that is missing, stale, damaged, moved or wrong is never trusted
over the files (refused at lookup and rebuilt by compaction, or found by verify); the
policy of compacting at a job's end; compaction's fsync before it deletes its inputs."""

from __future__ import annotations

import shutil

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipeline import compact, key_index, store
from tests.cli import SMALL, ran_counts, run_cli, table, tool_cli
from tests.test_compact import _rows

FOLDER = ("fat", "top_right", 3)


@pytest.fixture()
def folder(tmp_path):
    """A compacted folder of 300 trials (keys 0..299 as 24 hex digits) and its index."""
    store.write_rows(tmp_path, _rows(300))
    where = store.partition_dir(tmp_path, *FOLDER)
    compact.compact_partition(tmp_path, where)
    return where


def _only(folder):
    (path,) = folder.glob("part-*.parquet")
    return path


def _lookup(folder, keys):
    return store.stored_keys(folder.parents[3], folder, keys)


STORED, ABSENT = [f"{s:024x}" for s in (0, 150, 299)], [f"{s:024x}" for s in (300, 10**9)]


def test_a_lookup_reads_the_index_not_the_key_column(folder, monkeypatch):
    assert key_index.index_path(_only(folder)).is_file()
    read = []
    real = store.read_files
    monkeypatch.setattr(store, "read_files", lambda r, f, c: read.extend(f) or real(r, f, c))
    found, scan = _lookup(folder, STORED + ABSENT)
    assert found == set(STORED) and read == [] and scan.unindexed == () and scan.files == 1


def _flip(path, offset):
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x01
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("where", ["header", "keys", "block crcs"])
def test_a_damaged_index_is_refused_then_rebuilt_by_compaction(folder, where):
    index = key_index.index_path(_only(folder))
    header = len(index.read_bytes().split(b"\n", 1)[0]) + 1
    _flip(index, {"header": 30, "keys": header + 8 * 150, "block crcs": -2}[where])
    found, scan = _lookup(folder, STORED + ABSENT)
    assert found == set(STORED) and scan.unindexed == (_only(folder),)
    assert compact.due(scan, segments=0)
    compact.compact_partition(folder.parents[3], folder)
    assert _lookup(folder, STORED)[1].unindexed == ()


def test_an_index_of_another_file_or_folder_is_refused(folder, tmp_path):
    path, index = _only(folder), key_index.index_path(_only(folder))
    elsewhere = store.partition_dir(tmp_path, "proposed", "top_right", 3)  # copied, with index
    elsewhere.mkdir(parents=True)
    shutil.copy2(path, elsewhere / path.name)
    shutil.copy2(index, elsewhere / index.name)
    found, scan = _lookup(elsewhere, STORED)
    assert found == set() and scan.misplaced == [elsewhere / path.name]
    store.write_rows(tmp_path, _rows(5, start=1000), prefix=store.COMPACTED_PREFIX)
    (other,) = [p for p in folder.glob("part-*.parquet") if p != path]
    other.replace(path)  # another file under the indexed file's name, the index left
    found, scan = _lookup(folder, STORED + [f"{1000:024x}"])
    assert found == {f"{1000:024x}"} and scan.unindexed == (path,)


def test_verify_rebuilds_an_index_that_does_not_hold_its_files_keys(tmp_path):
    results = tmp_path / "results"
    run_cli(results, "algo=fat", "M=1", *SMALL)
    path = next(store.trials_root(results).rglob("part-*.parquet"))
    where = store.partition_name("fat", path.parent.parent.name.split("=")[1], 1)
    keys = pq.read_table(path)["trial_key"].to_pylist()
    store.index_file(results, path, ["f" * 24] + keys[1:])  # well formed, but wrong
    assert key_index.lookup(path, where, key_index.codes(["f" * 24])) is not None
    proc = tool_cli("verify", results)
    assert proc.returncode == 0 and f"key index of {path} did not match it: rebuilt" in proc.stderr
    assert key_index.matches(path, where, keys)


def test_verify_recomputes_every_rows_key(tmp_path):
    """A row whose values were edited and its file rewritten with valid checksums."""
    results = tmp_path / "results"
    run_cli(results, "algo=fat", "M=1", *SMALL)
    path = next(store.trials_root(results).rglob("part-*.parquet"))
    data = pq.read_table(path)
    d4 = data["d4"].to_pylist()
    d4[0] += 1.0
    data = data.set_column(data.schema.get_field_index("d4"), "d4", pa.array(d4, pa.float64()))
    pq.write_table(data, path, write_page_checksum=True)  # footer metadata kept
    proc = tool_cli("verify", results)
    assert proc.returncode == 1
    assert f"{path}: 1 rows whose values do not hash to their trial_key" in proc.stderr
    assert not path.exists()
    assert ran_counts(run_cli(results, "algo=fat", "M=1", *SMALL).stdout) == [2]
    assert len(table(results)) == 6 and tool_cli("verify", results).returncode == 0


def test_a_store_without_indexes_is_read_in_full_and_indexed_by_the_next_run(tmp_path):
    """A store as the code before the index wrote it: the same files, no ``.keys``."""
    results = tmp_path / "results"
    sweep = ["-m", "algo=fat,proposed", "M=1", *SMALL]
    run_cli(results, *sweep)
    before = table(results)
    indexes = list(store.trials_root(results).rglob(".*.keys"))
    assert len(indexes) == 6
    for index in indexes:
        index.unlink()
    assert ran_counts(run_cli(results, *sweep).stdout) == [0, 0]
    assert sorted(store.trials_root(results).rglob(".*.keys")) == sorted(indexes)
    assert table(results).equals(before)


def test_a_job_compacts_only_when_due():
    scan = store.Scan(pa.table({}), [], [], [], 0, 0, 0)
    assert not compact.due(scan, segments=1)
    assert compact.due(scan._replace(loose=compact.COMPACT_AT - 1), segments=1)
    assert not compact.due(scan._replace(loose=compact.COMPACT_AT), segments=0)
    assert compact.due(scan._replace(legacy=1), segments=0)
    assert compact.due(scan._replace(damaged=["x"]), segments=0)
    assert compact.due(scan._replace(unindexed=("x",)), segments=0)


def test_compaction_puts_its_output_on_the_disk_before_deleting_inputs(tmp_path, monkeypatch):
    events = []
    monkeypatch.setattr(store, "fsync", lambda path: events.append(("fsync", path.name)))
    real = compact.Path.unlink

    def unlink(self, **options):
        events.append(("unlink", self.name))
        return real(self, **options)

    monkeypatch.setattr(compact.Path, "unlink", unlink)
    store.write_rows(tmp_path, _rows(3))
    folder = store.partition_dir(tmp_path, *FOLDER)
    compact.compact_partition(tmp_path, folder)
    first_unlink = next(i for i, (kind, _) in enumerate(events) if kind == "unlink")
    synced = [name for kind, name in events[:first_unlink] if kind == "fsync"]
    assert synced[-1] == folder.name and synced[0].startswith(store.TEMP_PREFIX), events
