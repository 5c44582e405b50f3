"""``python -m pipeline.compact [results_dir=results]``: merge each trial folder's segments
(and one-trial files of the old layout) into compacted files sorted by seed.

A compaction, under the folder's lock (``.lock``, so overlapping runs take turns):

1. repairs what an interrupted one left (its journal, below) and removes temporaries
   that are provably abandoned (their writer's pid is gone on this host, or they are
   older than an hour) and key indexes whose file is gone;
2. reads its inputs in full (page checksums verified): every segment and old-layout
   file, and the compacted files that :func:`carried` takes along (so a folder holds
   O(log n) files and a row is rewritten O(log n) times); a damaged input is moved to
   ``<results_dir>/damaged/``, a misplaced or foreign file is left where it is;
3. writes the merged rows, one per trial key, as finished temporaries (fsynced), then
   a journal ``.compact-*.json`` naming them and the inputs, renames them into place,
   fsyncs the folder (so a power loss cannot keep the deletions and lose the merged
   rows), deletes the inputs and the journal;
4. writes the key index of each new file (:mod:`pipeline.key_index`), and of any
   compacted file whose index is missing or not valid.

A kill -9 at any step loses nothing: before the journal, the inputs are untouched;
after it, the next compaction (or run of the same folder) finishes the renames and
deletions. In between, the package's readers keep one row per trial key anyway. A run
compacts a folder at a job's end only when :func:`due`, else at the end of its sweep.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from tqdm import tqdm

from pipeline import key_index, store


@dataclass
class Compaction:
    """What compacting one or more folders did."""

    merged: int = 0  # input files merged and removed
    written: int = 0  # compacted files written
    rows: int = 0  # trials in the written files
    moved: list[tuple[Path, Path]] = field(default_factory=list)  # damaged: (from, to)
    misplaced: list[Path] = field(default_factory=list)
    foreign: list[Path] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)  # folders the store would not compact

    def add(self, other: Compaction) -> None:
        self.merged += other.merged
        self.written += other.written
        self.rows += other.rows
        self.moved += other.moved
        self.misplaced += other.misplaced
        self.foreign += other.foreign
        self.refused += other.refused

    def lines(self) -> list[str]:
        """One line per file left out of the merge, and per folder not compacted."""
        return (
            [f"damaged trial file {a}: moved to {b}" for a, b in self.moved]
            + [f"misplaced trial file {p}: another folder's; left as it is" for p in self.misplaced]
            + [f"{p}: not a trial file of this store; left as it is" for p in self.foreign]
            + self.refused
        )


@contextmanager
def partition_lock(folder: Path):
    """Exclusive lock on ``folder`` among processes of this host (flock)."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / store.LOCK_NAME, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def compact_partition(results_dir, folder: Path, damaged: list[Path] = ()) -> Compaction:
    """Compact one trial folder (see the module docstring); first move the files a
    reader found ``damaged`` aside, so their trials are recomputed."""
    _deferred.pop(Path(folder), None)
    with partition_lock(folder):
        repair(folder)
        moved = [(p, move_aside(results_dir, p)) for p in damaged if p.exists()]
        done = _merge(results_dir, folder)
        done.moved = moved + done.moved
        index_unindexed(results_dir, folder)
        return done


COMPACT_AT = 8  # loose files a folder may gather before a job's end compacts it
_deferred: dict[Path, Path] = {}  # folder: results_dir, written and left loose by this process


def due(scan: store.Scan, segments: int) -> bool:
    """Whether a job that wrote ``segments`` into a folder (``scan``: its lookup) should
    compact it at its end: the folder holds one-trial files of the old layout, damaged
    files to move aside, compacted files without a valid key index, or, with the job's,
    :data:`COMPACT_AT` loose files. Else the job only writes its segments, and the end of
    the sweep (:func:`compact_deferred`) compacts the folders it left loose: a job pays
    one segment per folder, not a merge."""
    if scan.legacy or scan.damaged or scan.unindexed:
        return True
    return segments > 0 and scan.loose + segments >= COMPACT_AT


def defer(results_dir, folder: Path) -> None:
    """Remember ``folder`` for :func:`compact_deferred`."""
    _deferred[Path(folder)] = Path(results_dir)


