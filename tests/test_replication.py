"""replication=precision: Stein's two-stage seed counts by hand, their coverage on
synthetic sources, the real CLI (cached, consecutive seeds) and the unchanged default."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from pipeline.config import preflight
from pipeline.replication import seeds_needed
from pipeline.report.stats import bootstrap_mean_ci, wilson_interval
from pipeline.trial_rows import TrialSpec
from shepherding import Params
from tests.cli import ran_counts, run_cli, table

PRECISION = SimpleNamespace(halfwidth=SimpleNamespace(success=0.03, time=0.05), max_seeds=1000)
TIME_ONLY = SimpleNamespace(halfwidth=SimpleNamespace(success=0.99, time=0.05), max_seeds=1000)
REPETITIONS = 400
# 0.95 +- 2.3 standard errors of a coverage estimated from 400 repetitions
# (sqrt(0.95 * 0.05 / 400) = 0.0109). Not loose: an interval whose true coverage were 0.90
# lands inside only with probability ~5% (0.925 is 1.7 SE of 0.015 above 0.90), and one
# whose true coverage were 0.99 with probability ~0.1%.
COVERAGE_BAND = (0.925, 0.975)


def test_seed_counts_by_hand():
    # t_{19, 0.975} = 2.093024, z^2 = 3.841459.
    # 20 of 20 solved: Wilson centre p~ = (20 + 1.920729) / 23.841459 = 0.919437,
    # p~(1 - p~) = 0.074072, n = ceil(2.093024^2 * 0.074072 / 0.03^2) = ceil(360.55) = 361
    # capped times 10 x 1000, 10 x 1400: mean 1200, sd 205.1957, h = 0.05 * 1200 = 60,
    # n = ceil((2.093024 * 205.1957 / 60)^2) = ceil(51.24) = 52
    steps = np.array([1000] * 10 + [1400] * 10)
    plan = seeds_needed(np.ones(20, bool), steps, 3000, PRECISION)
    assert (plan.n, plan.n_success, plan.n_time, plan.capped) == (361, 361, 52, False)
    # 10 of 20: p~ = 1/2, n = ceil(2.093024^2 * 0.25 / 0.0009) = 1217 > 1000: capped;
    # failures count as max_steps = 3000 in the time target.
    won = np.arange(20) < 10
    plan = seeds_needed(won, np.where(won, 500, 3000), 3000, PRECISION)
    assert (plan.n, plan.n_success, plan.capped) == (1000, 1217, True)
    # identical times (sd 0) need no more than the pilot
    plan = seeds_needed(np.ones(20, bool), np.full(20, 700), 3000, TIME_ONLY)
    assert (plan.n, plan.n_time) == (20, 20)


def test_coverage_on_a_bernoulli_source():
    # success rate p = 0.9: the pilot's 20 draws choose n, then the report's Wilson
    # interval over all n draws must contain p about 95% of the time
    rng = np.random.default_rng(12)
    hits, widths = 0, []
    for _ in range(REPETITIONS):
        draws = rng.random(1000) < 0.9
        n = seeds_needed(draws[:20], np.ones(20), 1.0, PRECISION).n
        lo, hi = wilson_interval(int(draws[:n].sum()), n)
        hits += lo <= 0.9 <= hi
        widths.append((hi - lo) / 2)
    assert COVERAGE_BAND[0] <= hits / REPETITIONS <= COVERAGE_BAND[1]
    assert np.mean(widths) <= 0.03  # the target half-width, met on average


def test_coverage_on_a_normal_source():
    # times ~ N(1000, 300^2): n from the pilot's variance for +-5% of the mean, then the
    # report's percentile bootstrap of the mean over all n draws (1000 resamples here)
    rng = np.random.default_rng(13)
    hits, widths = 0, []
    for _ in range(REPETITIONS):
        draws = rng.normal(1000.0, 300.0, 1000)
        n = seeds_needed(np.ones(20, bool), draws[:20], 1e9, TIME_ONLY).n
        (lo,), (hi,) = bootstrap_mean_ci(draws[:n], rng, n_boot=1000)
        hits += lo <= 1000.0 <= hi
        widths.append((hi - lo) / 2 / 1000.0)
    assert COVERAGE_BAND[0] <= hits / REPETITIONS <= COVERAGE_BAND[1]
    # Stein's n gives the target on average: the realised width uses s_n, not s_0, and
    # z / t_19 = 0.936; so about 0.047, within 10% of 0.05
    assert 0.045 <= np.mean(widths) <= 0.055


SMALL = ["algo=proposed", "pattern=top_right", "M=1", "world.max_steps=150"]


def test_default_is_the_fixed_seed_sweep_unchanged(tmp_path):
    proc = run_cli(tmp_path, *SMALL, "n_seeds=2")
    assert "precision" not in proc.stdout and ran_counts(proc.stdout) == [2]
    params = Params(max_steps=150)
    expected = {TrialSpec("proposed", "top_right", 1, s, params).key for s in (0, 1)}
    assert set(table(tmp_path)["trial_key"]) == expected


def test_precision_run_prints_why_and_stores_ordinary_consecutive_seeds(tmp_path):
    args = [*SMALL, "seed_offset=5", "replication=precision", "replication.pilot=3"]
    proc = run_cli(tmp_path, *args, "replication.max_seeds=6")
    # at 150 steps nothing is solved: p~ = 1.920729/6.841459 = 0.28, so the success
    # target wants ceil(4.302653^2 * 0.2019 / 0.0009) = 4154 seeds: capped at 6
    line = next(x for x in proc.stdout.splitlines() if x.startswith("precision"))
    assert line.startswith("precision proposed top_right M=1: pilot seeds 5-7 solved 0/3")
    assert line.endswith("-> seeds 5-10 (6, capped at max_seeds=6)")
    assert "success ±0.03 needs 4154" in line
    assert ran_counts(proc.stdout) == [3, 3]  # the pilot, then the rest
    assert sorted(table(tmp_path)["seed"]) == list(range(5, 11))
    again = run_cli(tmp_path, *SMALL, "seed_offset=5", "n_seeds=6")
    assert ran_counts(again.stdout) == [0]  # a later fixed-seed sweep reuses every trial


@pytest.mark.parametrize(
    "args, message",
    [
        (["replication.pilot=5"], "replication.pilot is read only with replication=precision"),
        (
            ["replication=precision", "replication.pilot=1"],
            "replication.pilot=1 is not allowed: need a whole number >= 2",
        ),
        (
            ["replication=precision", "replication.halfwidth.time=0"],
            "replication.halfwidth.time=0 is not allowed: need a number in (0, 1)",
        ),
        (
            ["replication=precision", "replication.max_seeds=10", "replication.pilot=20"],
            "replication.max_seeds=10 is not allowed: need at least replication.pilot=20",
        ),
        (["replication=stein"], "replication='stein' is not known: use one of fixed, precision"),
    ],
)
def test_preflight_refuses_bad_replication_settings(args, message):
    with pytest.raises(ValueError) as err:
        preflight(args)
    assert str(err.value) == message


def test_bad_replication_setting_is_one_line_before_any_trial(tmp_path):
    proc = run_cli(tmp_path, "replication=precision", "replication.pilot=x", check=False)
    assert proc.returncode == 1 and proc.stderr.strip().count("\n") == 0
    assert "replication.pilot='x' is not allowed" in proc.stderr
    assert not (tmp_path / "trials").exists()
