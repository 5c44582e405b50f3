"""Per-trial Parquet storage: one file per trial in Hive folders, written atomically.

Layout: ``<results_dir>/trials/algo=<a>/pattern=<p>/M=<m>/<trial_key>.parquet``. The
partition keys live in the folder names only, so ``pandas.read_parquet`` and
``pyarrow.dataset`` read the tree as one table. Files carry page checksums, so damage
anywhere in a file is detected when it is read. ``<results_dir>/cache/`` keeps, per
folder, the rows already verified, so they are not read again (it is only a cache:
deleting it loses nothing).

Schema evolution: files and caches written before the robustness fields existed lack
their columns; they are read with those columns at the plain model's values
(:data:`shepherding.params.EXTENSION_DEFAULTS`), which is what those trials ran, and
keep their trial keys (a key leaves such fields out at their defaults), so nothing
stored is recomputed.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from shepherding import Params
from shepherding.params import EXTENSION_DEFAULTS
from shepherding.results import METRICS

PARTITIONING = ds.partitioning(
    pa.schema([("algo", pa.string()), ("pattern", pa.string()), ("M", pa.int64())]), flavor="hive"
)
_PARAM_TYPES = {"int": pa.int64(), "float": pa.float64(), "str": pa.string()}
FILE_SCHEMA = pa.schema(
    [("seed", pa.int64())]
    + [(m.name, pa.from_numpy_dtype(m.dtype)) for m in METRICS]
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
TEMP_PREFIX = ".tmp-"  # + pid + final name + ".part": never matches *.parquet


def trials_root(results_dir) -> Path:
    return Path(results_dir) / "trials"


def partition_dir(results_dir, algo: str, pattern: str, M: int) -> Path:
    return trials_root(results_dir) / f"algo={algo}" / f"pattern={pattern}" / f"M={M}"


def write_trial(results_dir, row: dict) -> Path:
    """Store one trial row atomically (temporary file in the same folder, then rename)."""
    folder = partition_dir(results_dir, row["algo"], row["pattern"], row["M"])
    folder.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist([{k: row[k] for k in FILE_SCHEMA.names}], schema=FILE_SCHEMA)
    final = folder / f"{row['trial_key']}.parquet"
    temp = folder / f"{TEMP_PREFIX}{os.getpid()}-{final.name}.part"
    _write_then_rename(lambda: pq.write_table(table, temp, write_page_checksum=True), temp, final)
    return final


def _write_then_rename(write, temp: Path, final: Path) -> None:
    """write() to ``temp``, then rename it to ``final``; a failed or interrupted write
    (disk full, Ctrl-C) removes ``temp``, so nothing partial is left."""
    try:
        write()
        os.replace(temp, final)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


def remove_temporaries(folder: Path) -> None:
    """Delete half-written files an interrupted run left in ``folder`` (never a finished
    trial)."""
    for temp in folder.glob(f"{TEMP_PREFIX}*"):
        temp.unlink(missing_ok=True)


def remember(results_dir, folder: Path, rows: list[dict]) -> None:
    """Add rows just written to ``folder`` to its cache, so they are not read back."""
    if not rows:
        return
    new = pa.Table.from_pylist(
        [{k: r[k] for k in FILE_SCHEMA.names} for r in rows], schema=FILE_SCHEMA
    ).to_pandas()
    stats = [(folder / f"{key}.parquet").stat() for key in new["trial_key"]]
    new["_file"] = [f"{key}.parquet" for key in new["trial_key"]]
    new["_size"] = [st.st_size for st in stats]
    new["_mtime_ns"] = [st.st_mtime_ns for st in stats]
    cached = _read_cache(results_dir, folder)
    kept = cached.loc[~cached["_file"].isin(new["_file"]).to_numpy(dtype=bool)]
    write_cache(results_dir, folder, pd.concat([kept, new], ignore_index=True))


def write_cache(results_dir, folder: Path, rows: pd.DataFrame) -> None:
    """Store ``folder``'s verified rows, with each file's size and mtime, atomically."""
    target = cache_path(results_dir, folder)
    target.parent.mkdir(parents=True, exist_ok=True)
    temp = target.with_name(f"{TEMP_PREFIX}{os.getpid()}-{target.name}.part")
    table = pa.Table.from_pandas(rows, schema=_CACHE_SCHEMA, preserve_index=False)
    _write_then_rename(lambda: pq.write_table(table, temp, write_page_checksum=True), temp, target)


def cache_path(results_dir, folder: Path) -> Path:
    return (
        Path(results_dir) / "cache" / folder.relative_to(trials_root(results_dir)) / "rows.parquet"
    )


def load_partition(results_dir, folder: Path) -> tuple[pd.DataFrame, list[Path]]:
    """(rows of every intact trial file in ``folder``, paths of damaged ones).

    A file is read in full, page checksums verified, the first time it is seen or when
    its size or mtime changes; its row is then kept in a per-folder cache, so a store of
    thousands of one-row files reads in about a second. The cache is refreshed here.
    """
    listing = {p.name: p.stat() for p in folder.glob("*.parquet")} if folder.is_dir() else {}
    cached = _read_cache(results_dir, folder)
    stats = zip(cached["_file"], cached["_size"], cached["_mtime_ns"], strict=True)
    unchanged = [
        name in listing and (listing[name].st_size, listing[name].st_mtime_ns) == (size, mtime)
        for name, size, mtime in stats
    ]
    fresh = cached.loc[np.array(unchanged, dtype=bool)]
    known = set(fresh["_file"])
    new_tables, damaged = [], []
    for name in sorted(set(listing) - known):
        path = folder / name
        try:
            parquet = pq.ParquetFile(path, page_checksum_verification=True)
            table = upgrade(parquet.read(use_threads=False))
            if table.schema != FILE_SCHEMA:
                raise ValueError("not this store's schema")
            if table.num_rows != 1 or table["trial_key"][0].as_py() != path.stem:
                raise ValueError("not one row of this trial")
        except (OSError, ValueError, pa.ArrowException):
            damaged.append(path)
            continue
        stat = listing[name]
        new_tables.append(
            table.append_column("_file", pa.array([name]))
            .append_column("_size", pa.array([stat.st_size], pa.int64()))
            .append_column("_mtime_ns", pa.array([stat.st_mtime_ns], pa.int64()))
        )
    new_rows = [pa.concat_tables(new_tables).to_pandas()] if new_tables else []
    rows = pd.concat([fresh, *new_rows], ignore_index=True) if new_rows else fresh
    if new_rows or len(fresh) != len(cached):
        try:
            write_cache(results_dir, folder, rows)
        except OSError as err:  # a read-only or full disk: the rows live in memory only
            if err.errno not in (errno.EROFS, errno.EACCES, errno.EPERM, errno.ENOSPC):
                raise
    return rows.drop(columns=list(_FILE_STAT)), damaged


def upgrade(table: pa.Table, schema: pa.Schema = None) -> pa.Table:
    """``table`` with any missing robustness column added at its default and any missing
    metric (one stored before it existed) blank, columns in ``schema``'s order (default
    FILE_SCHEMA) when it then has exactly its columns; any other difference is left for
    the caller's schema check to refuse."""
    schema = FILE_SCHEMA if schema is None else schema
    missing = {**EXTENSION_DEFAULTS, **{m.name: None for m in METRICS}}
    for name, default in missing.items():
        if name not in table.column_names:
            field = schema.field(name)
            table = table.append_column(field, pa.array([default] * table.num_rows, field.type))
    if sorted(table.column_names) == sorted(schema.names):
        table = table.select(schema.names)
    return table


