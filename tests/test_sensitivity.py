"""Sensitivity studies: the design, its storage, the output measures and the indices, through
the real run and report CLIs and the real store on disk."""

from __future__ import annotations

import dataclasses
import datetime
import re

import numpy as np
import pandas as pd
import pytest
from scipy.stats import CensoredData, ecdf

from pipeline import store
from pipeline.config import preflight
from pipeline.sensitivity import (
    Study,
    analysis_seed,
    indices,
    make_design,
    point_outputs,
    read_study,
    seed_share,
    stored_design,
    study_dir,
    time_to_success,
    trial_specs,
    write_study,
)
from pipeline.trial_rows import param_columns
from shepherding import MODEL_VERSION, Params
from shepherding.results import METRICS
from tests.cli import ran_counts, run_cli, run_report

# Ishigami (a = 7, b = 0.1) on x in [-pi, pi]^3: S1 and ST worked out analytically
# (Saltelli et al. 2008, sec. 4.7; SALib's own test values).
ISHIGAMI_S1 = np.array([0.3139, 0.4424, 0.0])
ISHIGAMI_ST = np.array([0.5576, 0.4424, 0.2437])
RANGES = (("d1", 1.0, 5.0), ("d2", 25.0, 200.0), ("d3", 0.0, 2.0))
SMALL_STUDY = [
    "+experiment=sensitivity",
    "sensitivity.base_samples=2",
    "sensitivity.seeds_per_point=1",
    "world.max_steps=60",
    "M=3",
    "pattern=top_right",
]


def study(method="sobol", base=64, factors=RANGES, seeds=1, second_order=False) -> Study:
    return Study(
        method=method,
        factors=factors,
        base_samples=base,
        seeds_per_point=seeds,
        seed_offset=0,
        design_seed=3,
        second_order=second_order,
        num_levels=4,
        algo="proposed",
        M=3,
        patterns=("top_right",),
        params=Params(),
    )


def ishigami(study: Study, design: np.ndarray) -> np.ndarray:
    """Ishigami of the design mapped affinely onto [-pi, pi]^3 (indices are unchanged by
    an affine map of each factor)."""
    lows, highs = (np.array([f[i] for f in study.factors]) for i in (1, 2))
    x = -np.pi + 2 * np.pi * (design - lows) / (highs - lows)
    return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def store_rows(results, rows: list[dict]) -> None:
    """The one place these tests write trials (through the store's API)."""
    for row in rows:
        store.write_trial(results, row)


def synthetic_row(spec, path_length: float, steps: int, success: bool) -> dict:
    """A schema-valid stored row for ``spec`` with the given results."""
    return {
        **dict.fromkeys(m.name for m in METRICS),  # any other metric: blank
        "algo": spec.algo,
        "pattern": spec.pattern,
        "M": spec.M,
        "seed": spec.seed,
        "success": success,
        "steps": steps,
        "path_length": path_length,
        "sheep_in_goal": 50 if success else 0,
        **param_columns(spec.params),
        "trial_key": spec.key,
        "model_version": MODEL_VERSION,
        "package_version": "test",
        "git_commit": None,
        "created_at": datetime.datetime.now(datetime.UTC),
        "wall_time_s": 0.0,
    }


