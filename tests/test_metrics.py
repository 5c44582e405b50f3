"""The per-trial metrics table: the stored row and schema follow it, and a trial stored
before a metric existed is read with that metric blank, not as damaged."""

from __future__ import annotations

import dataclasses

import pyarrow.parquet as pq

from pipeline import store
from pipeline.trial_rows import TrialSpec, trial_row
from shepherding import Params, SimulationResult
from shepherding.results import METRICS


def test_every_metric_is_a_result_field_and_a_stored_column():
    fields = {f.name for f in dataclasses.fields(SimulationResult)}
    assert {m.name for m in METRICS} <= fields
    names = store.FILE_SCHEMA.names
    assert names[1 : 1 + len(METRICS)] == [m.name for m in METRICS]
    for m in METRICS:
        assert store.FILE_SCHEMA.field(m.name).type.to_pandas_dtype().__name__ in (m.dtype, "bool_")
        assert m.summary in ("rate", "mean over successes", "none")


def test_a_trial_stored_before_a_metric_existed_reads_it_blank(tmp_path):
    spec = TrialSpec("proposed", "top_right", 2, 0, Params(max_steps=40))
    row = trial_row(spec)
    provenance = {"package_version": "0", "git_commit": None, "created_at": None}
    path = store.write_trial(tmp_path, {**row, **provenance})
    newest = METRICS[-1].name  # as if this metric had been added after the file was written
    table = pq.read_table(path)
    pq.write_table(table.drop_columns([newest]), path, write_page_checksum=True)
    scan = store.scan_partition(tmp_path, path.parent)
    assert scan.damaged == [] and scan.table.num_rows == 1
    rows = scan.table.to_pandas()
    assert rows[newest].isna().all()
    assert rows["steps"].iloc[0] == row["steps"] and rows["trial_key"].iloc[0] == spec.key
