"""Initial placements (Section 4.1), common random numbers, determinism, and a reference
trial's bookkeeping (steps, path length, success)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from shepherding import ALGORITHMS, PATTERNS, Params, initial_state, simulate, step
from shepherding.placement import place_shepherds
from shepherding.reference import in_goal
from shepherding.streams import SHEPHERD_STREAM, stream

P = Params()


def binomial_tolerance(p: float, n: int, sigmas: float = 5.0) -> float:
    """``sigmas`` standard deviations of a fraction of n Bernoulli(p) draws."""
    return sigmas * math.sqrt(p * (1 - p) / n)


# --- the flock ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 12345])
def test_sheep_start_inside_the_disc(seed):
    sheep, _ = initial_state("bottom_left", 2, seed, P)
    assert sheep.shape == (50, 2)
    assert np.all(np.linalg.norm(sheep, axis=1) <= 80.0)
    small = Params(N=7, sheep_radius=3.5)
    sheep, _ = initial_state("top_right", 2, seed, small)
    assert sheep.shape == (7, 2) and np.all(np.linalg.norm(sheep, axis=1) <= 3.5)


def test_sheep_are_uniform_by_area():
    n = 20000
    sheep, _ = initial_state("surrounding", 3, 2024, Params(N=n))
    rho = np.linalg.norm(sheep, axis=1)
    # uniform by area: P(|p| <= 80 sqrt(f)) = f; so P(|p| <= 40) = (40/80)^2 = 0.25
    # (uniform in radius would give 0.5)
    for f in (0.1, 0.25, 0.5, 0.75, 0.9):
        fraction = np.mean(rho <= 80 * math.sqrt(f))
        assert abs(fraction - f) < binomial_tolerance(f, n), (f, fraction)
    # angles: each quadrant holds 1/4
    quadrants = [
        (sheep[:, 0] > 0) & (sheep[:, 1] > 0),
        (sheep[:, 0] < 0) & (sheep[:, 1] > 0),
        (sheep[:, 0] < 0) & (sheep[:, 1] < 0),
        (sheep[:, 0] > 0) & (sheep[:, 1] < 0),
    ]
    for quadrant in quadrants:
        assert abs(np.mean(quadrant) - 0.25) < binomial_tolerance(0.25, n)
    # and the disc is filled out to its edge: P(|p| > 79) = 1 - (79/80)^2 = 0.0248
    assert abs(np.mean(rho > 79) - (1 - (79 / 80) ** 2)) < binomial_tolerance(0.0248, n)


# --- the shepherds -------------------------------------------------------------------------


@pytest.mark.parametrize("pattern, sign", [("bottom_left", -1), ("top_right", 1)])
@pytest.mark.parametrize("seed", [0, 3, 99])
def test_clustered_shepherds_near_their_centre(pattern, sign, seed):
    # centre = +-100 (1,1)/sqrt2 = +-(70.7107, 70.7107); every shepherd within 15 of it
    centre = sign * 100 / math.sqrt(2) * np.ones(2)
    _, shepherds = initial_state(pattern, 40, seed, P)
    assert shepherds.shape == (40, 2)
    distance = np.linalg.norm(shepherds - centre, axis=1)
    assert np.all(distance <= 15.0)
    assert distance.max() > 7.5  # spread over the disc, not piled on the centre
    # a different placement geometry moves them accordingly
    params = P.replace(placement_distance=50.0, placement_spread=2.0)
    _, shepherds = initial_state(pattern, 40, seed, params)
    assert np.all(np.linalg.norm(shepherds - sign * 50 / math.sqrt(2) * np.ones(2), axis=1) <= 2)


@pytest.mark.parametrize("M", [1, 2, 3, 5, 10, 30])
@pytest.mark.parametrize("seed", [0, 8])
def test_surrounding_shepherds_evenly_on_the_ring(M, seed):
    _, shepherds = initial_state("surrounding", M, seed, P)
    assert shepherds.shape == (M, 2)
    rho = np.linalg.norm(shepherds, axis=1)
    assert np.all(np.abs(rho - 100.0) <= 4.5)
    # a point within 4.5 of a point on the circle of radius 100 is within asin(4.5/100)
    # of its angle; consecutive differences are 2 pi / M within twice that
    bound = 2 * math.asin(4.5 / 100) + 1e-12
    angle = np.arctan2(shepherds[:, 1], shepherds[:, 0])
    gaps = np.mod(np.diff(angle), 2 * np.pi)
    assert np.all(np.abs(gaps - 2 * np.pi / M) <= bound), gaps


def test_surrounding_without_jitter_is_exactly_on_the_ring():
    _, shepherds = initial_state("surrounding", 6, 4, P.replace(ring_jitter=0))
    np.testing.assert_allclose(np.linalg.norm(shepherds, axis=1), 100.0, rtol=1e-12)
    angle = np.arctan2(shepherds[:, 1], shepherds[:, 0])
    np.testing.assert_allclose(np.mod(np.diff(angle), 2 * np.pi), np.pi / 3, rtol=1e-9)


# --- common random numbers -----------------------------------------------------------------


def test_same_seed_same_flock_for_every_pattern_and_m():
    reference, _ = initial_state("bottom_left", 1, 17, P)
    for pattern in PATTERNS:
        for M in (1, 2, 5, 10):
            sheep, _ = initial_state(pattern, M, 17, P)
            np.testing.assert_array_equal(sheep, reference)


def test_same_seed_same_flock_for_every_algorithm():
    reference, shepherds = initial_state("top_right", 3, 17, P)
    short = P.replace(max_steps=1)
    for algorithm in ALGORITHMS:
        result = simulate(algorithm, 3, "top_right", 17, short, record=True, backend="reference")
        np.testing.assert_array_equal(result.trajectory.sheep[0], reference)
        np.testing.assert_array_equal(result.trajectory.shepherds[0], shepherds)


def test_flock_does_not_depend_on_shepherd_or_gain_params():
    reference, _ = initial_state("surrounding", 4, 5, P)
    other = P.replace(placement_distance=200, placement_spread=1, ring_jitter=0, d1=9, alpha=0)
    np.testing.assert_array_equal(initial_state("surrounding", 4, 5, other)[0], reference)


def test_shepherds_do_not_depend_on_sheep_params():
    for pattern in PATTERNS:
        _, reference = initial_state(pattern, 4, 5, P)
        other = P.replace(N=7, sheep_radius=30, c1=1, c4=2, r=5, goal=(0, 0), alpha=0)
        np.testing.assert_array_equal(initial_state(pattern, 4, 5, other)[1], reference)


def test_different_seeds_differ():
    for pattern in PATTERNS:
        a_sheep, a_shepherds = initial_state(pattern, 4, 1, P)
        b_sheep, b_shepherds = initial_state(pattern, 4, 2, P)
        assert not np.any(np.all(a_sheep == b_sheep, axis=1))
        assert not np.any(np.all(a_shepherds == b_shepherds, axis=1))


def test_flock_and_shepherds_use_different_streams():
    # with the same seed the shepherd draws are not a copy of the sheep draws
    params = P.replace(N=3, sheep_radius=15, placement_distance=0)
    sheep, shepherds = initial_state("bottom_left", 3, 11, params)
    assert not np.allclose(sheep, shepherds)


@pytest.mark.parametrize("seed", [0, 7, 2**40 + 3])
@pytest.mark.parametrize("slot", [0, 1, 2, 3])
def test_a_stream_is_numpys_default_rng_of_its_seed_sequence(seed, slot):
    """The kept seed words give the generator default_rng gives, on a first and a repeated
    call, and each call starts the stream afresh."""
    expected = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(slot,)))
    wanted = expected.random(64)
    first, again = stream(seed, slot), stream(seed, slot)
    assert first.random(64).tobytes() == wanted.tobytes()
    assert again.random(64).tobytes() == wanted.tobytes()


def test_the_kept_flock_cannot_be_changed_through_a_trial():
    """initial_state hands out a copy of the flock it keeps for (seed, N, sheep_radius):
    moving the sheep it returned leaves the next trial's flock as it was."""
    sheep, _ = initial_state("bottom_left", 2, 5, P)
    drawn = sheep.copy()
    sheep += 1000.0
    again, _ = initial_state("top_right", 3, 5, P)
    assert again.tobytes() == drawn.tobytes() and again.flags.writeable
    assert initial_state("bottom_left", 2, 5, P.replace(sheep_radius=40))[0].max() <= 40


