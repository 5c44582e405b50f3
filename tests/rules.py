"""Plug-in target rules that misbehave, for tests/test_custom_rule.py."""

from __future__ import annotations

import numpy as np


def raises(sheep, shepherds, own, goal, params):
    if len(sheep) < 1000:
        raise ZeroDivisionError("no luck")


def wrong_shape(sheep, shepherds, own, goal, params):
    return np.zeros(3)


def not_finite(sheep, shepherds, own, goal, params):
    return np.array([np.nan, 0.0])


def stay_put(sheep, shepherds, own, goal, params):
    return None
