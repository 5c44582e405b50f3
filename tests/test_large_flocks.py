"""Large flocks: the neighbour grid and FAT-OCC's counted occlusion test against the
NumPy reference, bit for bit (``assert_array_equal``, no tolerance).

The grid is used from GRID_MIN_N sheep on; these cases cover N = 500 and 2,000 spread
over the start disc, packed into the goal (every pair within r) and scattered so far
apart that the grid must coarsen its cells, plus FAT-OCC's sets on bearings built to
sit on and near the threshold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shepherding import ALGORITHMS, Params, initial_state, step
from shepherding.kernel import (
    _bucket_by_distance,
    _sort_by_distance,
    occlusion_visible,
    pack_model,
    rule_codes,
    scratch,
    sheep_shepherd_distances,
    shepherd_moves,
    shepherd_work,
    simulate_fast,
    step_fast_py,
)
from shepherding.kernel_bearing import reference_gap
from shepherding.kernel_grid import (
    GRID_MIN_N,
    NEAR_BLOCK,
    build_grid,
    grid_work,
    later_partners,
)
from shepherding.shepherds import visible_under_occlusion
from shepherding.simulation import _simulate_reference

PARAMS = Params()
GOAL = np.asarray(PARAMS.goal)


def _disc(rng, n, radius, centre=(0.0, 0.0)):
    rho = radius * np.sqrt(rng.random(n))
    angle = 2 * np.pi * rng.random(n)
    return np.column_stack((rho * np.cos(angle), rho * np.sin(angle))) + np.asarray(centre)


def _flock(kind: str, N: int, rng) -> np.ndarray:
    """spread: the start disc; packed: inside the goal disc; scattered: over 20,000 units
    (more cells than the grid allows, so it coarsens); clumps: tight groups far apart."""
    if kind == "spread":
        return _disc(rng, N, 80.0)
    if kind == "packed":
        return _disc(rng, N, PARAMS.goal_radius, centre=GOAL)
    if kind == "scattered":
        return _disc(rng, N, 20_000.0)
    centres = _disc(rng, 8, 300.0)
    return centres[rng.integers(0, 8, N)] + _disc(rng, N, 6.0)


def _sheep_by_place(grid, N):
    """The sheep at each place in cell order: the grid's places must be a permutation."""
    place = grid[0][5]
    assert sorted(place.tolist()) == list(range(N))
    return np.argsort(place)


def _listed_sheep(grid, sheep, by_place, i):
    """The sheep (indices) the grid lists as sheep i's candidates j > i. The lists hold
    each sheep's place in cell order, with its position beside it."""
    first, stop = later_partners(i, grid)
    listed = by_place[grid[0][3][first:stop]]
    np.testing.assert_array_equal(grid[0][6][:, first:stop].T, sheep[listed])
    return listed


KINDS = ("spread", "packed", "scattered", "clumps")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("N", [GRID_MIN_N, 500, 2000])
def test_grid_lists_every_neighbour_in_increasing_index(kind, N):
    rng = np.random.default_rng(N)
    sheep = _flock(kind, N, rng)
    grid = grid_work(N)
    build_grid(sheep, PARAMS.r, grid)
    distance = np.linalg.norm(sheep[None, :, :] - sheep[:, None, :], axis=-1)
    by_place = _sheep_by_place(grid, N)
    for i in range(N):
        candidates = _listed_sheep(grid, sheep, by_place, i)
        assert np.all(np.diff(candidates) > 0) and (len(candidates) == 0 or candidates[0] > i)
        near = np.flatnonzero(distance[i] < PARAMS.r * 1.001)
        assert set(near[near > i]) <= set(candidates.tolist()), i


@pytest.mark.parametrize("far", [np.inf, np.nan, 1e300])
def test_a_sheep_far_away_or_not_finite_hides_no_neighbour(far):
    """1e300 away: the cells coarsen (their count is capped, in floats, without an
    integer overflow); not finite: one cell, every j > i a candidate."""
    sheep = _disc(np.random.default_rng(1), 300, 80.0)
    sheep[7] = (far, 0.0)
    grid = grid_work(300)
    build_grid(sheep, PARAMS.r, grid)
    with np.errstate(invalid="ignore", over="ignore"):
        distance = np.linalg.norm(sheep[None, :, :] - sheep[:, None, :], axis=-1)
    by_place = _sheep_by_place(grid, 300)
    for i in range(300):
        candidates = _listed_sheep(grid, sheep, by_place, i)
        if not np.isfinite(far):
            np.testing.assert_array_equal(candidates, np.arange(i + 1, 300))
        near = np.flatnonzero(distance[i] < PARAMS.r)
        assert np.all(np.diff(candidates) > 0)
        assert set(near[near > i]) <= set(candidates.tolist()), i