def test_the_kept_shepherds_cannot_be_changed_through_a_trial():
    """initial_state hands out a copy of the shepherds it keeps for (pattern, M, seed,
    params): moving them leaves the next trial's start as drawn, and any other key draws
    its own (the same as a fresh stream gives)."""
    _, shepherds = initial_state("surrounding", 4, 7, P)
    drawn = shepherds.copy()
    shepherds += 1000.0
    _, again = initial_state("surrounding", 4, 7, P)
    assert again.tobytes() == drawn.tobytes() and again.flags.writeable
    wider = P.replace(placement_distance=P.placement_distance + 10)
    for pattern, M, seed, params in [
        ("top_right", 4, 7, P),
        ("surrounding", 5, 7, P),
        ("surrounding", 4, 8, P),
        ("surrounding", 4, 7, wider),
    ]:
        fresh = place_shepherds(pattern, M, stream(seed, SHEPHERD_STREAM), params)
        assert initial_state(pattern, M, seed, params)[1].tobytes() == fresh.tobytes()


# --- determinism ---------------------------------------------------------------------------

DUMP = """
import sys
from shepherding import PATTERNS, Params, initial_state
for pattern in PATTERNS:
    for part in initial_state(pattern, 4, 31337, Params()):
        sys.stdout.write(part.tobytes().hex() + "\\n")
"""


