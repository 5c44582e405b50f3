"""Kaplan-Meier, RMST and the paired success statistics against values worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from pipeline.report.matched import mcnemar_exact_p, newcombe_paired_interval
from pipeline.report.stats import bootstrap_mean_ci, rng_for
from pipeline.report.survival import capped_times, km_curve, rmst_and_median
from pipeline.report.tables import DIFF_RMST, DIFF_SUCCESS, paired, summarise
from tests.test_report import TRIALS, synthetic_row

TAU = 3000
STEPS, WON = [100, 200, 300, 3000], [True, True, True, False]


def test_km_curve_and_greenwood_log_log_band_by_hand():
    # events at 100, 200, 300 among 4 at risk, then one censored at tau:
    # S = 1 on [0,100), 3/4, 1/2, 1/4 until tau (censoring does not drop the curve)
    curve = km_curve(STEPS, WON, TAU)
    assert curve.t.tolist() == [0, 100, 200, 300, 3000]
    assert curve.s.tolist() == [1, 0.75, 0.5, 0.25, 0.25]
    # at t = 100: Greenwood var S^2 d/(n(n-d)) = 0.5625/12; se of log(-log S) =
    # sqrt(1/12) / |ln 0.75| = 0.288675 / 0.287682 = 1.003453; band S^exp(-+z se):
    # 0.75^exp(1.966728) = 0.75^7.14673 = 0.127947, 0.75^exp(-1.966728) = 0.75^0.139924 = 0.960549
    assert curve.lo[1] == pytest.approx(0.127947, abs=2e-6)
    assert curve.hi[1] == pytest.approx(0.960549, abs=2e-6)
    assert (curve.lo <= curve.s).all() and (curve.s <= curve.hi).all()


def test_rmst_is_the_area_under_the_curve_by_hand():
    # 100 * 1 + 100 * 0.75 + 100 * 0.5 + 2700 * 0.25 = 900 = mean(100, 200, 300, 3000)
    area, median = rmst_and_median(STEPS, WON, TAU)
    assert area == pytest.approx(900.0)
    assert median == 200  # the first step with S <= 1/2


def test_rmst_equals_the_mean_of_capped_times_and_the_plain_mean_without_failures():
    rng = np.random.default_rng(3)
    steps = rng.integers(50, TAU, size=40)
    won = rng.random(40) < 0.6
    steps[~won] = TAU
    assert rmst_and_median(steps, won, TAU)[0] == pytest.approx(
        capped_times(steps, won, TAU).mean()
    )
    all_won = np.ones(40, bool)
    assert rmst_and_median(steps, all_won, TAU)[0] == pytest.approx(steps.mean())


def test_no_success_and_no_median():
    area, median = rmst_and_median([TAU] * 3, [False] * 3, TAU)
    assert area == TAU and math.isnan(median)
    assert math.isnan(rmst_and_median([100, TAU, TAU], [True, False, False], TAU)[1])  # S: 2/3
    curve = km_curve([TAU] * 3, [False] * 3, TAU)
    assert curve.s.tolist() == [1, 1] and curve.lo.tolist() == [1, 1]


def test_rmst_interval_is_reproducible_and_brackets_the_estimate():
    """The summary's RMST interval: the bootstrap of the capped times (the RMST is their
    mean), seeded from the cell's label."""
    capped = capped_times(STEPS * 5, WON * 5, TAU)
    (lo,), (hi,) = bootstrap_mean_ci(capped, rng_for("cell"))
    (again_lo,), (again_hi,) = bootstrap_mean_ci(capped, rng_for("cell"))
    assert (lo, hi) == (again_lo, again_hi)
    area, median = rmst_and_median(STEPS * 5, WON * 5, TAU)
    assert lo < area < hi and area == pytest.approx(900.0) and median == 200


def test_newcombe_without_correlation_by_hand():
    # a, b, c, d = 0, 0, 3, 1: p1 = 0, p2 = 3/4; a margin is empty, so phi = 0.
    # Wilson 0/4 = (0, z^2/(4+z^2)) = (0, 0.489891); Wilson 3/4 = (0.300642, 0.954414)
    # lo = -0.75 - (0.954414 - 0.75) = -0.954414
    # hi = -0.75 + sqrt(0.449358^2 + 0.489891^2) = -0.75 + 0.664768 = -0.085232
    d, lo, hi = newcombe_paired_interval(0, 0, 3, 1)
    assert d == -0.75
    assert lo == pytest.approx(-0.954414, abs=2e-6) and hi == pytest.approx(-0.085232, abs=2e-6)


