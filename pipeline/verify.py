"""``python -m pipeline.verify [results_dir=results]``: read every trial file of the store
in full and say what is wrong. The only change it makes: a damaged file is moved to
``<results_dir>/damaged/`` (so the next run recomputes its trials); on a read-only store
it says so and changes nothing.

Checks every file's page checksums and schema, that each segment or compacted file
names its own folder in its footer, that each old-layout file holds the one trial its
name and folder say (its key recomputed), and that no other ``*.parquet`` entry sits in
the tree; counts trial keys stored more than once (overlapping runs, an interrupted
compaction) and unfinished compactions. Exit status 0 when every file is sound, 1 when
a file is damaged, misplaced or foreign (each named on its own line).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from tqdm import tqdm

from pipeline import compact, store


def verify(results_dir, progress: bool = False) -> tuple[list[str], dict]:
    """(one line per problem, totals {trials, files, not counted, duplicates, unfinished})."""
    problems = []
    totals = {"trials": 0, "files": 0, "not counted": 0, "duplicates": 0, "unfinished": 0}
    folders = store.partitions(results_dir)
    for folder in tqdm(folders, "verify", unit="folder", disable=not progress, file=sys.stderr):
        scan = store.scan_partition(results_dir, folder)
        problems += store.problems(scan) + _move_damaged(results_dir, folder, scan.damaged)
        totals["trials"] += scan.table.num_rows
        totals["files"] += scan.files
        totals["not counted"] += len(scan.damaged + scan.misplaced + scan.foreign)
        totals["duplicates"] += scan.duplicates
        totals["unfinished"] += len(list(folder.glob(f"{store.JOURNAL_PREFIX}*.json")))
    return problems, totals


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