def test_initial_state_identical_in_a_fresh_process():
    fresh = subprocess.run(
        [sys.executable, "-c", DUMP], capture_output=True, text=True, check=True, timeout=60
    ).stdout.split()
    here = [
        part.tobytes().hex()
        for pattern in PATTERNS
        for part in initial_state(pattern, 4, 31337, Params())
    ]
    assert fresh == here


def test_reference_simulation_is_repeatable():
    params = P.replace(max_steps=25)
    a = simulate("proposed", 3, "surrounding", 9, params, record=True, backend="reference")
    b = simulate("proposed", 3, "surrounding", 9, params, record=True, backend="reference")
    assert (a.success, a.steps, a.path_length, a.sheep_in_goal) == (
        b.success,
        b.steps,
        b.path_length,
        b.sheep_in_goal,
    )
    np.testing.assert_array_equal(a.trajectory.sheep, b.trajectory.sheep)
    np.testing.assert_array_equal(a.trajectory.shepherds, b.trajectory.shepherds)


# --- a reference trial's bookkeeping -------------------------------------------------------


def test_in_goal_is_the_closed_disc():
    # goal (50,50), radius 20: (70,50) is exactly 20 away (inside), (50,70.000001) is not
    sheep = np.array([[70.0, 50.0], [50.0, 70.000001], [50.0, 50.0], [38.0, 34.0]])
    # |(38,34) - (50,50)| = |(-12,-16)| = 20: on the boundary, inside
    assert in_goal(sheep, P).tolist() == [True, False, True, True]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_reference_trial_bookkeeping(algorithm):
    M, params = 3, P.replace(max_steps=15)
    result = simulate(algorithm, M, "bottom_left", 4, params, record=True, backend="reference")
    sheep, shepherds = result.trajectory.sheep, result.trajectory.shepherds
    assert sheep.shape == (result.steps + 1, 50, 2)
    assert shepherds.shape == (result.steps + 1, M, 2)
    # path length = (1/M) sum_t sum_k |q_k(t+1) - q_k(t)|
    moves = np.linalg.norm(np.diff(shepherds, axis=0), axis=-1)
    assert result.path_length == pytest.approx(moves.sum() / M, rel=1e-12)
    # success iff all sheep are in the closed goal disc at the last step
    inside = np.linalg.norm(sheep[-1] - np.array([50.0, 50.0]), axis=-1) <= 20.0
    assert result.sheep_in_goal == inside.sum()
    assert result.success == inside.all()
    if not result.success:
        assert result.steps == 15
    # the stored trajectory follows the recorded moves: step 1 starts from u(-1) = 0 and
    # step 2 uses step 1's sheep moves as u(t-1) (checked against step(), the
    # specification this loop must follow)
    first, _, _, _ = step(algorithm, sheep[0], shepherds[0], np.zeros((50, 2)), params)
    np.testing.assert_allclose(first, sheep[1], rtol=0, atol=1e-12)  # u(-1) = 0 at t = 0
    prev = sheep[1] - sheep[0]
    new_sheep, new_shepherds, _, _ = step(algorithm, sheep[1], shepherds[1], prev, params)
    np.testing.assert_allclose(new_sheep, sheep[2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(new_shepherds, shepherds[2], rtol=0, atol=1e-12)


def test_reference_trial_stops_at_success():
    # a goal disc of radius 1000 at (50,50) holds every sheep after the first step
    params = P.replace(goal_radius=1000, max_steps=50)
    result = simulate("fat", 2, "surrounding", 6, params, record=True, backend="reference")
    assert result.success and result.steps == 1 and result.sheep_in_goal == 50
    assert len(result.trajectory.sheep) == 2
    moves = np.linalg.norm(result.trajectory.shepherds[1] - result.trajectory.shepherds[0], axis=1)
    assert result.path_length == pytest.approx(moves.sum() / 2, rel=1e-12)


def test_reference_trial_without_record_has_no_trajectory():
    params = P.replace(max_steps=5)
    result = simulate("ots", 2, "top_right", 1, params, backend="reference")
    assert result.trajectory is None and result.steps == 5 and not result.success


def test_an_unknown_pattern_raises_instead_of_meaning_top_right():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="pattern='top_left' is not known: use one of"):
        place_shepherds("top_left", 3, rng, Params())