def _state(kind: str, N: int, M: int, seed: int):
    rng = np.random.default_rng(seed)
    sheep = _flock(kind, N, rng)
    shepherds = _disc(rng, M, 30.0, centre=sheep.mean(axis=0) + (-60.0, -50.0))
    return sheep, shepherds, rng.normal(size=(N, 2))


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_one_step_at_n_500_is_bit_identical(algorithm, kind):
    sheep, shepherds, prev = _state(kind, 500, 10, 5)
    expected = step(algorithm, sheep, shepherds, prev, PARAMS)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, PARAMS)
    for a, e in zip(actual, expected, strict=True):
        np.testing.assert_array_equal(a, e)


@pytest.mark.parametrize("kind", KINDS)
def test_one_step_just_below_the_grid_is_bit_identical(kind):
    """Every sheep in one list; packed, more near pairs than NEAR_BLOCK, so their terms
    are taken in several runs of sheep."""
    N = GRID_MIN_N - 1
    sheep, shepherds, prev = _state(kind, N, 10, 7)
    if kind == "packed":
        distance = np.linalg.norm(sheep[None, :, :] - sheep[:, None, :], axis=-1)
        assert np.count_nonzero(np.triu(distance < PARAMS.r, 1)) > 3 * NEAR_BLOCK
    expected = step("proposed", sheep, shepherds, prev, PARAMS)
    actual = step_fast_py("proposed", sheep, shepherds, prev, PARAMS)
    for a, e in zip(actual, expected, strict=True):
        np.testing.assert_array_equal(a, e)


@pytest.mark.parametrize("algorithm, kind", [("proposed", "packed"), ("fat_occ", "spread")])
def test_one_step_at_n_2000_is_bit_identical(algorithm, kind):
    sheep, shepherds, prev = _state(kind, 2000, 10, 6)
    expected = step(algorithm, sheep, shepherds, prev, PARAMS)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, PARAMS)
    for a, e in zip(actual, expected, strict=True):
        np.testing.assert_array_equal(a, e)


def _both(algorithm, sheep, shepherds, params):
    ref = _simulate_reference(algorithm, sheep, shepherds, params, True, (), None)
    fast = simulate_fast(algorithm, sheep, shepherds, params, record=True)
    return ref, fast


def _assert_same_trial(ref, fast):
    assert (fast.success, fast.steps, fast.sheep_in_goal) == (
        ref.success,
        ref.steps,
        ref.sheep_in_goal,
    )
    assert fast.path_length == ref.path_length
    np.testing.assert_array_equal(fast.trajectory.sheep, ref.trajectory.sheep)
    np.testing.assert_array_equal(fast.trajectory.shepherds, ref.trajectory.shepherds)


@pytest.mark.parametrize("algorithm", ["proposed", "fat_occ"])
def test_the_first_15_steps_of_an_n_500_trial_are_bit_identical(algorithm):
    params = Params(N=500, max_steps=15)
    sheep, shepherds = initial_state("bottom_left", 10, 0, params)
    _assert_same_trial(*_both(algorithm, sheep, shepherds, params))


@pytest.mark.parametrize("N, max_steps", [(500, 3000), (2000, 2)])
def test_a_flock_packed_at_the_goal_is_bit_identical(N, max_steps):
    """Whole at N = 500 (it ends when every sheep is in), the first steps at 2,000."""
    rng = np.random.default_rng(N)
    sheep = _disc(rng, N, PARAMS.goal_radius + 4.0, centre=GOAL)
    shepherds = _disc(rng, 5, 10.0, centre=GOAL - 40.0)
    params = Params(N=N, max_steps=max_steps)
    ref, fast = _both("proposed", sheep, shepherds, params)
    _assert_same_trial(ref, fast)
    if N == 500:
        assert ref.success and ref.steps < 100  # a whole trial, and an affordable one


