"""``python -m pipeline.verify [results_dir=results]``: read every trial file of the store
in full and say what is wrong. The only changes it makes: a damaged file is moved to
``<results_dir>/damaged/`` (so the next run recomputes its trials), and a key index that
does not match its file is rebuilt; on a read-only store it says so and changes nothing.

Checks every file's page checksums and schema, that each segment or compacted file
names its own folder in its footer, that every row's trial key is the hash of its own
folder, seed and parameters (recomputed; rows of an older model_version excepted), that
each old-layout file holds the one trial its name says, that each key index matches
its file, and that no other ``*.parquet`` entry sits in the tree; counts trial keys
stored more than once (overlapping runs, an interrupted compaction) and unfinished
compactions. Exit status 0 when every file is sound, 1 when
a file is damaged, misplaced or foreign (each named on its own line).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
from tqdm import tqdm

from pipeline import compact, key_index, store
from pipeline.trial_rows import TrialSpec, param_columns, params_from_columns
from shepherding import MODEL_VERSION, Params


def verify(results_dir, progress: bool = False) -> tuple[list[str], dict]:
    """(one line per problem, totals {trials, files, not counted, duplicates, unfinished})."""
    problems = []
    totals = {"trials": 0, "files": 0, "not counted": 0, "duplicates": 0, "unfinished": 0}
    folders = store.partitions(results_dir)
    for folder in tqdm(folders, "verify", unit="folder", disable=not progress, file=sys.stderr):
        scan = store.scan_partition(results_dir, folder)
        wrong = misrecorded(results_dir, folder, scan.table)
        keyed, lines = _check_keys(results_dir, folder, scan, wrong)
        problems += lines + store.problems(scan) + _move_damaged(results_dir, folder, scan.damaged)
        totals["not counted"] += len(scan.damaged + scan.misplaced + scan.foreign + keyed)
        totals["duplicates"] += scan.duplicates
        if keyed:  # files holding a row that does not hash to its key: damaged too
            problems += [f"skipping damaged trial file {p}" for p in keyed]
            problems += _move_damaged(results_dir, folder, keyed)
            scan = store.scan_partition(results_dir, folder)  # without them, once moved
        totals["trials"] += scan.table.num_rows
        totals["files"] += scan.files
        totals["unfinished"] += len(list(folder.glob(f"{store.JOURNAL_PREFIX}*.json")))
    return problems, totals


def misrecorded(results_dir, folder: Path, table: pa.Table) -> set[str]:
    """The trial keys of ``table`` (a folder's rows) that their own row's algo, pattern,
    M (the folder), seed and parameters do not hash to (rows of the current
    model_version; an older one's key cannot be recomputed). Rows sharing their
    parameters are hashed from one prefix: about a microsecond a row."""
    where = store.partition_of(results_dir, folder)
    current = table.filter(pc.equal(table["model_version"], MODEL_VERSION))
    if current.num_rows == 0:
        return set()
    names = [n for n in current.column_names if n in PARAM_COLUMNS]
    groups = current.group_by(names).aggregate([("seed", "list"), ("trial_key", "list")])
    wrong = set()
    for group in groups.to_pylist():
        seeds, keys = group.pop("seed_list"), group.pop("trial_key_list")
        try:
            params = params_from_columns(group)
        except (TypeError, ValueError):
            wrong |= set(keys)
            continue
        expected = trial_keys(where, params, seeds)
        wrong |= {k for k, key in zip(keys, expected, strict=True) if k != key}
    return wrong


PARAM_COLUMNS = set(param_columns(Params()))
_MARK = -987_654_321_987_654_321  # a seed no trial has: where each row's seed goes


def trial_keys(where: dict, params: Params, seeds: list[int]) -> list[str]:
    """TrialSpec(..., seed, params).key for each seed, from one hashed prefix (checked
    against TrialSpec on the first seed; on any difference, TrialSpec for each)."""
    spec = TrialSpec(where["algo"], where["pattern"], where["M"], _MARK, params)
    identity = {
        "algo": spec.algo,
        "pattern": spec.pattern,
        "M": spec.M,
        "seed": _MARK,
        "params": spec.params.identity(),
        "model_version": MODEL_VERSION,
    }
    text = json.dumps(identity, sort_keys=True, separators=(",", ":"))
    prefix, mark, suffix = text.partition(str(_MARK))
    base = hashlib.sha256(prefix.encode())

    def key(seed: int) -> str:
        digest = base.copy()
        digest.update(f"{seed}{suffix}".encode())
        return digest.hexdigest()[:24]

    first = dataclasses.replace(spec, seed=seeds[0]).key
    if not mark or text.count(str(_MARK)) != 1 or key(seeds[0]) != first:
        return [dataclasses.replace(spec, seed=s).key for s in seeds]
    return [key(s) for s in seeds]


def _check_keys(results_dir, folder: Path, scan: store.Scan, wrong: set[str]) -> tuple:
    """(files holding a key of ``wrong``, lines): each segment or compacted file's key
    column is read again; a compacted file's key index is compared with it in full and
    rebuilt when it differs (it is only an optimisation)."""
    keyed, lines = [], []
    skip = set(scan.damaged + scan.misplaced)
    where = store.partition_name(**store.partition_of(results_dir, folder))
    for path, kind in store.trial_files(folder, []):
        if kind == "legacy" or path in skip:
            continue
        tables, read, _, _ = store.read_files(results_dir, [(path, kind)], ["trial_key"])
        keys = tables[0]["trial_key"].to_pylist() if read else []
        bad = wrong.intersection(keys)
        if bad:
            keyed.append(path)
            lines.append(f"{path}: {len(bad)} rows whose values do not hash to their trial_key")
        elif kind == "compacted" and not key_index.matches(path, where, keys):
            lines.append(_rebuild_index(results_dir, path, keys))
    return keyed, lines


def _rebuild_index(results_dir, path: Path, keys: list[str]) -> str:
    try:
        with compact.partition_lock(path.parent):
            store.index_file(results_dir, path, keys)
    except OSError as err:
        return f"key index of {path} does not match it; cannot rebuild: {err.strerror or err}"
    return f"key index of {path} did not match it: rebuilt (lookups had read the file instead)"


def _move_damaged(results_dir, folder: Path, damaged: list[Path]) -> list[str]:
    if not damaged:
        return []
    try:
        with compact.partition_lock(folder):
            moved = [compact.move_aside(results_dir, p) for p in damaged]
    except OSError as err:
        return [f"cannot move damaged files out of {folder}: {err.strerror or err}"]
    return [f"moved to {p}; the next run recomputes its trials" for p in moved]


def main(argv: list[str] | None = None) -> int:
    try:
        results_dir = store.store_argument(sys.argv[1:] if argv is None else argv)
    except store.StoreArgumentError as err:
        print(f"error: {err}", file=sys.stderr)
        return err.code
    root = store.trials_root(results_dir)
    start = time.perf_counter()
    problems, totals = verify(results_dir, progress=True)
    for line in problems:
        print(line, file=sys.stderr)
    notes = []
    if totals["duplicates"] or totals["unfinished"]:
        notes.append(
            f"{totals['duplicates']} rows repeat a stored trial and {totals['unfinished']} "
            "compactions are unfinished (each counted once; `python -m pipeline.compact` "
            "merges them)"
        )
    print(
        f"verified {totals['trials']} trials in {totals['files']} files under {root} in "
        f"{time.perf_counter() - start:.1f} s: {totals['not counted']} files not counted"
        + "".join(f"; {n}" for n in notes)
    )
    return 1 if totals["not counted"] else 0


if __name__ == "__main__":
    sys.exit(main())