def compact_deferred() -> Compaction:
    """Compact the folders this process deferred (the end of a sweep). A folder the store
    refuses is named in ``refused``: its trials stay in their segments, which the next
    run or ``python -m pipeline.compact`` merges."""
    done = Compaction()
    while _deferred:
        folder, results_dir = _deferred.popitem()
        try:
            done.add(compact_partition(results_dir, folder))
        except OSError as err:
            done.refused.append(
                f"could not compact {folder}: {err.strerror or err}; its trials are "
                "stored in segments, merged by the next run or python -m pipeline.compact"
            )
    return done


def compact_store(results_dir, progress: bool = False) -> Compaction:
    """Compact every trial folder of the store."""
    done = Compaction()
    folders = store.partitions(results_dir)
    bar = tqdm(folders, "compact", unit="folder", disable=not progress, file=sys.stderr)
    for folder in bar:
        done.add(compact_partition(results_dir, folder))
    return done


def repair(folder: Path) -> None:
    """Finish (or undo) an interrupted compaction of ``folder`` and remove abandoned
    temporaries. Call under the folder's lock."""
    for journal in sorted(folder.glob(f"{store.JOURNAL_PREFIX}*.json")):
        try:
            plan = json.loads(journal.read_text())
            outputs, inputs = plan["outputs"], plan["inputs"]
        except (OSError, ValueError, KeyError, TypeError):
            journal.unlink()  # written whole by a rename, so never torn: not ours
            continue
        if all((folder / t).exists() or (folder / f).exists() for t, f in outputs):
            for temp, final in outputs:  # every output is whole: roll forward
                if (folder / temp).exists():
                    os.replace(folder / temp, folder / final)
            for name in inputs:
                (folder / name).unlink(missing_ok=True)
        else:  # a temporary was lost before its rename, so no input was deleted yet
            for temp, final in outputs:
                (folder / temp).unlink(missing_ok=True)
                (folder / final).unlink(missing_ok=True)
        journal.unlink()
    for temp in folder.glob(f"{store.TEMP_PREFIX}*"):
        if abandoned(temp):
            temp.unlink(missing_ok=True)
    for index in folder.glob(f".{store.COMPACTED_PREFIX}*.keys"):  # their file was merged
        if not index.with_name(f"{index.stem[1:]}.parquet").exists():
            index.unlink(missing_ok=True)


