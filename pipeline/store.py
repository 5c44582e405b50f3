"""Trial storage: Parquet files in Hive folders, written in batches and compacted.

Layout: ``<results_dir>/trials/algo=<a>/pattern=<p>/M=<m>/`` holds three kinds of file,
all one table to ``pandas.read_parquet``, ``pyarrow.dataset``, DuckDB and Polars (the
partition keys live in the folder names only):

- ``seg-*.parquet``: a write-ahead segment, one batch of rows as the driver received
  them (:class:`SegmentWriter`);
- ``part-*.parquet``: a compacted file, segments merged and sorted by seed
  (:func:`compact_partition`);
- ``<trial_key>.parquet``: one trial, as stores written before segments existed; read
  as they are, merged by the next compaction.

Every file is written to a temporary ``.tmp-<pid>-<random>-<host>.part`` beside it and
renamed, so a reader sees a file whole or not at all, and carries page checksums, so
damage is detected when it is read. A segment or compacted file records its partition
in its footer (``shepherding.partition``): one found in another folder is misplaced,
never counted. Overlapping writers may store a trial twice; every reader here keeps one
row per ``trial_key`` (the latest ``created_at``), and compaction removes the others.
There is no cache: lookups read the key column, reports read every file in full.

Schema evolution: files written before the robustness fields existed lack their
columns; they are read with those columns at the plain model's values
(:data:`shepherding.params.EXTENSION_DEFAULTS`), which is what those trials ran, and
keep their trial keys, so nothing stored is recomputed.
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import re
import secrets
import socket
import threading
import time
import warnings
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from pipeline import key_index
from pipeline.trial_rows import TrialSpec, params_from_columns
from shepherding import MODEL_VERSION, Params
from shepherding.params import EXTENSION_DEFAULTS
from shepherding.results import METRICS

PARTITIONING = ds.partitioning(
    pa.schema([("algo", pa.string()), ("pattern", pa.string()), ("M", pa.int64())]), flavor="hive"
)
_PARAM_TYPES = {"int": pa.int64(), "float": pa.float64(), "str": pa.string()}
# What a trial measured: the stored result columns (the metrics table), after the seed.
RESULT_FIELDS = [(m.name, pa.from_numpy_dtype(m.dtype)) for m in METRICS]
FILE_SCHEMA = pa.schema(
    [("seed", pa.int64())]
    + RESULT_FIELDS
    + [(f.name, _PARAM_TYPES[f.type]) for f in dataclasses.fields(Params) if f.name != "goal"]
    + [
        ("goal_x", pa.float64()),
        ("goal_y", pa.float64()),
        ("trial_key", pa.string()),
        ("model_version", pa.int64()),
        ("package_version", pa.string()),
        ("git_commit", pa.string()),
        ("created_at", pa.timestamp("us", tz="UTC")),
        ("wall_time_s", pa.float64()),
    ]
)

SEGMENT_PREFIX, COMPACTED_PREFIX = "seg-", "part-"
LEGACY_NAME = re.compile(r"^[0-9a-f]{24}\.parquet$")
TEMP_PREFIX, TEMP_SUFFIX = ".tmp-", ".part"  # never matches *.parquet, hidden from readers
TEMP_NAME = re.compile(r"^\.tmp-(\d+)-[0-9a-f]{8}-(.*)\.part$")
TEMP_MAX_AGE_S = 3600.0  # a temporary this old is abandoned whoever wrote it
JOURNAL_PREFIX, LOCK_NAME = ".compact-", ".lock"
PARTITION_META = b"shepherding.partition"
ROW_GROUP_ROWS = 131_072
# Dictionary-encoded columns: the text ones with few values. The others are written
# plain (a trial key never repeats; zstd packs repeated numbers as well), which is as
# small and quicker: 800 rows in 2.5 ms instead of 3.6 with zstd.
DICTIONARY_COLUMNS = [f.name for f in FILE_SCHEMA if f.type == pa.string()]
DICTIONARY_COLUMNS.remove("trial_key")
MAX_FILE_ROWS = 1_048_576  # a compacted file never grows beyond this; later ones start beside it
TIER_FANIN = 4  # compacted files of one size merge once there are this many (compact.carried)
HOST = socket.gethostname()


def trials_root(results_dir) -> Path:
    return Path(results_dir) / "trials"


def partition_dir(results_dir, algo: str, pattern: str, M: int) -> Path:
    return trials_root(results_dir) / f"algo={algo}" / f"pattern={pattern}" / f"M={M}"


class StoreArgumentError(Exception):
    """A bad command line of a store tool (compact, verify): the message and exit code."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


