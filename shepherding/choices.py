"""The placements that exist, and the check of a trial's arguments (algorithms:
:mod:`shepherding.algorithms`)."""

from __future__ import annotations

import numbers

from shepherding.algorithms import lookup
from shepherding.placement import PLACEMENTS, placement

# The paper's three placements (Section 4.1), in the report's order; every pattern a trial
# may use is a row of shepherding.placement.PLACEMENTS.
PATTERNS = tuple(name for name, row in PLACEMENTS.items() if row.paper)


def check_trial(*, algorithm=None, pattern=None, M=None, seed=None, params=None) -> None:
    """Raise a one-line ValueError for an unknown name, M < 1, a negative seed, or (given
    M and params) more failing shepherds than there are. An algorithm is a name of
    :data:`shepherding.ALGORITHMS`, a plug-in ``module:function@version`` or an
    :class:`shepherding.algorithms.Algorithm`."""
    if algorithm is not None:
        lookup(algorithm)
    if pattern is not None:
        placement(pattern)
    if M is not None and not (_whole(M) and M >= 1):
        raise ValueError(f"M={M!r} is not allowed: need a whole number of shepherds >= 1")
    if seed is not None and not (_whole(seed) and seed >= 0):
        raise ValueError(f"seed={seed!r} is not allowed: need a whole number >= 0")
    if M is not None and params is not None:
        check_fault_count(params.fault_count, M)


def check_fault_count(fault_count: int, M: int) -> None:
    """At most the M shepherds there are can fail (k = M: every one)."""
    if fault_count > M:
        raise ValueError(
            f"fault_count={fault_count} is not allowed with M={M}: at most M shepherds can fail"
        )


def _whole(value) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)