def abandoned(temp: Path, now: float | None = None) -> bool:
    """A temporary whose writer is provably gone: its pid is not alive on this host,
    or it is older than :data:`store.TEMP_MAX_AGE_S` (any host)."""
    try:
        age = (time.time() if now is None else now) - temp.stat().st_mtime
    except FileNotFoundError:
        return False
    if age > store.TEMP_MAX_AGE_S:
        return True
    match = store.TEMP_NAME.match(temp.name)
    if match is None or match.group(2) != store.HOST:
        return False
    try:
        os.kill(int(match.group(1)), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def _merge(results_dir, folder: Path) -> Compaction:
    done = Compaction()
    files = store.trial_files(folder, done.foreign)
    small = [(p, kind) for p, kind in files if kind != "compacted"]
    if not small:
        return done
    names = store.FILE_SCHEMA.names
    tables, merged, damaged, done.misplaced = _read_new(results_dir, small)
    sizes = _sizes(files)
    along = carried(sizes, sum(t.num_rows for t in tables))
    along += _holding(results_dir, folder, [p for _, p in sizes if p not in along], tables)
    for path in along:
        more, read, bad, elsewhere = store.read_files(results_dir, [(path, "compacted")], names)
        tables, merged, damaged = tables + more, merged + read, damaged + bad
        done.misplaced += elsewhere
    done.moved += [(p, move_aside(results_dir, p)) for p in damaged]
    if not {p for p, _ in small} & set(merged):
        return done
    table = store.one_row_per_key(pa.concat_tables(tables))
    table = table.take(pc.sort_indices(table, [("seed", "ascending"), ("trial_key", "ascending")]))
    meta = store.partition_meta(**store.partition_of(results_dir, folder))
    outputs, chunks = [], []
    try:
        for start in range(0, table.num_rows, store.MAX_FILE_ROWS):
            chunk = table.slice(start, store.MAX_FILE_ROWS)
            temp = store.write_temp(chunk, folder, meta, compacted=True, sync=True)
            outputs.append((temp.name, store.new_name(store.COMPACTED_PREFIX)))
            chunks.append(chunk["trial_key"].to_pylist())
        journal = _write_journal(folder, outputs, [p.name for p in merged])  # see repair()
    except BaseException:
        for temp, _ in outputs:
            (folder / temp).unlink(missing_ok=True)
        raise
    for temp, final in outputs:
        os.replace(folder / temp, folder / final)
    store.fsync(folder)  # the merged rows are on the disk before any input is deleted
    for path in merged:
        path.unlink(missing_ok=True)
        store.WRITTEN.forget(path)
        _unlink_index(path)
        _INDEXED.pop(path, None)
        _ROWS.pop(path, None)
    journal.unlink()
    for (_, final), keys in zip(outputs, chunks, strict=True):
        if store.index_file(results_dir, folder / final, keys):
            _remember(_INDEXED, folder / final)  # valid as written
    done.merged, done.written, done.rows = len(merged), len(outputs), table.num_rows
    return done


def _read_new(results_dir, small: list[tuple[Path, str]]) -> tuple:
    """:func:`store.read_files` of a folder's segments and old-layout files, taking the
    segments this process wrote from memory (:data:`store.WRITTEN`)."""
    tables, merged, unread = [], [], []
    for path, kind in small:
        table = store.WRITTEN.table(path)
        if table is None:
            unread.append((path, kind))
        else:
            tables.append(table)
            merged.append(path)
    more, read, damaged, misplaced = store.read_files(results_dir, unread, store.FILE_SCHEMA.names)
    return tables + more, merged + read, damaged, misplaced


def _unlink_index(path: Path) -> None:
    index = key_index.index_path(path)
    if index.exists():
        index.unlink(missing_ok=True)


def index_unindexed(results_dir, folder: Path) -> int:
    """Build the key index of each compacted file of ``folder`` that lacks a valid one
    (stores written before indexes existed, an index found stale or damaged), from the
    file's key column read with its page checksums; returns how many were built. Call
    under the folder's lock. An index this process found valid, or wrote, is not checked
    again while neither file has changed (size, mtime): a sweep compacts a folder many
    times. (A lookup checks every block it reads anyway, so damage since is refused.)"""
    built = 0
    for path, kind in store.trial_files(folder, []):
        if kind != "compacted" or _unchanged(_INDEXED, path):
            continue
        if not store.index_valid(results_dir, path):
            tables, read, _, _ = store.read_files(results_dir, [(path, kind)], ["trial_key"])
            if not (
                read and store.index_file(results_dir, path, tables[0]["trial_key"].to_pylist())
            ):
                continue
            built += 1
        _remember(_INDEXED, path)
    return built


_INDEXED: dict[Path, tuple] = {}  # compacted file: its and its index's (size, mtime) when valid
_ROWS: dict[Path, tuple] = {}  # compacted file: ((size, mtime), rows in its footer)


def _signature(path: Path, with_index: bool = True) -> tuple | None:
    """(size, mtime_ns) of ``path`` (and of its key index), or None if one is gone."""
    try:
        stats = [path.stat()] + ([key_index.index_path(path).stat()] if with_index else [])
    except FileNotFoundError:
        return None
    return tuple((st.st_size, st.st_mtime_ns) for st in stats)


def _unchanged(memo: dict, path: Path) -> bool:
    mark = memo.get(path)
    return mark is not None and mark == _signature(path)


def _remember(memo: dict, path: Path) -> None:
    memo[path] = _signature(path)


def carried(sizes: list[tuple[int, Path]], joining: int) -> list[Path]:
    """The compacted files (``sizes``: (rows, path)) that a merge of ``joining`` new rows
    takes along, like a carry in base :data:`store.TIER_FANIN` = K: the files of the new
    rows' size (fewer than K times its rows) once there are K - 1 of them, then, with
    those merged in, the files of the next size, and so on; and any file smaller than
    what joins it (cheaper to rewrite than the new rows, so a large batch leaves no small
    files beside it). A folder so holds at most K - 1 files of each size, O(log n) in
    all, and a trial is rewritten O(log n) times. Files that a footer says are empty
    (damaged: 0 rows) always go along, to be found damaged and moved aside; full ones
    (MAX_FILE_ROWS) never."""
    taken = [path for rows, path in sizes if rows == 0]
    rest = [(rows, path) for rows, path in sizes if 0 < rows < store.MAX_FILE_ROWS]
    while True:
        size = [(rows, path) for rows, path in rest if rows < store.TIER_FANIN * joining]
        if len(size) < store.TIER_FANIN - 1:
            size = [(rows, path) for rows, path in size if rows < joining]
        if not size:
            return taken
        taken += [path for _, path in size]
        joining += sum(rows for rows, _ in size)
        rest = [item for item in rest if item not in size]


def _holding(results_dir, folder: Path, paths: list[Path], tables: list[pa.Table]) -> list[Path]:
    """Those compacted ``paths`` that hold a trial key of ``tables`` (asked through their
    key index; one without a valid index counts as holding), so that the merge takes
    them along and the folder keeps one row per trial key (overlapping sweeps may both
    have stored a trial)."""
    if not tables:
        return []
    wanted = key_index.codes(pa.concat_tables(tables)["trial_key"].to_pylist())
    where = store.partition_name(**store.partition_of(results_dir, folder))
    holding = []
    for path in paths:
        hit = None if wanted is None else key_index.lookup(path, where, wanted)
        if hit is None or hit.any():
            holding.append(path)
    return holding


def _sizes(files: list[tuple[Path, str]]) -> list[tuple[int, Path]]:
    """(rows, path) of the compacted files, from their footers (a damaged footer: 0 rows,
    so the file is read, found damaged and moved aside); a footer this process has read
    is not read again while its file is unchanged (size, mtime). The rows only choose
    which files a merge takes along: every file taken is read in full, checksums and all."""
    sizes = []
    for path, kind in files:
        if kind != "compacted":
            continue
        mark = _signature(path, with_index=False)
        known = _ROWS.get(path)
        if known is not None and known[0] == mark:  # read before, unchanged since
            sizes.append((known[1], path))
            continue
        try:
            with pa.OSFile(str(path)) as source:
                rows = pq.ParquetFile(source).metadata.num_rows
        except (OSError, ValueError, pa.ArrowException):
            sizes.append((0, path))
            continue
        _ROWS[path] = (mark, rows)
        sizes.append((rows, path))
    return sizes


def _write_journal(folder: Path, outputs: list, inputs: list[str]) -> Path:
    journal = folder / f"{store.JOURNAL_PREFIX}{store.new_name('')[:-8]}.json"
    temp = store.temp_path(folder)
    try:
        temp.write_text(json.dumps({"outputs": outputs, "inputs": inputs}))
    except BaseException:
        temp.unlink(missing_ok=True)
        raise
    return store.publish(temp, journal)


def move_aside(results_dir, path: Path) -> Path:
    """Move a damaged file out of the trial tree, to ``<results_dir>/damaged/``."""
    target = Path(results_dir) / "damaged" / path.relative_to(store.trials_root(results_dir))
    target.parent.mkdir(parents=True, exist_ok=True)
    os.replace(path, target)
    return target


def main(argv: list[str] | None = None) -> int:
    try:
        results_dir = store.store_argument(sys.argv[1:] if argv is None else argv)
    except store.StoreArgumentError as err:
        print(f"error: {err}", file=sys.stderr)
        return err.code
    root = store.trials_root(results_dir)
    start = time.perf_counter()
    try:
        done = compact_store(results_dir, progress=True)
    except OSError as err:
        print(f"error: cannot compact {root}: {err.strerror or err}", file=sys.stderr)
        return 1
    for line in done.lines():
        print(line, file=sys.stderr)
    print(
        f"compacted {root} in {time.perf_counter() - start:.1f} s: {done.merged} files merged "
        f"into {done.written} holding {done.rows} trials; {len(done.moved)} damaged moved "
        f"aside, {len(done.misplaced)} misplaced and {len(done.foreign)} foreign left"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
