"""Time to success as a censored time: Kaplan-Meier curve, restricted mean and median.

A trial that succeeds at step t is an event at t; a trial that fails is right-censored at
max_steps (it was not done by then). The Kaplan-Meier estimate of S(t) = P(not yet done by
step t) comes from ``scipy.stats.ecdf`` on ``CensoredData``. The restricted mean time to
success RMST = integral_0^tau S(t) dt with tau = max_steps: the mean completion time
when every trial succeeds, and otherwise the mean of min(T, tau), a failure counting as
tau. Because every censoring happens at tau, the Kaplan-Meier area equals exactly that
plain mean of the capped times (:func:`capped_times`), so its interval is a percentile
bootstrap of that mean over trials, taken in the canonical (seed) order.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.stats import CensoredData, ecdf

from pipeline.report.stats import LEVEL


@dataclass(frozen=True)
class SurvivalCurve:
    """S(t) as a right-continuous step function from t = 0 to tau.

    t [k + 2]: 0, the distinct event times below tau, tau; s, lo, hi [k + 2]: S and its
    pointwise 95% interval on [t_i, t_{i+1}) (the last entry repeats the value at tau)."""

    t: np.ndarray
    s: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def capped_times(steps, success, max_steps) -> np.ndarray:
    """min(T, tau) per trial: the steps of a success, max_steps for a failure."""
    steps = np.asarray(steps, dtype=float)
    return np.where(np.asarray(success, dtype=bool), np.minimum(steps, max_steps), max_steps)


def _fit(steps, success, max_steps):
    success = np.asarray(success, dtype=bool)
    steps = np.asarray(steps, dtype=float)
    data = CensoredData(uncensored=steps[success], right=np.full((~success).sum(), max_steps))
    return ecdf(data).sf


def km_curve(steps, success, max_steps: float, level: float = LEVEL) -> SurvivalCurve:
    """The Kaplan-Meier curve of one cell, with the pointwise log-log (Kalbfleisch-Prentice)
    interval from Greenwood's variance, which stays inside [0, 1]."""
    sf = _fit(steps, success, max_steps)
    with warnings.catch_warnings():  # log-log is undefined where S is 0 or 1: no band there
        warnings.filterwarnings("ignore", "The confidence interval is undefined", RuntimeWarning)
        ci = sf.confidence_interval(level, method="log-log")
    inside = sf.quantiles < max_steps
    s = sf.probabilities
    lo = np.where(np.isnan(ci.low.probabilities), s, ci.low.probabilities)
    hi = np.where(np.isnan(ci.high.probabilities), s, ci.high.probabilities)
    first = (1.0, 1.0, 1.0)  # S = 1 before the first event
    values = [np.concatenate([[f], v[inside]]) for f, v in zip(first, (s, lo, hi), strict=True)]
    t = np.concatenate([[0.0], sf.quantiles[inside], [max_steps]])
    return SurvivalCurve(t, *(np.append(v, v[-1]) for v in values))


def rmst_and_median(steps, success, max_steps: float) -> tuple[float, float]:
    """(RMST, median time) of one cell from one Kaplan-Meier fit: the area under the
    curve from 0 to max_steps, and the first step at which S(t) <= 1/2 (NaN when fewer
    than half the trials succeed by max_steps: the median is then not reached)."""
    sf = _fit(steps, success, max_steps)
    inside = sf.quantiles < max_steps
    t = np.concatenate([[0.0], sf.quantiles[inside], [max_steps]])
    s = np.concatenate([[1.0], sf.probabilities[inside]])
    reached = sf.probabilities <= 0.5
    median = float(sf.quantiles[reached][0]) if reached.any() else np.nan
    return float(np.sum(s * np.diff(t))), median


def km_curves(trials) -> dict:
    """{(pattern, algo): SurvivalCurve} for trials of one M at one setting."""
    curves = {}
    for (pattern, algo), cell in trials.groupby(["pattern", "algo"], sort=True):
        (tau,) = cell["max_steps"].unique()
        curves[(pattern, algo)] = km_curve(cell["steps"], cell["success"], float(tau))
    return curves
