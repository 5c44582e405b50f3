"""Trial keys and stored rows across the robustness extension: plain trials keep their
keys, and files and caches written before the new columns existed still count."""

from __future__ import annotations

import datetime

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipeline import store
from pipeline.trial_rows import TrialSpec, params_from_columns, trial_row
from shepherding import Params
from shepherding.params import EXTENSION_DEFAULTS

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


def _row(spec: TrialSpec) -> dict:
    row = trial_row(spec)
    return {**row, **PROVENANCE, "created_at": datetime.datetime.now(datetime.UTC)}


OLD_NAMES = [n for n in store.FILE_SCHEMA.names if n not in EXTENSION_DEFAULTS]


def _as_old_file(path) -> None:
    """Rewrite a stored trial file as the store wrote it before the new columns."""
    table = pq.read_table(path).select(OLD_NAMES)
    pq.write_table(table, path, write_page_checksum=True)


@pytest.fixture()
def old_store(tmp_path):
    """Two plain trials and one with faults, the plain ones in the old schema, with an
    old-schema cache for the folder."""
    params = Params(max_steps=60)
    specs = [TrialSpec("fat", "top_right", 3, seed, params.replace(alpha=0.0)) for seed in (0, 1)]
    paths = [store.write_trial(tmp_path, _row(s)) for s in specs]
    for path in paths:
        _as_old_file(path)
    folder = paths[0].parent
    rows, damaged = store.load_partition(tmp_path, folder)  # builds the cache
    assert damaged == [] and len(rows) == 2
    cache = store.cache_path(tmp_path, folder)
    old_cache = pq.read_table(cache)
    keep = [n for n in old_cache.column_names if n not in EXTENSION_DEFAULTS]
    pq.write_table(old_cache.select(keep), cache, write_page_checksum=True)
    return tmp_path, specs, folder


def test_old_schema_files_are_read_as_valid_with_default_columns(old_store):
    results, specs, folder = old_store
    store.cache_path(results, folder).unlink()  # every file read afresh
    assert pq.read_schema(next(folder.glob("*.parquet"))).names == OLD_NAMES
    rows, damaged = store.load_partition(results, folder)
    assert damaged == [] and sorted(rows["trial_key"]) == sorted(s.key for s in specs)
    for name, value in EXTENSION_DEFAULTS.items():
        assert (rows[name] == value).all(), name
    assert params_from_columns(rows.iloc[0]) == specs[int(rows.iloc[0]["seed"])].params


def test_old_schema_cache_is_used_not_rebuilt(old_store, monkeypatch):
    results, specs, folder = old_store

    def no_reading(*args, **kwargs):
        raise AssertionError("a trial file was read again")

    monkeypatch.setattr(store.pq, "ParquetFile", no_reading)
    rows, damaged = store.load_partition(results, folder)
    assert damaged == [] and len(rows) == 2
    assert (rows["fault_mode"] == "freeze").all() and (rows["noise_sigma"] == 0.0).all()
    table, damaged = store.read_trials(results)
    assert damaged == [] and len(table) == 2 and set(EXTENSION_DEFAULTS) <= set(table.columns)


def test_old_and_new_rows_mix_and_nothing_is_recomputed(old_store):
    results, specs, folder = old_store
    faulty = TrialSpec("fat", "top_right", 3, 0, specs[0].params.replace(fault_count=2))
    path = store.write_trial(results, _row(faulty))
    table, damaged = store.read_trials(results)
    assert damaged == [] and len(table) == 3
    assert sorted(table["fault_count"]) == [0, 0, 2]
    stored = set(table["trial_key"])
    assert {s.key for s in specs} | {faulty.key} == stored
    assert path.stem == faulty.key


def test_a_file_with_a_foreign_column_is_still_damaged(tmp_path):
    path = store.write_trial(
        tmp_path, _row(TrialSpec("fat", "top_right", 1, 0, Params(max_steps=5)))
    )
    table = pq.read_table(path)
    pq.write_table(table.append_column("extra", pa.array([1])), path)
    rows, damaged = store.load_partition(tmp_path, path.parent)
    assert damaged == [path] and rows.empty
