"""The report stage on small stores whose summary is worked out by hand."""

from __future__ import annotations

import datetime
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from pipeline import store
from pipeline.report.cli import load, main, parse_args
from pipeline.report.tables import DIFF_PATH, DIFF_STEPS, MEANS, summary_columns
from pipeline.trial_rows import TrialSpec, param_columns, trial_row
from shepherding import MODEL_VERSION, Params
from shepherding.results import METRICS

PROVENANCE = {"package_version": "test", "git_commit": None}

# (algo, pattern, M, seed, success, steps, path_length): 2 algos x top_right x M in (1, 3)
# x 4 seeds, plus two proposed bottom_left trials to filter on.
TRIALS = [
    ("proposed", "top_right", 1, 0, True, 100, 10.0),
    ("proposed", "top_right", 1, 1, True, 200, 20.0),
    ("proposed", "top_right", 1, 2, True, 300, 30.0),
    ("proposed", "top_right", 1, 3, False, 3000, 99.0),
    ("proposed", "top_right", 3, 0, True, 50, 5.0),
    ("proposed", "top_right", 3, 1, True, 70, 7.0),
    ("proposed", "top_right", 3, 2, True, 90, 9.0),
    ("proposed", "top_right", 3, 3, True, 110, 11.0),
    ("fat", "top_right", 1, 0, False, 3000, 50.0),
    ("fat", "top_right", 1, 1, False, 3000, 60.0),
    ("fat", "top_right", 1, 2, False, 3000, 70.0),
    ("fat", "top_right", 1, 3, False, 3000, 80.0),
    ("fat", "top_right", 3, 0, True, 150, 15.0),
    ("fat", "top_right", 3, 1, False, 3000, 300.0),
    ("fat", "top_right", 3, 2, True, 130, 13.0),
    ("fat", "top_right", 3, 3, True, 250, 25.0),
    ("proposed", "bottom_left", 1, 0, True, 120, 12.0),
    ("proposed", "bottom_left", 1, 1, True, 140, 14.0),
]


def synthetic_row(algo, pattern, M, seed, success, steps, path, **changes) -> dict:
    """A stored row with chosen results (not a real simulation)."""
    params = Params(alpha=1.0 if algo == "proposed" else 0.0).replace(**changes)
    spec = TrialSpec(algo, pattern, M, seed, params)
    return {
        **dict.fromkeys(m.name for m in METRICS),  # any other metric: blank
        "algo": algo,
        "pattern": pattern,
        "M": M,
        "seed": seed,
        "success": success,
        "steps": steps,
        "path_length": path,
        "sheep_in_goal": 50 if success else 10,
        **param_columns(params),
        "trial_key": spec.key,
        "model_version": MODEL_VERSION,
        "created_at": datetime.datetime.now(datetime.UTC),
        "wall_time_s": 0.0,
        **PROVENANCE,
    }


def report_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pipeline.report", *args],
        capture_output=True,
        text=True,
        timeout=120,
    )


def build(results: Path, out: Path, *args: str, capsys=None) -> str:
    """Run the report in this process; returns its stderr."""
    code = main([f"results_dir={results}", f"out_dir={out}", *args])
    err = capsys.readouterr().err if capsys else ""
    assert code == 0, err
    return err