def _read_cache(results_dir, folder: Path) -> pd.DataFrame:
    try:
        table = pq.read_table(cache_path(results_dir, folder), page_checksum_verification=True)
        table = upgrade(table, _CACHE_SCHEMA)
        if table.schema != _CACHE_SCHEMA:
            raise ValueError("not this store's cache")
        return table.to_pandas()
    except (OSError, ValueError, pa.ArrowException):
        return _CACHE_SCHEMA.empty_table().to_pandas()


def partitions(results_dir) -> list[Path]:
    """Every trial folder algo=*/pattern=*/M=* under the store."""
    return sorted(trials_root(results_dir).glob("algo=*/pattern=*/M=*"))


def read_trials(results_dir) -> tuple[pd.DataFrame, list[Path]]:
    """Every stored trial as one table with plain partition columns algo, pattern, M,
    and the damaged files that were skipped (each named in a warning)."""
    tables, damaged = [], []
    for folder in partitions(results_dir):
        rows, bad = load_partition(results_dir, folder)
        keys = dict(
            part.split("=", 1) for part in folder.relative_to(trials_root(results_dir)).parts
        )
        tables.append(rows.assign(algo=keys["algo"], pattern=keys["pattern"], M=int(keys["M"])))
        damaged += bad
    for path in damaged:
        warnings.warn(f"skipping damaged trial file {path}", stacklevel=2)
    empty = pa.schema(list(PARTITIONING.schema) + list(FILE_SCHEMA)).empty_table().to_pandas()
    table = pd.concat(tables, ignore_index=True) if tables else empty
    return table[empty.columns], damaged


_FILE_STAT = {"_file": pa.string(), "_size": pa.int64(), "_mtime_ns": pa.int64()}
_CACHE_SCHEMA = pa.schema(list(FILE_SCHEMA) + list(_FILE_STAT.items()))