def test_newcombe_with_corrected_correlation_by_hand():
    # a, b, c, d = 8, 1, 1, 10 (n = 20): p1 = p2 = 0.45, D = 0.
    # ad - bc = 79 > n/2, so C = 79 - 10 = 69; phi = 69 / sqrt(9*11*9*11) = 69/99 = 0.696970
    # Wilson 9/20 = (0.258198, 0.657916): d1 = 0.191802, d2 = 0.207915
    # half = sqrt(d1^2 + d2^2 - 2 phi d1 d2) = sqrt(0.0800166 - 0.0555883) = 0.156296
    d, lo, hi = newcombe_paired_interval(8, 1, 1, 10)
    assert d == 0 and lo == pytest.approx(-0.156296, abs=2e-6)
    assert hi == pytest.approx(0.156296, abs=2e-6)
    # the correlation narrows it: without pairing (phi = 0) it would be sqrt(0.080017)
    assert hi < math.sqrt(0.191802**2 + 0.207915**2)


def test_newcombe_all_concordant_is_not_zero_width():
    d, lo, hi = newcombe_paired_interval(10, 0, 0, 0)
    assert d == 0 and lo < 0 < hi  # Wilson 10/10 = (0.722467, 1); no certainty from 10 pairs


def test_mcnemar_exact_by_hand():
    # 1 of 4 discordant pairs: two-sided 2 * P(X <= 1 | Bin(4, 1/2)) = 2 * 5/16 = 0.625
    assert mcnemar_exact_p(3, 1) == pytest.approx(0.625)
    assert mcnemar_exact_p(0, 3) == pytest.approx(0.25)  # 2 * (1/2)^3
    assert mcnemar_exact_p(0, 0) == 1.0


def test_mcnemar_is_scipys_binomtest_to_the_bit():
    pairs = [(b, c) for b in range(40) for c in range(40)]
    pairs += [tuple(map(int, p)) for p in np.random.default_rng(0).integers(0, 900, (100, 2))]
    for b, c in [*pairs, (500, 500), (1000, 3), (3, 1000)]:
        expected = binomtest(b, b + c, 0.5).pvalue if b + c else 1.0
        assert mcnemar_exact_p(b, c) == expected, (b, c)


@pytest.fixture(scope="module")
def rows() -> pd.DataFrame:
    return pd.DataFrame([synthetic_row(*t) for t in TRIALS])


def _one(table, **where):
    for key, value in where.items():
        table = table[table[key] == value]
    assert len(table) == 1
    return table.iloc[0]


def test_summary_time_to_success_columns_by_hand(rows):
    summary = summarise(rows)
    c = _one(summary, algo="proposed", pattern="top_right", M=1)
    assert (c.rmst, c.tts_median) == (900, 200)  # as in the hand example above
    assert c.rmst_lo <= 900 <= c.rmst_hi
    assert c.success_halfwidth == pytest.approx((c.success_hi - c.success_lo) / 2)
    assert c.rmst_halfwidth == pytest.approx((c.rmst_hi - c.rmst_lo) / 2 / 900)
    # FAT M=3: 150, fail, 130, 250 -> 130 + 0.75*20 + 0.5*100 + 0.25*2750 = 882.5
    c = _one(summary, algo="fat", M=3)
    assert (c.rmst, c.tts_median) == (882.5, 150)
    c = _one(summary, algo="fat", M=1)  # nothing solved: RMST = tau with certainty
    assert (c.rmst, c.rmst_lo, c.rmst_hi, c.rmst_halfwidth) == (3000, 3000, 3000, 0)
    assert math.isnan(c.tts_median)


def test_paired_success_and_rmst_differences_by_hand(rows):
    pairs = paired(rows)
    # M=3: seeds 0, 2, 3 both solved, seed 1 only proposed: a, b, c, d = 3, 0, 1, 0
    p = _one(pairs, M=3)
    assert p[DIFF_SUCCESS] == -0.25 and p.mcnemar_p == 1.0
    assert p[f"{DIFF_SUCCESS}_lo"] < -0.25 < p[f"{DIFF_SUCCESS}_hi"]
    # capped times fat - proposed: 150-50, 3000-70, 130-90, 250-110 -> 3210 / 4
    assert p[DIFF_RMST] == pytest.approx(802.5)
    assert p[f"{DIFF_RMST}_lo"] <= 802.5 <= p[f"{DIFF_RMST}_hi"]
    # M=1: FAT solved none, proposed 3 of 4: the hand example of Newcombe above
    p = _one(pairs, M=1)
    assert p[DIFF_SUCCESS] == -0.75 and p.mcnemar_p == pytest.approx(0.25)
    assert p[f"{DIFF_SUCCESS}_lo"] == pytest.approx(-0.954414, abs=2e-6)
    assert p[DIFF_RMST] == pytest.approx((2900 + 2800 + 2700 + 0) / 4)
