"""The per-trial metrics table: the stored row and schema follow it, and a trial stored
before a metric existed is read with that metric blank, not as damaged."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from pipeline import store
from pipeline.report import figures
from pipeline.trial_rows import TrialSpec, trial_row
from shepherding import Params, SimulationResult, results
from shepherding.results import METRICS, Metric, summarised
from tests.cli import ran_counts, run_cli, run_report


def test_every_metric_is_a_result_field_and_a_stored_column():
    fields = {f.name for f in dataclasses.fields(SimulationResult)}
    assert {m.name for m in METRICS} <= fields
    names = store.FILE_SCHEMA.names
    assert names[1 : 1 + len(METRICS)] == [m.name for m in METRICS]
    for m in METRICS:
        assert store.FILE_SCHEMA.field(m.name).type.to_pandas_dtype().__name__ in (m.dtype, "bool_")

    with pytest.raises(ValueError, match="summary='median' is not known: use one of"):
        Metric("x", "float64", "units", "x", "median")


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


# A metric added the way the metrics table says (its computation plus one row), for the
# CLI processes (and their workers) of the test below: Python imports sitecustomize on
# start-up from the path. mean_speed = path length per step, a property standing in for
# a computation in the trial loop.
NEW_METRIC = """\
import shepherding.results as results

results.SimulationResult.mean_speed = property(lambda r: r.path_length / r.steps)
results.METRICS += (
    results.Metric("mean_speed", "float64", "distance per step", "mean speed", results.MEAN),
)
"""
SWEEP = ["-m", "algo=proposed,fat", "pattern=surrounding", "n_seeds=2", "world.max_steps=1000"]


def with_new_metric(monkeypatch, tmp_path) -> Metric:
    """Every process started from here on has the new metric; so has this one's
    METRICS (read by the figures at draw time). Returns its row."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(NEW_METRIC)
    path = os.pathsep.join(p for p in (str(hook), os.environ.get("PYTHONPATH")) if p)
    monkeypatch.setenv("PYTHONPATH", path)
    row = Metric("mean_speed", "float64", "distance per step", "mean speed", results.MEAN)
    monkeypatch.setattr(results, "METRICS", (*results.METRICS, row))
    return row


def stored_rows(results_dir: Path) -> tuple[pd.DataFrame, int]:
    """The store as the CLI processes read it (with the new metric), in a subprocess;
    and how many files it found damaged."""
    copy = results_dir.parent / "read.parquet"
    code = (
        "import sys; from pipeline import store; "
        "df, damaged = store.read_trials(sys.argv[1]); "
        "df.to_parquet(sys.argv[2]); print(len(damaged))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(results_dir), str(copy)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    return pd.read_parquet(copy), int(proc.stdout)


def drawn_fig2(summary: pd.DataFrame, path: Path, monkeypatch) -> list:
    """Fig. 2 drawn in this process from ``summary``: its axes (the figure is saved too)."""
    drawn = []
    save = figures._save
    monkeypatch.setattr(figures, "_save", lambda fig, p: (drawn.append(fig), save(fig, p)))
    figures.fig2_performance(summary, path, "note")
    monkeypatch.setattr(figures, "_save", save)
    return [ax for ax in drawn[0].axes if ax.get_title()]


def png_width(path: Path) -> int:
    return int.from_bytes(path.read_bytes()[16:20], "big")  # the IHDR chunk


def test_a_new_metric_row_reaches_the_store_summary_tables_and_fig2(tmp_path, monkeypatch):
    results_dir, out = tmp_path / "results", tmp_path / "report"
    run_cli(results_dir, *SWEEP, "M=2")  # stored before the metric existed
    new = with_new_metric(monkeypatch, tmp_path)
    proc = run_cli(results_dir, *SWEEP, "M=2,3")
    assert ran_counts(proc.stdout) == [0, 2, 0, 2]  # the old trials are found, not re-run

    rows, damaged = stored_rows(results_dir)
    assert damaged == 0 and len(rows) == 8
    old, added = rows[rows["M"] == 2], rows[rows["M"] == 3]
    assert old["mean_speed"].isna().all()  # read blank, not as damaged
    assert (added["mean_speed"] == added["path_length"] / added["steps"]).all()

    run_report(results_dir, out)
    summary = pd.read_csv(out / "summary.csv")
    columns = list(summary.columns)
    at = columns.index("rmst") - 3  # the last metric's columns, before the censored ones
    assert columns[at : at + 4] == ["mean_speed_mean", "mean_speed_lo", "mean_speed_hi", "rmst"]
    for algo in ("proposed", "fat"):
        won = added[(added["algo"] == algo) & added["success"]]
        assert len(won) == 2
        cell = summary[(summary["algo"] == algo) & (summary["M"] == 3)].iloc[0]
        assert cell["mean_speed_mean"] == pytest.approx(won["mean_speed"].mean(), rel=1e-12)
        assert cell["mean_speed_lo"] <= cell["mean_speed_mean"] <= cell["mean_speed_hi"]
        blank = summary[(summary["algo"] == algo) & (summary["M"] == 2)].iloc[0]
        assert blank[["mean_speed_mean", "mean_speed_lo", "mean_speed_hi"]].isna().all()
    paper_cell = summary[(summary["algo"] == "proposed") & (summary["M"] == 2)].iloc[0]
    assert paper_cell["n_success"] > 0 and paper_cell[["steps_mean", "path_mean"]].notna().all()
    pairs = pd.read_csv(out / "paired.csv").set_index("M")
    by_seed = added.pivot(index="seed", columns="algo", values="mean_speed")
    expected = (by_seed["fat"] - by_seed["proposed"]).mean()
    assert pairs.loc[3, "mean_speed_base_minus_prop"] == pytest.approx(expected, rel=1e-12)

    text = (out / "summary.md").read_text()
    assert "Damaged trial files skipped: **0**" in text
    assert "_hi | mean_speed_mean | mean_speed_lo | mean_speed_hi |" in text
    assert "| mean_speed: baseline − proposed | lo | hi |" in text

    axes = drawn_fig2(summary, tmp_path / "fig2.png", monkeypatch)
    titles = [ax.get_title() for ax in axes]
    assert titles == [f"surrounding: {m.label}" for m in summarised()]
    assert titles[-1] == f"surrounding: {new.label}" == "surrounding: mean speed"
    assert axes[-1].get_ylabel() == new.axis == "mean speed (distance per step)"
    line = axes[-1].get_lines()[0]  # the proposed rule's, the first in legend order
    proposed = summary[summary["algo"] == "proposed"].sort_values("M")
    assert list(line.get_xdata()) == [2, 3]
    assert line.get_ydata()[1] == proposed["mean_speed_mean"].iloc[1]
    monkeypatch.undo()  # the three metrics of the package again
    three = drawn_fig2(summary, tmp_path / "fig2-without.png", monkeypatch)
    assert len(three) == len(titles) - 1
    # The CLI drew the new panel too: one more column of panels, as wide as the others.
    ratio = png_width(out / "fig2_performance.png") / png_width(tmp_path / "fig2-without.png")
    assert ratio == pytest.approx(len(titles) / len(three), rel=0.1)