def _occlusion_kernel(offsets, theta, start=None):
    """The kernel's N'_k,occ for a shepherd at the origin seeing sheep at ``offsets``
    (``start``: the permutation a last step would have left, default the identity)."""
    N = len(offsets)
    work = shepherd_work(N)
    if start is not None:
        work[-1][0] = start
    distance = np.linalg.norm(offsets, axis=-1)
    seen = np.flatnonzero((distance > 0) & (distance < PARAMS.r_shepherd))
    occlusion_visible(offsets, 0.0, 0.0, distance, len(seen), theta, work, 0)
    kept = np.zeros(N, bool)
    kept[seen] = work[6][seen]
    return kept, (distance > 0) & (distance < PARAMS.r_shepherd)


def _pairwise_rule(offsets, seen, theta):
    """The kernel's rule before the counted test, in Python: nearest first (stable), each
    against every kept one, dot < cos(theta) outside a 1e-9 band, the reference's atan2
    form inside it and for theta >= pi."""
    distance = np.linalg.norm(offsets, axis=-1)
    unit = offsets / np.where(distance > 0, distance, 1.0)[:, None]
    kept = np.zeros(len(offsets), bool)
    for j in np.flatnonzero(seen)[np.argsort(distance[seen], kind="stable")]:
        visible = True
        for ell in np.flatnonzero(kept):
            dot = unit[j, 0] * unit[ell, 0] + unit[j, 1] * unit[ell, 1]
            if theta < math.pi and dot < math.cos(theta) - 1e-9:
                continue
            if theta < math.pi and dot > math.cos(theta) + 1e-9:
                visible = False
                break
            if not reference_gap.py_func(*offsets[j], *offsets[ell]) > theta:
                visible = False
                break
        kept[j] = visible
    return kept