def test_ishigami_indices_through_design_store_and_report(tmp_path):
    """Ishigami as a stored 'path length': the report CLI rebuilds, from the stored design and
    the stored trials alone, exactly the indices SALib gives on the in-memory outputs, and
    they agree with the analytic values."""
    results = tmp_path / "results"
    s = study(base=64, seeds=2)
    design = stored_design(results, s)
    Y = ishigami(s, design)
    rows = [
        synthetic_row(spec, float(Y[i // 2]), 100 + spec.seed, True)
        for i, spec in enumerate(trial_specs(s, design))
    ]
    store_rows(results, rows)
    run_report(results, tmp_path / "report")
    table = pd.read_csv(tmp_path / "report" / "sensitivity.csv")
    path = table[table["measure"] == "path_length"].set_index("factor").loc[list(s.names)]
    direct, _ = indices(s, design, Y, analysis_seed(s, "top_right", "path_length"))
    for name in ("S1", "ST"):
        np.testing.assert_allclose(path[name], direct[name], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(path[f"{name}_hi"] - path[name], direct[f"{name}_conf"])
    # The path is proven by the equality above; 64 base points give wide intervals (95%
    # half-widths up to about 0.3), so against the analytic values this is a coarse check
    # (test_ishigami_indices_match_the_analytic_values is the fine one): they lie within
    # two half-widths (about four bootstrap standard errors), and x1 > x2 > x3 in ST.
    for name, truth in (("S1", ISHIGAMI_S1), ("ST", ISHIGAMI_ST)):
        conf = (path[f"{name}_hi"] - path[name]).to_numpy()
        assert np.all(np.abs(path[name].to_numpy() - truth) < 2 * conf), (name, path)
    assert path["ST"].is_monotonic_decreasing
    # Seeds differ only in steps (by one at every point): all of the path's variance is
    # between points.
    assert path["seed_share"].iloc[0] == 0.0
    time = table[table["measure"] == "completion_time"]
    assert time["ST"].isna().all()  # 100.5 steps at every point: no variance to apportion


def test_ishigami_indices_match_the_analytic_values():
    """The index computation itself, with 4,096 base points: within two 95% half-widths
    (about four standard errors) of the analytic values, and those half-widths small."""
    s = study(base=4096)
    design = make_design(s)
    first, pairs = indices(s, design, ishigami(s, design), seed=1)
    assert pairs is None
    assert first["factor"].tolist() == ["d1", "d2", "d3"]
    for name, truth in (("S1", ISHIGAMI_S1), ("ST", ISHIGAMI_ST)):
        conf = first[f"{name}_conf"].to_numpy()
        assert conf.max() < 0.05
        assert np.all(np.abs(first[name].to_numpy() - truth) < 2 * conf), (name, first)


def test_linear_model_morris_effects_are_exact():
    """For Y = sum a_i x_i every elementary effect is a_i (high_i - low_i) in SALib's unit
    scaling, so mu* = |a_i| (high_i - low_i), mu = that with its sign, and sigma = 0."""
    s = study(method="morris", base=10)
    design = make_design(s)
    a = np.array([2.0, -0.01, 0.0])
    first, _ = indices(s, design, design @ a, seed=1)
    spans = np.array([hi - lo for _, lo, hi in s.factors])
    np.testing.assert_allclose(first["mu_star"], np.abs(a) * spans, rtol=1e-12)
    np.testing.assert_allclose(first["mu"], a * spans, rtol=1e-12)
    np.testing.assert_allclose(first["sigma"], 0, atol=1e-12)


def test_design_sizes_and_ranges():
    for method, second, n in (("sobol", True, 16 * 8), ("sobol", False, 16 * 5), ("morris", 0, 64)):
        s = study(method=method, base=16, second_order=bool(second))
        design = make_design(s)
        assert design.shape == (s.n_points, 3) == (n, 3)
        for column, (_, lo, hi) in zip(design.T, s.factors, strict=True):
            assert lo <= column.min() and column.max() <= hi


def test_default_study_is_about_110000_trials():
    """Issue 13's scale: Sobol', base 256, 8 factors (S2 too), 4 seeds, 3 placements, 2 M."""
    factors = tuple((n, 0.0, 1.0) for n in ("d1", "d2", "d3", "d4", "alpha", "c1", "c2", "c4"))
    s = dataclasses.replace(
        study(base=256, factors=factors, seeds=4, second_order=True),
        patterns=("bottom_left", "top_right", "surrounding"),
    )
    assert s.n_points == 4608 and 2 * s.n_trials == 110_592


def test_rmst_is_the_area_under_the_kaplan_meier_curve():
    """completion_time: the mean of times censored at max_steps equals the area under
    scipy's Kaplan-Meier estimate of P(not yet done at t) from 0 to max_steps."""
    trials = pd.DataFrame(
        {
            "point": 0,
            "success": [True, True, False, True, False, True],
            "steps": [120, 480, 500, 37, 500, 480],
            "max_steps": 500,
            "path_length": 1.0,
        }
    )
    km = ecdf(CensoredData(uncensored=[120, 480, 37, 480], right=[500, 500])).sf
    times = np.concatenate([[0.0], km.quantiles, [500.0]])
    survival = np.concatenate([[1.0], km.probabilities])
    area = float(np.sum(survival * np.diff(np.minimum(times, 500.0))))
    rmst = point_outputs(trials, by=["point"])["completion_time"].iloc[0]
    assert rmst == pytest.approx(area, rel=1e-12)
    assert rmst == pytest.approx((120 + 480 + 500 + 37 + 500 + 480) / 6, rel=1e-12)
    np.testing.assert_array_equal(time_to_success(trials), [120, 480, 500, 37, 500, 480])


def test_seed_share_by_hand():
    """Points 0 and 1 with values 1, 3 and 5, 7: within-point variances 2 and 2, total
    variance of 1, 3, 5, 7 is 20/3, so the seeds' share is 2 / (20/3) = 0.3."""
    trials = pd.DataFrame(
        {
            "point": [0, 0, 1, 1],
            "success": [True, False, True, False],
            "steps": [10, 10, 10, 10],
            "max_steps": 100,
            "path_length": [1.0, 3.0, 5.0, 7.0],
        }
    )
    share = seed_share(trials)
    assert share["path_length"] == pytest.approx(0.3, rel=1e-12)
    # success (and so time, 10 or max_steps 100) alternates by seed alike at both points:
    # within-point variances 0.5 and 0.5, total 1/3, share 1.5 (an estimate above 1 is
    # possible when the points do not differ at all).
    assert share["success_rate"] == pytest.approx(1.5, rel=1e-12)
    assert share["completion_time"] == pytest.approx(1.5, rel=1e-12)


def test_design_round_trips_and_damage_is_detected(tmp_path):
    s = study(base=8)
    design = stored_design(tmp_path, s)
    folder = study_dir(tmp_path, s)
    stored, again = read_study(folder)
    assert stored.record() == s.record() and np.array_equal(again, design)
    np.testing.assert_array_equal(stored_design(tmp_path, s), design)  # read, not remade
    (folder / "design.parquet").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="unreadable"):
        read_study(folder)
    assert not list(folder.glob(".tmp-*"))


def test_run_cli_runs_the_design_resumes_and_reuses_the_stored_design(tmp_path):
    """A study is one Hydra job per M running its whole design; a rerun runs nothing; the
    stored design (not a fresh one) decides which trials run."""
    results = tmp_path / "results"
    first = run_cli(results, "-m", *SMALL_STUDY)
    assert ran_counts(first.stdout) == [2 * 18]  # base 2 x (2 x 8 + 2) points x 1 seed
    assert "sensitivity study sobol-proposed-M=3-" in first.stdout
    (folder,) = (results / "sensitivity").iterdir()
    s, design = read_study(folder)
    assert len(store.read_trials(results)[0]) == 36
    assert ran_counts(run_cli(results, "-m", *SMALL_STUDY).stdout) == [0]
    moved = design.copy()
    moved[5] = [(lo + hi) / 2 for _, lo, hi in s.factors]
    write_study(folder, s, moved)
    assert ran_counts(run_cli(results, "-m", *SMALL_STUDY).stdout) == [1]


def test_report_cli_analyses_finished_studies_and_names_an_unfinished_one(tmp_path):
    """A Sobol' and a Morris study run through the CLI are analysed; a study whose design
    is stored but only half of whose trials are is named, not analysed."""
    results = tmp_path / "results"
    run_cli(results, "-m", *SMALL_STUDY)
    run_cli(results, "-m", *SMALL_STUDY, "study=morris")  # 2 trajectories x 9 points
    unfinished = dataclasses.replace(study(base=8, seeds=2), M=10)
    specs = trial_specs(unfinished, stored_design(results, unfinished))
    store_rows(results, [synthetic_row(spec, 1.0, 10, True) for spec in specs[::2]])
    proc = run_report(results, tmp_path / "report")
    table = pd.read_csv(tmp_path / "report" / "sensitivity.csv")
    assert set(table["M"]) == {3} and set(table["pattern"]) == {"top_right"}
    assert table.groupby("method").size().to_dict() == {"morris": 3 * 8, "sobol": 3 * 8}
    assert set(table["measure"]) == {"success_rate", "completion_time", "path_length"}
    sobol, morris = (table[table["method"] == m] for m in ("sobol", "morris"))
    assert sobol["ST"].notna().any() and sobol["mu_star"].isna().all()
    assert morris["mu_star"].notna().all() and morris["ST"].isna().all()
    summary = (tmp_path / "report" / "summary.md").read_text()
    assert f"{len(specs) // 2} of {len(specs)} trials stored" in summary
    for name in ("sensitivity.png", "sensitivity_morris.png"):
        assert (tmp_path / "report" / name).stat().st_size > 10_000
        assert f"drawing {name}" in proc.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["sensitivity.method=sobolx"], "sensitivity.method='sobolx' is not known: use one of"),
        (["sensitivity.base_samples=100"], "sensitivity.base_samples=100 is not allowed for sobol"),
        (["sensitivity.seeds_per_point=0"], "sensitivity.seeds_per_point=0 is not allowed"),
        (
            ["sensitivity.factors.d1=[5,1]"],
            "sensitivity.factors.d1=[5, 1] is not allowed: need low",
        ),
        (["sensitivity.factors.N=[10,20]"], "sensitivity.factors.N is not a real-valued"),
        (["sensitivity.factors.d1=[-1,1]"], "d1=-1.0 is not allowed"),
        (["sensitivity.typo=1"], "sensitivity.typo is not a setting: sensitivity has factors"),
        (["study=sobel"], "study='sobel' is not known: use one of morris, sobol"),
    ],
)
def test_preflight_names_bad_sensitivity_settings(args, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        preflight(["-m", "+experiment=sensitivity", *args])


def test_preflight_accepts_the_presets_and_morris_bases():
    preflight(["-m", "+experiment=sensitivity"])
    preflight(["-m", "+experiment=sensitivity", "study=morris", "sensitivity.base_samples=100"])


def test_sensitivity_settings_need_the_experiment(tmp_path):
    proc = run_cli(tmp_path, "sensitivity.base_samples=16", check=False)
    assert proc.returncode != 0
    assert proc.stderr.strip().splitlines()[-1] == (
        "error: sensitivity.base_samples is a setting of +experiment=sensitivity: add it"
    )