def store_argument(argv: list[str]) -> Path:
    """The ``results_dir=<folder>`` (default ``results``) of a store tool's command line,
    whose trial store must exist; else StoreArgumentError (exit 2: bad argument, 1: no
    store)."""
    results_dir = Path("results")
    for arg in argv:
        key, sep, value = arg.partition("=")
        if key != "results_dir" or not sep or not value:
            raise StoreArgumentError(f"{arg!r} is not allowed: use results_dir=<folder>", 2)
        results_dir = Path(value)
    root = trials_root(results_dir)
    if not root.is_dir():
        raise StoreArgumentError(f"no trial store at {root} (no such folder)", 1)
    return results_dir


def partitions(results_dir) -> list[Path]:
    """Every trial folder algo=*/pattern=*/M=* under the store."""
    return sorted(p for p in trials_root(results_dir).glob("algo=*/pattern=*/M=*") if p.is_dir())


def partition_of(results_dir, folder: Path) -> dict:
    """{'algo', 'pattern', 'M'} from a trial folder's path."""
    parts = dict(p.split("=", 1) for p in Path(folder).relative_to(trials_root(results_dir)).parts)
    return {"algo": parts["algo"], "pattern": parts["pattern"], "M": int(parts["M"])}


# ---------------------------------------------------------------- writing


def write_rows(
    results_dir, rows: list[dict], prefix: str = SEGMENT_PREFIX, sync: bool = False
) -> list[Path]:
    """Store rows (dicts as made by :func:`pipeline.trial_rows.trial_row` plus provenance)
    as one new segment file per partition, each atomically (``sync``: see
    :func:`write_group`). An OSError (disk full, read-only store) propagates, and no
    partial file is left behind."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        groups.setdefault((row["algo"], row["pattern"], row["M"]), []).append(row)
    return [write_group(results_dir, w, group, prefix, sync) for w, group in groups.items()]


def write_group(
    results_dir, where: tuple, rows: list[dict], prefix: str = SEGMENT_PREFIX, sync: bool = False
) -> Path:
    """Rows of one partition ``where`` = (algo, pattern, M) as one new file, atomically
    (with ``sync``, the file and then its folder are fsynced: see :func:`publish`)."""
    folder = partition_dir(results_dir, *where)
    table = pa.Table.from_pylist(rows, FILE_SCHEMA)  # the schema's columns only
    temp = write_temp(table, folder, partition_meta(*where), sync=sync)
    path = publish(temp, folder / new_name(prefix), sync)
    if prefix == SEGMENT_PREFIX:
        WRITTEN.remember(path, table)
    return path


def write_trial(results_dir, row: dict) -> Path:
    """Store one trial row as its own segment (tests and small tools)."""
    return write_rows(results_dir, [row])[0]


def new_name(prefix: str) -> str:
    """Unique, and in creation order by name: <prefix><time ns, hex>-<random>.parquet."""
    return f"{prefix}{time.time_ns():016x}-{secrets.token_hex(6)}.parquet"


def partition_meta(algo: str, pattern: str, M: int) -> dict:
    """The footer entry naming a file's partition."""
    return {PARTITION_META: partition_name(algo, pattern, M).encode()}


def partition_name(algo: str, pattern: str, M: int) -> str:
    return f"algo={algo}/pattern={pattern}/M={M}"


def temp_path(folder: Path) -> Path:
    return folder / f"{TEMP_PREFIX}{os.getpid()}-{secrets.token_hex(4)}-{HOST}{TEMP_SUFFIX}"


