"""The report's intervals against values worked out by hand, and their edge cases."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy.stats import binomtest, bootstrap

from pipeline.report import resample
from pipeline.report.resample import resampled_means
from pipeline.report.stats import bootstrap_mean_ci, rng_for, wilson_interval

Z2 = 1.959963984540054**2  # z_{0.975}^2 = 3.841459


def test_wilson_eight_of_ten_by_hand():
    # p = 0.8, n = 10, z = 1.959964, z^2 = 3.841459; denominator 1 + z^2/n = 1.3841459
    # centre = (p + z^2/(2n)) / 1.3841459 = (0.8 + 0.1920729) / 1.3841459 = 0.7167402
    # half   = z sqrt(p(1-p)/n + z^2/(4n^2)) / 1.3841459
    #        = 1.959964 * sqrt(0.016 + 0.0096036) / 1.3841459
    #        = 1.959964 * 0.1600114 / 1.3841459 = 0.3136166 / 1.3841459 = 0.2265777
    # interval = (0.7167402 - 0.2265777, 0.7167402 + 0.2265777) = (0.4901625, 0.9433179)
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4901625, abs=1e-6)
    assert hi == pytest.approx(0.9433179, abs=1e-6)


def test_wilson_none_and_all_succeed():
    # k = 0: centre = half = (z^2/2n) / (1 + z^2/n), so (0, z^2 / (n + z^2)) = (0, 0.2775328)
    lo, hi = wilson_interval(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-12)
    assert hi == pytest.approx(Z2 / (10 + Z2), abs=1e-9) and hi == pytest.approx(0.2775328)
    # k = n mirrors it: (n / (n + z^2), 1)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(10 / (10 + Z2), abs=1e-9)
    assert hi == pytest.approx(1.0, abs=1e-12)


def test_wilson_needs_a_trial():
    with pytest.raises(ValueError, match="n=0"):
        wilson_interval(0, 0)


def test_bootstrap_is_reproducible_and_contains_the_mean():
    values = np.array([120.0, 340.0, 95.0, 410.0, 260.0, 180.0, 300.0])
    a = bootstrap_mean_ci(values, rng_for("cell"))
    b = bootstrap_mean_ci(values, rng_for("cell"))
    c = bootstrap_mean_ci(values, rng_for("another cell"))
    assert a[0][0] == b[0][0] and a[1][0] == b[1][0]  # to the digit
    assert (a[0][0], a[1][0]) != (c[0][0], c[1][0])
    assert a[0][0] < values.mean() < a[1][0]
    assert values.min() <= a[0][0] and a[1][0] <= values.max()


def test_bootstrap_agrees_with_scipy_percentile():
    values = np.random.default_rng(1).gamma(2.0, 300.0, size=60)
    (lo,), (hi,) = bootstrap_mean_ci(values, rng_for("x"), n_boot=20000)
    ref = bootstrap(
        (values,), np.mean, n_resamples=20000, method="percentile", rng=np.random.default_rng(2)
    ).confidence_interval
    width = ref.high - ref.low
    assert lo == pytest.approx(ref.low, abs=0.03 * width)
    assert hi == pytest.approx(ref.high, abs=0.03 * width)


def test_bootstrap_columns_share_each_resample():
    x = np.array([3.0, 8.0, 1.0, 9.0, 4.0])
    lo, hi = bootstrap_mean_ci(np.column_stack([x, 2 * x]), rng_for("pair"))
    assert lo[1] == pytest.approx(2 * lo[0]) and hi[1] == pytest.approx(2 * hi[0])


def test_bootstrap_degenerate_cases():
    for values in (np.array([]), np.array([250.0])):
        lo, hi = bootstrap_mean_ci(values, rng_for("d"))
        assert np.isnan(lo).all() and np.isnan(hi).all()
    lo, hi = bootstrap_mean_ci(np.full(5, 7.5), rng_for("d"))
    assert lo[0] == pytest.approx(7.5) and hi[0] == pytest.approx(7.5)
    lo, hi = bootstrap_mean_ci(np.empty((0, 2)), rng_for("d"))
    assert lo.shape == (2,) and np.isnan(lo).all()


def _numpy_means(values, rng, n_boot):
    """The resample the bootstrap's definition builds: what resampled_means must equal."""
    return values[rng.integers(0, len(values), size=(n_boot, len(values)))].mean(axis=1)


@pytest.mark.parametrize("n", [2, 3, 7, 8, 9, 17, 128, 129, 1000, 1666, 20000])
@pytest.mark.parametrize("kind", ["whole", "pair", "steps_and_path", "fractions"])
def test_resampled_means_are_numpys_to_the_bit(n, kind):
    data = np.random.default_rng(n)
    values = {
        "whole": data.integers(-3000, 3000, n).astype(float)[:, None],
        "pair": data.random((n, 2)) * 1000 - 300,
        "steps_and_path": np.column_stack([data.integers(100, 3000, n), data.random(n) * 500]),
        "fractions": data.random((n, 1)),  # numpy's own path: its pairwise sum is not exact
    }[kind]
    n_boot = 30 if n > 1000 else 300
    for start in (0, 1):  # a fresh generator, and one holding half of a 64-bit output
        ours, theirs = rng_for(f"{n}"), rng_for(f"{n}")
        ours.integers(0, 9, start), theirs.integers(0, 9, start)
        assert np.array_equal(
            resampled_means(values, ours, n_boot), _numpy_means(values, theirs, n_boot)
        )
        assert ours.bit_generator.state == theirs.bit_generator.state


@njit
def _drawn(state, n, count):
    """``count`` of resample's bounded draws in [0, n) from ``state``."""
    out = np.empty(count, np.uint64)
    hi, lo, inc_hi, inc_lo = state[0], state[1], state[2], state[3]
    has, buffered = state[4] >> np.uint64(32), state[4] & resample.LOW32
    span = np.uint64(n)
    threshold = (resample.LOW32 - (span - resample.ONE)) % span
    for i in range(count):
        hi, lo, has, buffered, out[i] = resample._draw(
            hi, lo, inc_hi, inc_lo, has, buffered, span, threshold
        )
    return out


def test_resample_draws_numpys_bounded_integers_up_to_two_to_the_32():
    # Lemire's method draws again with probability (2^32 mod n) / 2^32: near 2^31 and
    # 2^32 that is often, so these spans check the redraw too.
    for n in (2, 3, 1666, 65537, 2**31 + 12345, 3_000_000_000, 2**32 - 1):
        ours, theirs = rng_for(f"big{n}"), rng_for(f"big{n}")
        drawn = _drawn(resample._state(ours), n, 5000)
        assert np.array_equal(drawn.astype(np.int64), theirs.integers(0, n, 5000))


def test_bootstrap_of_another_generator_takes_numpys_path():
    values = np.arange(50, dtype=float)[:, None]
    ours = np.random.Generator(np.random.MT19937(5))
    theirs = np.random.Generator(np.random.MT19937(5))
    assert np.array_equal(resampled_means(values, ours, 100), _numpy_means(values, theirs, 100))


def test_wilson_is_scipys_to_the_bit():
    for n in [*range(1, 120), 1333, 1666, 100_000]:
        for k in range(0, n + 1, max(1, n // 200)):
            for level in (0.95, 0.9):
                ci = binomtest(k, n).proportion_ci(confidence_level=level, method="wilson")
                assert wilson_interval(k, n, level) == (float(ci.low), float(ci.high))
