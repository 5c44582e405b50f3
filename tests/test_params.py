"""Params defaults and validation, and the check of a trial's arguments."""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest

from shepherding import ALGORITHMS, PATTERNS, Params, simulate
from shepherding.choices import check_trial
from shepherding.params import EXTENSION_DEFAULTS, KEYED_FIELDS

# the module that defines simulate (looked up from the function, whatever the module is called)
simulate_module = sys.modules[simulate.__module__]

# The paper's Section 4.1 values (and our documented placement/model defaults).
PAPER = {
    "N": 50,
    "sheep_radius": 80.0,
    "c1": 100.0,
    "c2": 0.5,
    "c3": 2.0,
    "c4": 400.0,
    "r": 20.0,
    "goal": (50.0, 50.0),
    "goal_radius": 20.0,
    "r_floor": 3.0,
    "d1": 2.5,
    "d2": 100.0,
    "d3": 1.0,
    "d4": 2.0,
    "r_shepherd": 100.0,
    "alpha": 1.0,
    "theta": 0.05,
    "ots_radius": 25.0,
    "ots_offset": 4.0,
    "alignment_sign": -1,
    "max_steps": 3000,
    "placement_distance": 100.0,
    "placement_spread": 15.0,
    "ring_jitter": 4.5,
}


def test_defaults_are_the_papers():
    # the robustness extensions default to "off": the paper's model, and its identity
    assert Params().as_dict() == PAPER | EXTENSION_DEFAULTS
    assert set(PAPER) | set(EXTENSION_DEFAULTS) == {f.name for f in dataclasses.fields(Params)}
    assert set(KEYED_FIELDS) == set(PAPER)  # a field added later is an extension
    assert Params().identity() == PAPER


def test_params_is_frozen():
    params = Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.c1 = 5.0


def test_replace_changes_a_copy_and_validates():
    params = Params()
    changed = params.replace(c1=7, goal=[1, 2])
    assert changed.c1 == 7.0 and changed.goal == (1.0, 2.0)
    assert params.c1 == 100.0
    with pytest.raises(ValueError, match="N=0"):
        params.replace(N=0)
    with pytest.raises(ValueError, match="r="):
        params.replace(r=-1)


def test_numbers_are_coerced_to_the_field_type():
    assert Params(c1=100) == Params()
    assert hash(Params(c1=100)) == hash(Params())
    assert type(Params(c1=100).c1) is float
    params = Params(N=50.0, max_steps=np.int64(3000), alignment_sign=-1.0, goal=[50, 50])
    assert params == Params()
    assert type(params.N) is int and type(params.max_steps) is int
    assert type(params.alignment_sign) is int
    assert params.goal == (50.0, 50.0) and isinstance(params.goal, tuple)
    assert all(type(v) is float for v in Params(goal=np.array([1, 2])).goal)
    assert type(Params(r=np.float32(20)).r) is float


@pytest.mark.parametrize(
    "changes, text",
    [
        ({"N": 0}, "N=0"),
        ({"N": -3}, "N=-3"),
        ({"N": 2.5}, "N=2.5"),
        ({"N": True}, "N=True"),
        ({"max_steps": 0}, "max_steps=0"),
        ({"r": -1}, "r=-1"),
        ({"r_shepherd": 0}, "r_shepherd=0"),
        ({"sheep_radius": -80}, "sheep_radius=-80"),
        ({"goal_radius": 0}, "goal_radius=0"),
        ({"r_floor": 0}, "r_floor=0"),
        ({"c1": math.nan}, "c1=nan"),
        ({"alpha": math.inf}, "alpha=inf"),
        ({"d2": -math.inf}, "d2=-inf"),
        ({"c2": "abc"}, "c2='abc'"),
        ({"alignment_sign": 0}, "alignment_sign=0"),
        ({"alignment_sign": 2}, "alignment_sign=2"),
        ({"goal": (1, 2, 3)}, "goal=(1, 2, 3)"),
        ({"goal": (1,)}, "goal=(1,)"),
        ({"goal": (1, math.nan)}, "goal=(1, nan)"),
        ({"goal": 5}, "goal=5"),
        ({"c1": -1}, "c1=-1"),
        ({"c4": -0.5}, "c4=-0.5"),
        ({"d1": -2.5}, "d1=-2.5"),
        ({"d3": -1}, "d3=-1"),
        ({"d4": -2}, "d4=-2"),
        ({"theta": -0.05}, "theta=-0.05"),
        ({"ots_radius": -25}, "ots_radius=-25"),
        ({"ring_jitter": -1}, "ring_jitter=-1"),
    ],
)
def test_bad_params_raise_one_line_naming_field_and_value(changes, text):
    with pytest.raises(ValueError) as caught:
        Params(**changes)
    message = str(caught.value)
    assert "\n" not in message
    assert text in message, message
    with pytest.raises(ValueError):  # replace() refuses the same values
        Params().replace(**changes)


