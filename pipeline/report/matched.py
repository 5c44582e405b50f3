"""Matched-pairs statistics for success, one pair per seed (both algorithms see the same
flock and start for the same seed).

Per baseline x cell the seeds fall into a 2 x 2 table: a both solved, b only the baseline,
c only proposed, d neither. The difference in success rate (baseline minus proposed) is
(b - c) / n, with Newcombe's hybrid score interval for paired proportions (Newcombe 1998,
Stat. Med. 17:2635, method 10: the two marginal Wilson intervals combined with the
correlation phi of the pairs). McNemar's exact test is the two-sided binomial test of b
successes in b + c discordant pairs at 1/2 (``scipy.stats.binomtest``).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import binom

from pipeline.report.stats import LEVEL, wilson_interval


def newcombe_paired_interval(a: int, b: int, c: int, d: int, level: float = LEVEL) -> tuple:
    """(p1 - p2, lo, hi) for p1 = (a + b)/n (baseline), p2 = (a + c)/n (proposed).

    phi = C / sqrt((a+b)(c+d)(a+c)(b+d)) with C = ad - bc - n/2 when ad - bc > n/2,
    ad - bc when it is negative, else 0 (Newcombe's correction), phi = 0 when a margin
    is empty; then with Wilson intervals (l1, u1), (l2, u2):
    lo = D - sqrt((p1-l1)^2 - 2 phi (p1-l1)(u2-p2) + (u2-p2)^2),
    hi = D + sqrt((p2-l2)^2 - 2 phi (p2-l2)(u1-p1) + (u1-p1)^2)."""
    n = a + b + c + d
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson_interval(a + b, n, level)
    l2, u2 = wilson_interval(a + c, n, level)
    margins = (a + b) * (c + d) * (a + c) * (b + d)
    cross = a * d - b * c
    corrected = cross - n / 2 if cross > n / 2 else min(cross, 0)
    phi = corrected / math.sqrt(margins) if margins > 0 else 0.0
    lo = (p1 - p2) - math.sqrt((p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2)
    hi = (p1 - p2) + math.sqrt((p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2)
    return p1 - p2, lo, hi


def mcnemar_exact_p(b: int, c: int) -> float:
    """McNemar's exact two-sided p-value from the discordant pairs (1 when there are none).

    ``scipy.stats.binomtest(b, b + c, 0.5).pvalue`` step for step: the pmf at b; the
    other tail's first term at most pmf(b) (1 + 1e-7), found by the same binary search
    over the pmf, here read from one vectorised ``binom.pmf`` over 0..n (the same values
    as scipy's one-by-one calls); then the same cdf + sf sum."""
    b, n = int(b), int(b) + int(c)
    if n == 0:
        return 1.0
    if 2 * b == n:
        return 1.0
    pmf = binom.pmf(np.arange(n + 1), n, 0.5)
    d, rerr = pmf[b], 1 + 1e-7
    if b < 0.5 * n:
        ix = _search(-pmf, -d * rerr, int(np.ceil(0.5 * n)), n)
        y = n - ix + int(d * rerr == pmf[ix])
        pval = binom.cdf(b, n, 0.5) + binom.sf(n - y, n, 0.5)
    else:
        ix = _search(pmf, d * rerr, 0, int(np.floor(0.5 * n)))
        pval = binom.cdf(ix, n, 0.5) + binom.sf(b - 1, n, 0.5)
    return min(1.0, pval)


def _search(a: np.ndarray, d: float, lo: int, hi: int) -> int:
    """scipy's ``_binary_search_for_binom_tst`` over the values ``a``: the i in [lo, hi]
    with a[i] <= d < a[i + 1] (a ascending on [lo, hi])."""
    while lo < hi:
        mid = lo + (hi - lo) // 2
        if a[mid] < d:
            lo = mid + 1
        elif a[mid] > d:
            hi = mid - 1
        else:
            return mid
    return lo if a[lo] <= d else lo - 1