@pytest.mark.parametrize("theta", [0.0, 0.05, 0.3, np.pi - 1e-12, 4.0])
def test_occlusion_sets_equal_the_reference(theta):
    """Random sets and sets with tied bearings and distances: the reference's sets."""
    rng = np.random.default_rng(7)
    for trial in range(30):
        n = int(rng.integers(1, 200))
        offsets = _disc(rng, n, 60.0, centre=(30.0, 0.0))
        if trial % 3 == 1:  # repeated bearings and distances (ties)
            offsets = np.repeat(offsets[: n // 3 + 1], 3, axis=0)[:n]
            offsets = offsets * rng.choice([1.0, 2.0], (n, 1))
        kept, seen = _occlusion_kernel(offsets, theta)
        np.testing.assert_array_equal(kept, visible_under_occlusion(offsets, seen, theta))


@pytest.mark.parametrize("theta", [0.0, 0.05, 0.3, 4.0])
def test_occlusion_on_the_threshold_follows_the_pairwise_rule(theta):
    """Bearings exactly theta apart and a hair either side, where the reference's
    NumPy atan2 and the kernel's libm atan2 may round apart (the documented FAT-OCC
    exception, in main's kernel too): the counted test decides exactly as the pairwise
    one it replaced."""
    rng = np.random.default_rng(8)
    for _ in range(20):
        n = int(rng.integers(1, 150))
        angles = theta * np.arange(n) + rng.choice([-1e-13, 0.0, 1e-13], n)
        radius = 40 * (1 + rng.random(n))
        offsets = radius[:, None] * np.column_stack((np.cos(angles), np.sin(angles)))
        kept, seen = _occlusion_kernel(offsets, theta)
        np.testing.assert_array_equal(kept, _pairwise_rule(offsets, seen, theta))


def test_sort_by_distance_is_numpy_stable_argsort_from_any_start():
    """The kernel's FAT-OCC visiting order starts from the last step's: whatever the
    permutation it starts from, it must end as NumPy's stable argsort, ties (equal
    distances) in increasing index, zeros first, inf and NaN (counted as inf: never
    in N'_k) last."""
    rng = np.random.default_rng(11)
    for trial in range(40):
        n = int(rng.integers(1, 120))
        distance = rng.choice([0.0, 1.0, 2.5, 7.0], n) if trial % 2 else 100 * rng.random(n)
        distance[rng.random(n) < 0.05] = np.nan
        distance[rng.random(n) < 0.05] = np.inf
        order = rng.permutation(n)
        _sort_by_distance(order, distance, np.empty(n), *np.empty((2, n), np.int64))
        key = np.where(np.isnan(distance), np.inf, distance)
        np.testing.assert_array_equal(order, np.argsort(key, kind="stable"))


def test_distance_buckets_leave_only_ties_within_a_bucket_to_sort():
    """From a shuffled order, the counting sort by distance bucket leaves the sheep in
    order but for pairs sharing a bucket (about n / 4 inversions for uniform distances,
    against n^2 / 4 before); the sheep at inf or NaN come last, in index order."""
    rng = np.random.default_rng(12)
    n = 2000
    distance = 100 * rng.random(n)
    distance[[7, 3]] = np.inf, np.nan
    order, buckets, spare = rng.permutation(n), *np.empty((2, n), np.int64)
    _bucket_by_distance(order, distance, np.empty(n), buckets, spare)
    np.testing.assert_array_equal(np.sort(order), np.arange(n))
    tail = list(order[-3:])  # the last bucket: the farthest finite sheep, 3 and 7
    assert tail.index(3) < tail.index(7) and np.argmax(np.nan_to_num(distance, posinf=0)) in tail
    finite = distance[order[np.isfinite(distance[order])]]
    inversions = int((finite[:, None] > finite[None, :])[np.triu_indices(n - 2, 1)].sum())
    assert inversions < n / 2


def test_sort_by_distance_of_a_flock_in_one_bucket_is_numpy_stable_argsort():
    """A far sheep puts the rest of the flock in the first distance bucket, nearest last
    by index: the bucket pass leaves all their order to do, and the heapsort does it."""
    for n in (20, 200, 2000):
        distance = np.linspace(50.0, 10.0, n)
        distance[n // 2] = 1e300
        for order in (np.arange(n), np.arange(n)[::-1].copy()):
            _sort_by_distance(order, distance, np.empty(n), *np.empty((2, n), np.int64))
            np.testing.assert_array_equal(order, np.argsort(distance, kind="stable"))


@pytest.mark.parametrize("theta", [0.0, 0.05, 0.3])
def test_occlusion_sets_do_not_depend_on_the_order_left_by_the_last_step(theta):
    """The permutation the kernel keeps between steps is only a starting point."""
    rng = np.random.default_rng(12)
    for trial in range(20):
        n = int(rng.integers(1, 150))
        offsets = _disc(rng, n, 60.0, centre=(30.0, 0.0))
        if trial % 2:  # tied distances and bearings
            offsets = np.repeat(offsets[: n // 3 + 1], 3, axis=0)[:n]
        kept, seen = _occlusion_kernel(offsets, theta, start=rng.permutation(n))
        np.testing.assert_array_equal(kept, visible_under_occlusion(offsets, seen, theta))


def moves_with_and_without_table(algorithm, sheep, shepherds, moving):
    """(table, moves, moves): the sheep-shepherd distance table and the shepherds' moves
    read from it under exact sensing, and computed from each shepherd's own distances of
    its view under zero noise (which sees every position as it is; the moves' buffers
    start as NaN)."""
    N, M = len(sheep), len(shepherds)
    rule, model = rule_codes(algorithm), pack_model(PARAMS)
    present = np.ones(M, np.bool_)
    table = np.empty((M, N))
    sheep_shepherd_distances(sheep, shepherds, table)
    moves = []
    for noise in (np.empty((0, 0, 2)), np.zeros((M, N + M, 2))):
        move, work = np.full((M, 2), np.nan), scratch(N, M)
        shepherd_moves(
            rule,
            sheep,
            shepherds,
            present,
            moving,
            noise,
            model,
            move,
            work.shepherds,
            work.views,
            table,
        )
        moves.append(move)
    return table, moves[0], moves[1]


@pytest.mark.parametrize("algorithm", ["proposed", "fat_occ", "ots"])
def test_shepherds_with_and_without_the_shared_distance_table_agree(algorithm):
    """Under exact sensing the shepherds read the sheep-shepherd distances the sheep's
    M_i computed; seeing through zero noise they compute their own: the same moves, bit
    for bit."""
    rng = np.random.default_rng(13)
    N, M = 300, 6
    sheep, shepherds = _disc(rng, N, 80.0), _disc(rng, M, 110.0)
    table, with_table, own = moves_with_and_without_table(
        algorithm, sheep, shepherds, np.ones(M, np.bool_)
    )
    np.testing.assert_array_equal(with_table, own)
    np.testing.assert_array_equal(table, np.linalg.norm(sheep[None] - shepherds[:, None], axis=-1))