def test_zero_is_allowed_where_it_means_off():
    params = Params(c2=0, d4=0, alpha=0, theta=0, ring_jitter=0, placement_spread=0)
    assert params.alpha == 0.0 and params.theta == 0.0
    assert Params(alignment_sign=1).alignment_sign == 1


# --- check_trial -----------------------------------------------------------------------------


def test_check_trial_accepts_every_known_choice():
    for algorithm in ALGORITHMS:
        for pattern in PATTERNS:
            assert check_trial(algorithm=algorithm, pattern=pattern, M=3, seed=0) is None
    check_trial(M=np.int64(2), seed=np.int64(5))
    check_trial()  # nothing given: nothing to check


def one_line_error(**kwargs) -> str:
    with pytest.raises(ValueError) as caught:
        check_trial(**kwargs)
    message = str(caught.value)
    assert "\n" not in message
    return message


def test_check_trial_unknown_algorithm_lists_the_known_ones():
    message = one_line_error(algorithm="fatt")
    assert "algorithm='fatt'" in message
    for name in ALGORITHMS:
        assert name in message


def test_check_trial_unknown_pattern_lists_the_known_ones():
    message = one_line_error(pattern="left")
    assert "pattern='left'" in message
    for name in PATTERNS:
        assert name in message


@pytest.mark.parametrize(
    "kwargs, text, allowed",
    [
        ({"M": 0}, "M=0", ">= 1"),
        ({"M": -2}, "M=-2", ">= 1"),
        ({"M": 1.5}, "M=1.5", ">= 1"),
        ({"M": True}, "M=True", ">= 1"),
        ({"M": "3"}, "M='3'", ">= 1"),
        ({"seed": -1}, "seed=-1", ">= 0"),
        ({"seed": 0.5}, "seed=0.5", ">= 0"),
    ],
)
def test_check_trial_bad_counts(kwargs, text, allowed):
    message = one_line_error(**kwargs)
    assert text in message and allowed in message and "whole number" in message


# --- simulate refuses bad input before doing any work -------------------------------------


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"algorithm": "nope"}, "algorithm='nope'"),
        ({"pattern": "nope"}, "pattern='nope'"),
        ({"M": 0}, "M=0"),
        ({"M": 2.0}, "M=2.0"),
        ({"seed": -1}, "seed=-1"),
        ({"backend": "gpu"}, "backend='gpu'"),
    ],
)
def test_simulate_rejects_bad_input_before_work(monkeypatch, kwargs, text):
    class NoWorkError(Exception):
        pass

    def must_not_run(*args, **kw):
        raise NoWorkError

    # every trial starts by placing the agents; a call to it means work was started
    monkeypatch.setattr(simulate_module, "initial_state", must_not_run)
    arguments = {"algorithm": "proposed", "M": 3, "pattern": "surrounding", "seed": 0}
    with pytest.raises(NoWorkError):  # control: valid arguments do reach the placement
        simulate(**arguments, backend="reference")
    with pytest.raises(ValueError, match=text.replace("(", r"\(")) as caught:
        simulate(**(arguments | {"backend": "reference"} | kwargs))
    assert "\n" not in str(caught.value)