def write_temp(
    table: pa.Table, folder: Path, metadata: dict, compacted: bool = False, sync: bool = False
) -> Path:
    """``table`` as a finished Parquet file under a temporary name in ``folder``
    (segments: snappy and no column statistics, quick to write; compacted files: zstd,
    with statistics for outside readers' filters); with ``sync``, its content is on the
    disk (fsync) when this returns. Written through a plain file: pyarrow resolving a
    path's filesystem cost a tenth of a segment's write."""
    folder.mkdir(parents=True, exist_ok=True)
    temp = temp_path(folder)
    try:
        with pa.OSFile(str(temp), "wb") as sink:
            pq.write_table(
                table.replace_schema_metadata(metadata),
                sink,
                compression="zstd" if compacted else "snappy",
                row_group_size=ROW_GROUP_ROWS,
                use_dictionary=DICTIONARY_COLUMNS,
                write_statistics=compacted,
                write_page_checksum=True,
            )
        if sync:
            fsync(temp)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    return temp


def fsync(path: Path) -> None:
    """Flush a file's (or a folder's entries') data to the disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def publish(temp: Path, final: Path, sync: bool = False) -> Path:
    """Rename a finished temporary into place; with ``sync``, the rename itself is on the
    disk (the folder fsynced) when this returns, so it survives a power loss."""
    try:
        os.replace(temp, final)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    if sync:
        fsync(final.parent)
    return final


class WrittenSegments:
    """The rows of the segments this process wrote, by path, so that its own compactions
    take them from memory instead of decoding each file again (about 1 ms a segment:
    most of a job's compaction). A segment is taken from here only while its file is
    still the one written (same inode, size and mtime); any other file, or one changed
    since, is read from disk with its page checksums. At most ``max_rows`` rows are
    kept (about 440 bytes each), the oldest forgotten first."""

    def __init__(self, max_rows: int = 65_536):
        self.max_rows, self.rows = max_rows, 0
        self._tables: dict[Path, tuple[tuple, pa.Table]] = {}
        self._lock = threading.Lock()

    def remember(self, path: Path, table: pa.Table) -> None:
        identity = _identity(path)
        with self._lock:
            self._tables[path] = (identity, table)
            self.rows += table.num_rows
            while self.rows > self.max_rows:
                _, oldest = self._tables.pop(next(iter(self._tables)))
                self.rows -= oldest.num_rows

    def table(self, path: Path) -> pa.Table | None:
        """The rows written to ``path``, or None if they are not known here or the file
        is no longer the one written."""
        with self._lock:
            identity, table = self._tables.get(path, (None, None))
        if table is None or _identity(path) != identity:
            return None
        return table

    def forget(self, path: Path) -> None:
        with self._lock:
            _, table = self._tables.pop(path, (None, None))
            self.rows -= 0 if table is None else table.num_rows


def _identity(path: Path) -> tuple | None:
    try:
        stat = os.stat(path)
    except OSError:
        return None
    return stat.st_ino, stat.st_size, stat.st_mtime_ns


WRITTEN = WrittenSegments()


class SegmentWriter:
    """Rows arriving from workers, buffered per partition and written as segments:
    whenever ``max_rows`` are waiting, at least every ``max_seconds`` (one clock thread
    per process keeps time while the caller waits for workers), and on :meth:`close`.
    A kill -9 loses at most the rows of the last ``max_seconds``; a power loss, without
    ``sync``, also what the OS had not yet written back (see the README). ``stored``
    counts rows durably written, ``segments`` the segments written per folder. An
    OSError of a write propagates from :meth:`append` or :meth:`close`; the rows it
    could not write stay buffered (the next flush retries them). A trial key appended
    twice is written once."""

    def __init__(
        self, results_dir, max_rows: int = 2048, max_seconds: float = 2.0, sync: bool = False
    ):
        self.results_dir, self.max_rows, self.max_seconds = results_dir, max_rows, max_seconds
        self.sync = sync
        self.stored = 0
        self.segments: dict[Path, int] = {}
        self._buffers: dict[tuple, list[dict]] = {}
        self._waiting = 0
        self._keys: set[str] = set()
        self._since = 0.0
        self._error: BaseException | None = None
        self._lock = threading.Lock()
        _CLOCK.watch(self)

    def append(self, rows: Iterable[dict]) -> None:
        self._raise_pending()
        with self._lock:
            for row in rows:
                key = row["trial_key"]
                if key not in self._keys:
                    self._keys.add(key)
                    if not self._waiting:
                        self._since = time.monotonic()
                    where = (row["algo"], row["pattern"], row["M"])
                    self._buffers.setdefault(where, []).append(row)
                    self._waiting += 1
            if self._waiting >= self.max_rows:
                self._flush()

    def close(self) -> None:
        """Write what is buffered and stop watching the time (idempotent)."""
        _CLOCK.forget(self)
        self._raise_pending()
        with self._lock:
            self._flush()

    def __enter__(self) -> SegmentWriter:
        return self

    def __exit__(self, kind, error, trace) -> None:
        if error is None or not isinstance(error, OSError):
            self.close()  # also on Ctrl-C: keep what has arrived
        else:
            _CLOCK.forget(self)

    def _flush(self) -> None:
        """Write the buffers, a segment per partition; what was written leaves the buffer
        even when a later partition's write fails."""
        for where in list(self._buffers):
            rows = self._buffers[where]
            (written,) = write_rows(self.results_dir, rows, SEGMENT_PREFIX, self.sync)
            folder = written.parent
            del self._buffers[where]
            self._waiting -= len(rows)
            self.stored += len(rows)
            self.segments[folder] = self.segments.get(folder, 0) + 1

    def flush_if_due(self) -> None:
        """Called by the clock thread: write the buffer once it is ``max_seconds`` old;
        an error is kept for the caller's thread."""
        with self._lock:
            if self._error is None and self._waiting:
                if time.monotonic() - self._since >= self.max_seconds:
                    try:
                        self._flush()
                    except BaseException as err:
                        self._error = err

    def _raise_pending(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error


class _Clock:
    """One daemon thread per process that lets every open writer flush when due."""

    def __init__(self, tick: float = 0.1):
        self.tick, self.writers, self.lock, self.thread = tick, set(), threading.Lock(), None

    def watch(self, writer: SegmentWriter) -> None:
        with self.lock:
            self.writers.add(writer)
            if self.thread is None or not self.thread.is_alive():
                self.thread = threading.Thread(target=self._run, daemon=True)
                self.thread.start()

    def forget(self, writer: SegmentWriter) -> None:
        with self.lock:
            self.writers.discard(writer)

    def _run(self) -> None:
        while True:
            time.sleep(self.tick)
            with self.lock:
                writers = list(self.writers)
            for writer in writers:
                writer.flush_if_due()


_CLOCK = _Clock()


# ---------------------------------------------------------------- reading


class Scan(NamedTuple):
    """What one trial folder holds: ``table`` of its valid rows (one per trial key), and
    the files not counted: ``damaged`` (unreadable or not this store's schema),
    ``misplaced`` (a trial file of another folder), ``foreign`` (not a trial file of
    this store at all); ``files`` read, of which ``loose`` are not compacted yet
    (``legacy`` of them one-trial files of the old layout), ``duplicates``, rows of a
    key already read, and (lookups only) the compacted files ``unindexed``, whose key
    index was missing or not valid."""

    table: pa.Table
    damaged: list[Path]
    misplaced: list[Path]
    foreign: list[Path]
    files: int
    loose: int
    duplicates: int
    legacy: int = 0
    unindexed: tuple = ()


def scan_partition(results_dir, folder: Path, columns: list[str] | None = None) -> Scan:
    """Read ``folder``'s files (only ``columns`` of segments and compacted files, page
    checksums verified), one row per trial key; nothing is written."""
    columns = FILE_SCHEMA.names if columns is None else columns
    schema = pa.schema([FILE_SCHEMA.field(c) for c in columns])
    foreign = []
    files = trial_files(folder, foreign)
    tables, read, damaged, misplaced = read_files(results_dir, files, columns)
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    unique = one_row_per_key(table)
    duplicates = table.num_rows - unique.num_rows
    loose = sum(kind != "compacted" for _, kind in files)
    legacy = sum(kind == "legacy" for _, kind in files)
    return Scan(unique, damaged, misplaced, foreign, len(read), loose, duplicates, legacy)


def read_files(results_dir, files: list[tuple[Path, str]], columns: list[str]) -> tuple:
    """(tables, paths read, damaged paths, misplaced paths) of ``files`` (path, kind) of
    one folder. One-trial files of the old layout are read in one scan (a file a second,
    not a hundred), one by one only when one of them is not valid."""
    tables, read, damaged, misplaced = [], [], [], []
    legacy = [p for p, kind in files if kind == "legacy"]
    if len(legacy) > 1:
        try:
            tables.append(_read_legacy_batch(results_dir, legacy).select(columns))
        except (OSError, ValueError, pa.ArrowException):
            pass
        else:
            read += legacy
            files = [(p, kind) for p, kind in files if kind != "legacy"]
    for path, kind in files:
        try:
            table = read_file(results_dir, path, kind, columns)
        except MisplacedError:
            misplaced.append(path)
        except (OSError, ValueError, pa.ArrowException):
            damaged.append(path)
        else:
            tables.append(table)
            read.append(path)
    return tables, read, damaged, misplaced


def one_row_per_key(table: pa.Table) -> pa.Table:
    """``table`` keeping, for a trial key stored more than once, its latest row (by
    created_at, when read)."""
    keys = table["trial_key"]
    if pc.count_distinct(keys).as_py() == table.num_rows:
        return table
    order = [("trial_key", "ascending")]
    if "created_at" in table.column_names:
        order.append(("created_at", "descending"))
    table = table.take(pc.sort_indices(table, sort_keys=order))
    keys = table["trial_key"].combine_chunks()
    first = pc.not_equal(keys[1:], keys[:-1])
    return table.filter(pa.concat_arrays([pa.array([True]), first]))


class MisplacedError(Exception):
    """A trial file whose content says it belongs to another folder."""


def trial_files(folder: Path, foreign: list[Path]) -> list[tuple[Path, str]]:
    """(path, kind) of the trial files in ``folder``, compacted first; any other
    ``*.parquet`` entry is appended to ``foreign``."""
    try:
        entries = sorted(os.scandir(folder), key=lambda e: e.name)
    except (FileNotFoundError, NotADirectoryError):
        return []
    found = {"compacted": [], "segment": [], "legacy": []}
    for entry in entries:
        if not entry.name.endswith(".parquet"):
            continue
        kind = _kind(entry.name)
        if kind is None or not entry.is_file(follow_symlinks=False):
            foreign.append(Path(entry.path))
        else:
            found[kind].append((Path(entry.path), kind))
    return found["compacted"] + found["segment"] + found["legacy"]


def _kind(name: str) -> str | None:
    if name.startswith(COMPACTED_PREFIX):
        return "compacted"
    if name.startswith(SEGMENT_PREFIX):
        return "segment"
    return "legacy" if LEGACY_NAME.match(name) else None


def read_file(results_dir, path: Path, kind: str, columns: list[str]) -> pa.Table:
    with pa.OSFile(str(path)) as source:  # a plain file: no filesystem lookup per file
        parquet = pq.ParquetFile(source, page_checksum_verification=True)
        if kind == "legacy":
            return _read_legacy(results_dir, path, parquet).select(columns)
        schema = parquet.schema_arrow
        found = (schema.metadata or {}).get(PARTITION_META)
        if {PARTITION_META: found} != partition_meta(**partition_of(results_dir, path.parent)):
            raise MisplacedError
        current = schema.remove_metadata().equals(FILE_SCHEMA)  # as written today: quick
        if not current and upgrade(schema.empty_table()).schema.remove_metadata() != FILE_SCHEMA:
            raise ValueError("not this store's schema")
        names = set(schema.names)
        missing = [c for c in columns if c not in names]
        table = parquet.read([c for c in columns if c not in missing], use_threads=False)
    if not current:
        table = upgrade(table, pa.schema([FILE_SCHEMA.field(c) for c in columns]))
    return table.select(columns).replace_schema_metadata(None)


def _read_legacy(results_dir, path: Path, parquet: pq.ParquetFile) -> pa.Table:
    """A one-trial file of the old layout: one row whose key is the file's name and
    follows from the folder's algo, pattern, M and the row's own seed and parameters."""
    table = upgrade(parquet.read(use_threads=False)).replace_schema_metadata(None)
    if table.schema != FILE_SCHEMA:
        raise ValueError("not this store's schema")
    if table.num_rows != 1 or table["trial_key"][0].as_py() != path.stem:
        raise ValueError("not one row of this trial")
    row = table.to_pylist()[0]
    if row["model_version"] == MODEL_VERSION:
        where = partition_of(results_dir, path.parent)
        spec = TrialSpec(where["algo"], where["pattern"], where["M"], row["seed"], _params(row))
        if spec.key != path.stem:
            raise MisplacedError
    return table


_CHECKED = ds.ParquetFileFormat(
    default_fragment_scan_options=ds.ParquetFragmentScanOptions(page_checksum_verification=True)
)


def _read_legacy_batch(results_dir, paths: list[Path]) -> pa.Table:
    """One-trial files of one folder in one scan; a ValueError unless every file is what
    :func:`_read_legacy` accepts (columns it lacks are read as null: the robustness ones
    become their defaults, any other makes the batch fail)."""
    data = ds.dataset([str(p) for p in paths], schema=FILE_SCHEMA, format=_CHECKED)
    table = data.to_table(columns=[*FILE_SCHEMA.names, "__filename"])
    stems = [Path(name).stem for name in table["__filename"].to_pylist()]
    if len(set(stems)) != len(paths) or stems != table["trial_key"].to_pylist():
        raise ValueError("not one row per trial file")
    table = table.drop_columns(["__filename"])
    for i, name in enumerate(FILE_SCHEMA.names):
        if name in EXTENSION_DEFAULTS:
            table = table.set_column(i, name, pc.fill_null(table[name], EXTENSION_DEFAULTS[name]))
        elif name != "git_commit" and table[name].null_count:
            raise ValueError(f"{name} missing")
    where = partition_of(results_dir, paths[0].parent)
    for row in table.to_pylist():
        if row["model_version"] == MODEL_VERSION:
            spec = TrialSpec(where["algo"], where["pattern"], where["M"], row["seed"], _params(row))
            if spec.key != row["trial_key"]:
                raise ValueError("misplaced")
    return table


def _params(row: dict) -> Params:
    try:
        return params_from_columns(row)
    except (TypeError, ValueError) as err:
        raise ValueError(f"parameters not valid: {err}") from None


def upgrade(table: pa.Table, schema: pa.Schema = None) -> pa.Table:
    """``table`` with any missing robustness column added at its default and any missing
    metric (one stored before it existed) blank, columns in ``schema``'s order (default
    FILE_SCHEMA) when it then has exactly its columns; any other difference is left for
    the caller's schema check to refuse."""
    schema = FILE_SCHEMA if schema is None else schema
    missing = {**EXTENSION_DEFAULTS, **{m.name: None for m in METRICS}}
    for name, default in missing.items():
        if name not in table.column_names and name in schema.names:
            field = schema.field(name)
            table = table.append_column(field, pa.array([default] * table.num_rows, field.type))
    if sorted(table.column_names) == sorted(schema.names):
        table = table.select(schema.names)
    return table


def stored_keys(results_dir, folder: Path, keys: Iterable[str]) -> tuple[set[str], Scan]:
    """Which of ``keys`` ``folder`` holds, and the scan (its table: the keys found).
    A compacted file is asked through its key index (:mod:`pipeline.key_index`), so the
    cost follows ``keys``, not the folder's size; any other file, or one whose index is
    not valid, by reading its key column."""
    keys = list(keys)
    foreign = []
    files = trial_files(folder, foreign)
    wanted = key_index.codes(keys)
    where = partition_name(**partition_of(results_dir, folder))
    hits = np.zeros(len(keys), bool)
    unread, indexed = [], 0
    for path, kind in files:
        hit = None
        if kind == "compacted" and wanted is not None:
            hit = key_index.lookup(path, where, wanted)
        if hit is None:
            unread.append((path, kind))
        else:
            hits |= hit
            indexed += 1
    tables, read, damaged, misplaced = read_files(results_dir, unread, ["trial_key"])
    if tables:
        column = pa.concat_tables(tables)["trial_key"]
        hits |= pc.is_in(pa.array(keys, pa.string()), value_set=column).to_numpy(False)
    found = list(itertools.compress(keys, hits.tolist()))
    unindexed = tuple(p for p, kind in unread if kind == "compacted" and p in read)
    loose = sum(kind != "compacted" for _, kind in files)
    legacy = sum(kind == "legacy" for _, kind in files)
    table = pa.table({"trial_key": pa.array(found, pa.string())})
    files_read = indexed + len(read)
    scan = Scan(table, damaged, misplaced, foreign, files_read, loose, 0, legacy, unindexed)
    return set(found), scan


def index_file(results_dir, path: Path, keys: list[str]) -> Path | None:
    """Write the key index of the compacted file ``path`` from its trial keys (see
    :mod:`pipeline.key_index`); None when its keys are not all trial keys."""
    where = partition_name(**partition_of(results_dir, path.parent))
    return key_index.write(path, keys, where, temp_path(path.parent))


def index_valid(results_dir, path: Path) -> bool:
    """Whether the compacted file ``path`` has a key index naming it as it is now, every
    block of it intact."""
    return key_index.valid(path, partition_name(**partition_of(results_dir, path.parent)))


def stored_rows(results_dir, folder: Path, keys: Iterable[str]) -> pa.Table:
    """The stored rows of ``keys`` in ``folder`` (a job's own trials, e.g. after a pilot
    stage), one per key; damaged, misplaced and foreign files are left out."""
    table = scan_partition(results_dir, folder).table
    return table.filter(pc.is_in(table["trial_key"], value_set=pa.array(list(keys), pa.string())))


def count_trials(results_dir) -> int:
    """How many trials the store holds durably (one per key, valid files only)."""
    return sum(
        scan_partition(results_dir, f, ["trial_key"]).table.num_rows
        for f in partitions(results_dir)
    )


def read_trials(results_dir) -> tuple:
    """Every stored trial as one pandas table with plain partition columns algo, pattern,
    M (rows by partition, seed, key), and the damaged files that were skipped. Every
    file is read in full with page checksums verified; each damaged, misplaced or
    foreign file is named in a warning."""

    def read(folder: Path) -> tuple[Scan, pa.Table]:
        scan = scan_partition(results_dir, folder)
        return scan, _with_partition(scan.table, partition_of(results_dir, folder))

    tables, damaged = [], []
    with ThreadPoolExecutor(os.cpu_count()) as pool:  # Arrow reads without the GIL
        for scan, table in pool.map(read, partitions(results_dir)):  # in folder order
            tables.append(table)
            damaged += scan.damaged
            for message in problems(scan):
                warnings.warn(message, stacklevel=2)
    schema = pa.schema(list(PARTITIONING.schema) + list(FILE_SCHEMA))
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    return table.to_pandas(), damaged


def problems(scan: Scan) -> list[str]:
    """One line per file of ``scan`` that was not counted."""
    return (
        [f"skipping damaged trial file {p}" for p in scan.damaged]
        + [f"skipping misplaced trial file {p}: it is another folder's" for p in scan.misplaced]
        + [f"skipping {p}: not a trial file of this store" for p in scan.foreign]
    )


def _with_partition(table: pa.Table, where: dict) -> pa.Table:
    """``table`` sorted by seed and key, with constant columns algo, pattern, M first."""
    table = table.take(pc.sort_indices(table, [("seed", "ascending"), ("trial_key", "ascending")]))
    n = table.num_rows
    front = [
        pa.array([where["algo"]] * n, pa.string()),
        pa.array([where["pattern"]] * n, pa.string()),
        pa.array([where["M"]] * n, pa.int64()),
    ]
    schema = pa.schema(list(PARTITIONING.schema) + list(table.schema))
    return pa.Table.from_arrays(front + table.columns, schema=schema)
