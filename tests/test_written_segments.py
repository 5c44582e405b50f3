"""A process's compactions take the segments it wrote itself from memory, not decoding
each file again, and only while the file on disk is still the one it wrote."""

from __future__ import annotations

import os

import pyarrow.parquet as pq

from pipeline import compact, store
from tests.test_compact import _rows


def _segments(results) -> list:
    """Three segments of two trials each, written by this process."""
    return [store.write_rows(results, _rows(2, start))[0] for start in (0, 2, 4)]


def _compacted(results) -> list:
    folder = store.partition_dir(results, "fat", "top_right", 3)
    return sorted(folder.glob(f"{store.COMPACTED_PREFIX}*.parquet"))


def test_own_segments_are_merged_from_memory(tmp_path, monkeypatch):
    _segments(tmp_path / "own")
    read, real = [], store.read_file
    monkeypatch.setattr(store, "read_file", lambda *a: read.append(a[1]) or real(*a))
    compact.compact_store(tmp_path / "own")
    assert read == []
    for path in _segments(tmp_path / "other"):  # as another process would find them
        store.WRITTEN.forget(path)
    compact.compact_store(tmp_path / "other")
    assert len(read) == 3
    (own,), (other,) = _compacted(tmp_path / "own"), _compacted(tmp_path / "other")
    assert pq.read_table(own).equals(pq.read_table(other))
    assert pq.read_table(own).num_rows == 6


def test_a_changed_segment_is_read_from_disk(tmp_path):
    paths = _segments(tmp_path)
    data = bytearray(paths[1].read_bytes())
    data[len(data) // 3] ^= 0xFF  # damaged in place: a new mtime
    paths[1].write_bytes(bytes(data))
    done = compact.compact_store(tmp_path)
    assert [a for a, _ in done.moved] == [paths[1]]
    assert sorted(pq.read_table(_compacted(tmp_path)[0])["seed"].to_pylist()) == [0, 1, 4, 5]


def test_a_segment_damaged_with_its_mtime_restored_keeps_the_rows_written(tmp_path):
    paths = _segments(tmp_path)
    stat = paths[1].stat()
    data = bytearray(paths[1].read_bytes())
    data[len(data) // 3] ^= 0xFF
    paths[1].write_bytes(bytes(data))
    os.utime(paths[1], ns=(stat.st_atime_ns, stat.st_mtime_ns))
    done = compact.compact_store(tmp_path)
    assert done.moved == []  # the rows come from memory: what was written, not the damage
    assert sorted(pq.read_table(_compacted(tmp_path)[0])["seed"].to_pylist()) == list(range(6))
    assert not paths[1].exists()


def test_memory_is_bounded(tmp_path):
    written = store.WrittenSegments(max_rows=3)
    paths = _segments(tmp_path)
    tables = [pq.read_table(p) for p in paths]
    for path, table in zip(paths, tables, strict=True):
        written.remember(path, table)
    assert [written.table(p) is not None for p in paths] == [False, False, True]
    assert written.rows == 2
    written.forget(paths[2])
    assert written.table(paths[2]) is None and written.rows == 0