@pytest.fixture(scope="module")
def small_store(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("small")
    for trial in TRIALS:
        store.write_trial(results, synthetic_row(*trial))
    return results


@pytest.fixture(scope="module")
def built(small_store, tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("report")
    proc = report_cli(f"results_dir={small_store}", f"out_dir={out}")
    assert proc.returncode == 0, proc.stderr
    return out, proc


def cell(summary: pd.DataFrame, **where) -> pd.Series:
    rows = summary
    for key, value in where.items():
        rows = rows[rows[key] == value]
    assert len(rows) == 1
    return rows.iloc[0]


def test_summary_by_hand(built):
    out, _ = built
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 5  # proposed x 3 (two top_right, one bottom_left), fat x 2
    assert "alpha" in summary.columns  # 1 for proposed, 0 for FAT: it varies
    c = cell(summary, algo="proposed", pattern="top_right", M=1)
    assert (c.n_trials, c.n_success, c.success_rate) == (4, 3, 0.75)
    assert c.steps_mean == 200 and c.steps_median == 200 and c.path_mean == 20
    assert c.steps_lo <= c.steps_mean <= c.steps_hi and c.path_lo <= c.path_mean <= c.path_hi
    c = cell(summary, algo="proposed", pattern="top_right", M=3)
    assert (c.n_success, c.steps_mean, c.steps_median, c.path_mean) == (4, 80, 80, 8)
    c = cell(summary, algo="fat", M=3)
    assert c.n_success == 3 and c.steps_median == 150
    assert c.steps_mean == pytest.approx((150 + 130 + 250) / 3)
    assert c.path_mean == pytest.approx((15 + 13 + 25) / 3)


def test_no_success_cell_is_blank_not_zero(built):
    out, _ = built
    c = cell(pd.read_csv(out / "summary.csv"), algo="fat", M=1)
    assert (c.n_trials, c.n_success, c.success_rate, c.success_lo) == (4, 0, 0.0, 0.0)
    z2 = 1.959963984540054**2
    assert c.success_hi == pytest.approx(z2 / (4 + z2))  # Wilson hi of 0/4: 0.489891
    for column in (
        "steps_mean",
        "steps_lo",
        "steps_hi",
        "steps_median",
        "path_mean",
        "path_lo",
        "path_hi",
    ):
        assert math.isnan(c[column]), column
    row = next(
        line
        for line in (out / "summary.md").read_text().splitlines()
        if line.startswith("| fat | top_right | 1 |")
    )
    blank = sum(len(summary_columns(m)) for m in MEANS)  # every mean metric: 7 today
    assert row.endswith("| 0.000 | 0.000 | 0.490 |" + "  |" * blank)


def test_paired_difference_by_hand(built):
    out, _ = built
    pairs = pd.read_csv(out / "paired.csv")
    assert len(pairs) == 2 and set(pairs["baseline"]) == {"fat"}
    p = cell(pairs, M=3)
    # seeds 0, 2, 3 both solved: fat - proposed = 150-50, 130-90, 250-110; 15-5, 13-9, 25-11
    assert (p.n_paired, p.n_both, p.only_proposed, p.only_baseline, p.neither) == (4, 3, 1, 0, 0)
    assert p[DIFF_STEPS] == pytest.approx((100 + 40 + 140) / 3)
    assert p[DIFF_PATH] == pytest.approx((10 + 4 + 14) / 3)
    assert p[f"{DIFF_STEPS}_lo"] <= p[DIFF_STEPS] <= p[f"{DIFF_STEPS}_hi"]
    p = cell(pairs, M=1)
    assert (p.n_both, p.only_proposed, p.only_baseline, p.neither) == (0, 3, 0, 1)
    assert math.isnan(p[DIFF_STEPS]) and math.isnan(p[f"{DIFF_PATH}_hi"])
    assert "baseline − proposed" in (out / "summary.md").read_text()


def test_full_build_writes_every_file_and_progress(built):
    out, proc = built
    for name in (
        "summary.csv",
        "summary.md",
        "paired.csv",
        "fig2_performance.png",
        "fig1_trajectories.png",
    ):
        assert (out / name).stat().st_size > 0, name
    assert not (out / "ablation.png").exists()
    assert "ablation.png`: not made" in (out / "summary.md").read_text()
    for name, axis in [
        ("resilience", "fault_count"),
        ("noise", "noise_sigma"),
        ("flock_size", "N"),
    ]:
        assert not (out / f"{name}.png").exists()
        assert f"{name}.png`: not made: no trials vary {axis}" in (out / "summary.md").read_text()
    assert "report: read 18 stored trials" in proc.stderr and "fig2_performance" in proc.stderr
    assert "Damaged trial files skipped: **0**" in (out / "summary.md").read_text()


def test_filtering_by_algo_pattern_and_m(small_store):
    trials, _ = load(parse_args([f"results_dir={small_store}", "algo=proposed", "M=1"]))
    assert set(trials["algo"]) == {"proposed"} and set(trials["M"]) == {1} and len(trials) == 6
    trials, _ = load(parse_args([f"results_dir={small_store}", "pattern=bottom_left"]))
    assert len(trials) == 2 and set(trials["pattern"]) == {"bottom_left"}
    trials, _ = load(parse_args([f"results_dir={small_store}", "algo=fat,proposed", "M=3"]))
    assert len(trials) == 8


def test_filtered_report_has_only_those_cells(small_store, tmp_path, capsys):
    build(small_store, tmp_path, "algo=proposed", "pattern=top_right", "M=3", capsys=capsys)
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert len(summary) == 1 and summary.loc[0, "steps_mean"] == 80
    assert "alpha" not in summary.columns  # constant once FAT is filtered out
    assert pd.read_csv(tmp_path / "paired.csv").empty


def test_no_matching_trials_is_one_line_naming_filter_and_path(small_store, tmp_path):
    proc = report_cli(f"results_dir={small_store}", f"out_dir={tmp_path}", "algo=ots", "M=3")
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "algo=ots" in lines[0] and "M=3" in lines[0]
    assert str(store.trials_root(small_store)) in lines[0]
    proc = report_cli(f"results_dir={tmp_path / 'nowhere'}")
    assert proc.returncode != 0 and len(proc.stderr.strip().splitlines()) == 1
    assert str(tmp_path / "nowhere") in proc.stderr


@pytest.mark.parametrize(
    ("arg", "named", "allowed"),
    [
        ("colour=red", "colour", "results_dir"),
        ("algo=fast", "fast", "proposed"),
        ("pattern=left", "left", "top_right"),
        ("M=two", "two", ">= 1"),
        ("fig1_M=0", "0", ">= 1"),
        ("results", "results", "key=value"),
    ],
)
def test_bad_argument_is_one_line_exit_2(arg, named, allowed):
    proc = report_cli(arg)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and "Traceback" not in proc.stderr
    assert named in lines[0] and allowed in lines[0]


def test_damaged_file_is_skipped_and_counted(small_store, tmp_path, capsys):
    results = tmp_path / "results"
    shutil.copytree(small_store, results)
    key = synthetic_row(*TRIALS[13])["trial_key"]
    folder = store.partition_dir(results, "fat", "top_right", 3)
    (victim,) = [
        p for p in folder.glob("*.parquet") if key in pd.read_parquet(p)["trial_key"].tolist()
    ]
    victim.write_bytes(victim.read_bytes()[:200])
    err = build(results, tmp_path / "out", capsys=capsys)
    assert f"warning: skipping damaged trial file {victim}" in err
    text = (tmp_path / "out" / "summary.md").read_text()
    assert "Damaged trial files skipped: **1**" in text and victim.name in text
    c = cell(pd.read_csv(tmp_path / "out" / "summary.csv"), algo="fat", M=3)
    assert (c.n_trials, c.n_success) == (3, 3)


def test_rebuild_gives_identical_bytes(built, small_store, tmp_path, capsys):
    out, _ = built
    build(small_store, tmp_path, capsys=capsys)
    for name in ("summary.csv", "paired.csv", "summary.md"):
        assert (tmp_path / name).read_bytes() == (out / name).read_bytes(), name
    shutil.rmtree(tmp_path)
    build(small_store, tmp_path, capsys=capsys)
    assert (tmp_path / "summary.csv").read_bytes() == (out / "summary.csv").read_bytes()


def test_ablation_only_when_alpha_and_d4_vary(tmp_path, capsys):
    results = tmp_path / "results"
    for i, (alpha, d4) in enumerate([(a, d) for a in (0.5, 1.0) for d in (1.0, 2.0)]):
        for seed in range(2):
            row = synthetic_row(
                "proposed",
                "top_right",
                3,
                seed,
                seed == 0 or i % 2 == 0,
                100 + 10 * i + seed,
                20.0 + i,
                alpha=alpha,
                d4=d4,
            )
            store.write_trial(results, row)
    build(results, tmp_path / "out", capsys=capsys)
    assert (tmp_path / "out" / "ablation.png").stat().st_size > 0
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert {"alpha", "d4"} <= set(summary.columns) and len(summary) == 4
    build(results, tmp_path / "out", "algo=proposed", "M=3", capsys=capsys)
    assert (tmp_path / "out" / "ablation.png").exists()
    store.write_trial(results, synthetic_row("fat", "top_right", 3, 0, True, 200, 30.0))
    proc = report_cli(f"results_dir={results}", f"out_dir={tmp_path / 'out'}", "ablation_M=1")
    assert proc.returncode == 2 and "ablation_M=1" in proc.stderr


@pytest.fixture(scope="module")
def real_store(tmp_path_factory) -> Path:
    """Real trials (simulated, short) so Fig. 1 re-simulates what was stored."""
    results = tmp_path_factory.mktemp("real")
    params = Params(max_steps=400)
    for algo in ("proposed", "fat"):
        for pattern in ("bottom_left", "surrounding"):
            for seed in range(2):
                p = params if algo == "proposed" else params.replace(alpha=0.0)
                row = trial_row(TrialSpec(algo, pattern, 3, seed, p))
                store.write_trial(
                    results,
                    {**row, **PROVENANCE, "created_at": datetime.datetime.now(datetime.UTC)},
                )
    return results


def test_fig1_resimulates_real_trials(real_store, tmp_path, capsys):
    err = build(real_store, tmp_path, capsys=capsys)
    assert (tmp_path / "fig1_trajectories.png").stat().st_size > 0
    assert (tmp_path / "fig2_performance.png").stat().st_size > 0
    assert "warning: re-simulating" not in err
    text = (tmp_path / "summary.md").read_text()
    assert "fig1_trajectories.png`: M = 3" in text and "**no**" not in text
    assert "max_steps=400" in text  # figures name their departures from the paper


def test_model_versions_are_never_pooled(tmp_path, capsys):
    results = tmp_path / "results"
    for seed, version in ((0, MODEL_VERSION - 1), (1, MODEL_VERSION)):
        row = synthetic_row("proposed", "top_right", 3, seed, True, 100 + seed, 10.0)
        row |= {"model_version": version, "trial_key": f"v{version}-{seed}"}
        store.write_trial(results, row)
    build(results, tmp_path / "out", capsys=capsys)
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(summary["model_version"]) == [MODEL_VERSION - 1, MODEL_VERSION]
    assert list(summary["n_trials"]) == [1, 1] and list(summary["steps_mean"]) == [100, 101]
    assert summary["steps_lo"].isna().all()  # one success: mean shown, no interval


def test_robustness_studies_get_a_figure_and_summary_rows_each(tmp_path, capsys):
    """Plain trials, and from them k = 1, 2 failing (both modes), sigma = 1, N = 25."""
    results = tmp_path / "results"
    settings = [{}, {"noise_sigma": 1.0}, {"N": 25}] + [
        {"fault_count": k, "fault_mode": m} for k in (1, 2) for m in ("freeze", "remove")
    ]
    for algo in ("proposed", "fat"):
        for i, changes in enumerate(settings):
            for seed in range(2):
                row = synthetic_row(
                    algo, "top_right", 3, seed, seed == 0, 100 + 10 * i + seed, 10.0, **changes
                )
                store.write_trial(results, row)
    out = tmp_path / "out"
    err = build(results, out, capsys=capsys)
    for name in ("resilience", "noise", "flock_size"):
        assert (out / f"{name}.png").stat().st_size > 0, name
        assert f"drawing {name}.png" in err
    summary = pd.read_csv(out / "summary.csv")
    assert {"fault_count", "fault_mode", "noise_sigma", "N"} <= set(summary.columns)
    assert len(summary) == 2 * len(settings)
    c = cell(summary, algo="fat", fault_count=2, fault_mode="remove")
    assert (c.n_trials, c.n_success, c.steps_mean, c.noise_sigma, c.N) == (2, 1, 160, 0, 50)
    c = cell(summary, algo="proposed", noise_sigma=1.0)
    assert (c.fault_count, c.fault_mode, c.steps_mean) == (0, "freeze", 110)
    text = (out / "summary.md").read_text()
    assert "Shepherd failure: k of the M shepherds fail at step 100" in text
    assert "k = 0, the plain model, starts every mode's line" in text
    assert "fig2_performance.png`: model_version 1; parameters: the paper's values" in text
    # the paired table matches seeds within each robustness setting
    pairs = pd.read_csv(out / "paired.csv")
    assert len(pairs) == len(settings) and (pairs["n_paired"] == 2).all()


def test_resilience_with_one_mode_at_another_step(tmp_path, capsys):
    results = tmp_path / "results"
    for k in (0, 1, 2):
        for seed in range(2):
            changes = {"fault_count": k, "fault_step": 50}
            row = synthetic_row("proposed", "surrounding", 3, seed, True, 100 + k, 9.0, **changes)
            store.write_trial(results, row)
    build(results, tmp_path / "out", capsys=capsys)
    assert (tmp_path / "out" / "resilience.png").stat().st_size > 0
    text = (tmp_path / "out" / "summary.md").read_text()
    assert "k of the M shepherds fail at step 50; one line" in text
    summary = pd.read_csv(tmp_path / "out" / "summary.csv")
    assert list(summary["fault_count"]) == [0, 1, 2] and "fault_mode" not in summary
    assert list(summary["fault_step"]) == [100, 50, 50]  # k = 0: the plain model's
