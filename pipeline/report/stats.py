"""Interval estimates used by the report: Wilson for rates, percentile bootstrap for means.

The bootstrap is a plain vectorised percentile bootstrap of the mean (Efron & Tibshirani
1993, ch. 13): resample the n values with replacement ``n_boot`` times, take the 2.5 % and
97.5 % quantiles of the resampled means (:mod:`pipeline.report.resample` computes them
without building the resample, to the bit). Its generator is seeded from a text key naming
the cell, so a cell's interval is reproducible to the digit and does not depend on which
other cells are in the report.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from scipy.special import ndtri

from pipeline.report.resample import resampled_means

BASE_SEED = 20240601
N_BOOT = 4000
LEVEL = 0.95
THREADS = os.cpu_count() or 1


def wilson_interval(k: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """The Wilson score interval for k successes in n trials (n >= 1), no continuity
    correction: (p + z^2/2n -/+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n).

    The same operations in the same order as ``scipy.stats.binomtest(k, n)
    .proportion_ci(level, method="wilson")`` (Newcombe 1998's form), so the same bits,
    without the p-value that binomtest computes first."""
    k, n = int(k), int(n)
    if n < 1:
        raise ValueError(f"n={n} is not allowed: need at least one trial")
    if not 0 <= k <= n:
        raise ValueError(f"k={k} is not allowed: need 0 <= k <= n={n}")
    p, z = k / n, ndtri(0.5 + 0.5 * level)
    denom = 2 * (n + z**2)
    center = (2 * n * p + z**2) / denom
    delta = z / denom * math.sqrt(4 * n * p * (1 - p) + z**2)
    return (0.0 if k == 0 else float(center - delta)), (1.0 if k == n else float(center + delta))


def rng_for(key: str) -> np.random.Generator:
    """A generator seeded from BASE_SEED and a stable hash of ``key`` (not Python's hash)."""
    digest = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")
    return np.random.default_rng(np.random.SeedSequence([BASE_SEED, digest]))


def bootstrap_mean_ci(
    values: np.ndarray, rng: np.random.Generator, n_boot: int = N_BOOT, level: float = LEVEL
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile-bootstrap interval of the mean of each column of ``values`` [n, k].

    All columns share the same resampled rows (one resample of trials, several measures).
    Returns (lo [k], hi [k]). With n < 2 there is nothing to resample: NaN (no interval,
    rather than a zero-width one that would claim certainty). With n >= 2 identical
    values the interval is lo = hi = the mean, which is what the data say.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    n, k = values.shape
    if n < 2:
        return np.full(k, np.nan), np.full(k, np.nan)
    means = resampled_means(values, rng, n_boot)  # [n_boot, k]
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(means, [tail, 100 - tail], axis=0)
    return lo, hi


@contextlib.contextmanager
def bootstraps():
    """``interval(values, key)``: a future of ``bootstrap_mean_ci(values, rng_for(key))``,
    run on THREADS threads while the caller goes on (the resampling loop releases the
    GIL; each interval has its own generator, so the threads change no value)."""
    with ThreadPoolExecutor(THREADS) as pool:
        try:
            yield lambda values, key: pool.submit(_bootstrap, values, key)
        except BaseException:  # interrupted, say: the queued intervals are not computed
            pool.shutdown(cancel_futures=True)
            raise


def _bootstrap(values, key: str) -> tuple[np.ndarray, np.ndarray]:
    return bootstrap_mean_ci(values, rng_for(key))
