"""The paper's operators and force terms (Sections 2-4), each checked against hand arithmetic.

Every expected value below is worked out in the test (the arithmetic is in the comments);
none is produced by calling the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shepherding import Params, step
from shepherding.operators import masked_mean, neighbours, phi, psi
from shepherding.sheep import alignment, cohesion, repulsion, separation, sheep_moves
from shepherding.shepherds import (
    away_from_goal,
    chase,
    keep_distance,
    nearer_target,
    ots_target,
    shepherd_moves,
    spread_out,
    visible_under_occlusion,
)

P = Params()
FAR = np.array([[1000.0, 1000.0]])  # a shepherd no sheep can see (r = 20, r' = 100)
R2 = 1 / math.sqrt(2)


def arr(*rows) -> np.ndarray:
    return np.array(rows, dtype=float)


def close(actual, expected, tol=1e-12) -> None:
    np.testing.assert_allclose(actual, expected, rtol=tol, atol=tol)


# --- operators -------------------------------------------------------------------------


def test_phi_normalises_and_maps_zero_to_zero():
    # (3,4)/5 = (0.6, 0.8); (-2,0)/2 = (-1, 0); phi(0) = 0 by the paper's extension
    close(phi(arr((3, 4), (-2, 0), (0, 0))), arr((0.6, 0.8), (-1, 0), (0, 0)))
    assert not np.isnan(phi(arr((0, 0)))).any()


def test_phi_works_over_the_last_axis_of_a_stack():
    x = np.array([[[3.0, 4.0], [0.0, 0.0]], [[0.0, -7.0], [5.0, 12.0]]])
    # (5,12)/13 = (5/13, 12/13)
    expected = np.array([[[0.6, 0.8], [0.0, 0.0]], [[0.0, -1.0], [5 / 13, 12 / 13]]])
    close(phi(x), expected)


@pytest.mark.parametrize(
    "x, expected",
    [
        # |x| = 4 >= 3: x/|x|^3 = (4,0)/64 = (0.0625, 0)
        ((4.0, 0.0), (0.0625, 0.0)),
        # |x| = 5 >= 3: (3,4)/125 = (0.024, 0.032)
        ((3.0, 4.0), (0.024, 0.032)),
        # |x| = 3 = r_floor exactly: (0,3)/27 = (0, 1/9) (the other branch, 3/(3*9), agrees)
        ((0.0, 3.0), (0.0, 1 / 9)),
        # 0 < |x| = 1 < 3: x/(|x| r_floor^2) = (1,0)/(1*9) = (1/9, 0) (unmodified psi would be 1)
        ((1.0, 0.0), (1 / 9, 0.0)),
        # 0 < |x| = 1 < 3: (0.6,0.8)/9
        ((0.6, 0.8), (0.6 / 9, 0.8 / 9)),
        # 0 < |x| = 2 < 3: (0,-2)/(2*9) = (0, -1/9)
        ((0.0, -2.0), (0.0, -1 / 9)),
        # psi(0) = 0
        ((0.0, 0.0), (0.0, 0.0)),
    ],
)
def test_psi_branches_around_r_floor(x, expected):
    close(psi(np.array(x), 3.0), np.array(expected))


def test_psi_just_either_side_of_r_floor():
    # |x| = 3.001 >= 3: 1/3.001^2 ; |x| = 2.999 < 3: 2.999/(2.999*9) = 1/9
    close(psi(arr((3.001, 0)), 3.0), arr((1 / 3.001**2, 0)))
    close(psi(arr((2.999, 0)), 3.0), arr((1 / 9, 0)))


def test_psi_uses_the_given_floor():
    # r_floor = 5, |x| = 4 < 5: (4,0)/(4*25) = (0.04, 0); with r_floor = 3 it is (4,0)/64
    close(psi(arr((4, 0)), 5.0), arr((0.04, 0)))


def test_neighbours_are_strict_at_both_ends():
    d = np.array([0.0, 1e-9, 19.999, 20.0, 25.0])
    assert neighbours(d, 20.0).tolist() == [False, True, True, False, False]


def test_masked_mean_averages_only_masked_rows_and_gives_zero_for_empty_sets():
    vectors = np.array([[[1.0, 2.0], [3.0, 6.0], [100.0, 100.0]], [[9.0, 9.0]] * 3])
    mask = np.array([[True, True, False], [False, False, False]])
    # row 0: ((1,2)+(3,6))/2 = (2, 4); row 1: no members -> zero vector
    close(masked_mean(vectors, mask), arr((2, 4), (0, 0)))


# --- sheep terms (Eq. 1) -----------------------------------------------------------------


def test_separation():
    offsets = np.array([[[4.0, 0.0], [0.0, 1.0], [50.0, 50.0]]])
    seen = np.array([[True, True, False]])
    # psi(4,0) = (0.0625, 0); psi(0,1) = (0,1)/9; -mean = -((0.0625, 1/9))/2
    close(separation(offsets, seen, 3.0), arr((-0.03125, -1 / 18)))


@pytest.mark.parametrize("sign", [-1, 1])
def test_alignment_with_either_sign(sign):
    prev = arr((3, 4), (0, -2), (5, 0))
    seen = np.array([[False, True, True], [False, False, False], [True, False, False]])
    # sheep 0 sees 1, 2: mean(phi(0,-2), phi(5,0)) = ((0,-1)+(1,0))/2 = (0.5, -0.5)
    # sheep 1 sees nobody: 0; sheep 2 sees 0: phi(3,4) = (0.6, 0.8)
    expected = sign * arr((0.5, -0.5), (0, 0), (0.6, 0.8))
    close(alignment(prev, seen, sign), expected)


def test_cohesion():
    offsets = np.array([[[3.0, 4.0], [0.0, -2.0]], [[1.0, 1.0], [1.0, 1.0]]])
    seen = np.array([[True, True], [False, False]])
    # ((0.6,0.8) + (0,-1))/2 = (0.3, -0.1); empty set -> 0
    close(cohesion(offsets, seen), arr((0.3, -0.1), (0, 0)))


def test_repulsion():
    offsets = np.array([[[4.0, 3.0], [0.0, -1.0]]])
    seen = np.array([[True, True]])
    # psi(4,3) = (4,3)/125 = (0.032, 0.024); psi(0,-1) = (0,-1)/9
    # -mean = -(0.032, 0.024 - 1/9)/2 = (-0.016, -0.012 + 1/18)
    close(repulsion(offsets, seen, 3.0), arr((-0.016, -0.012 + 1 / 18)))


def test_sheep_moves_three_sheep_one_shepherd():
    sheep = arr((0, 0), (4, 0), (30, 0))
    shepherd = arr((4, 3))
    prev = arr((0, 2), (3, 4), (-5, 0))
    # sheep 0: N = {1} (|(4,0)| = 4), M = {0} (|(4,3)| = 5); sheep 2 is 30 / 26 away.
    #   u1 = -psi(4,0) = (-0.0625, 0)       u2 = -phi(3,4) = (-0.6, -0.8)
    #   u3 = phi(4,0) = (1, 0)              u4 = -psi(4,3) = (-0.032, -0.024)
    #   u = 100 u1 + 0.5 u2 + 2 u3 + 400 u4 = (-6.25 - 0.3 + 2 - 12.8, -0.4 - 9.6)
    # sheep 1: N = {0}, M = {0} (offset (0,3), |.| = 3 = r_floor -> psi = (0, 1/9))
    #   u1 = (0.0625, 0)  u2 = -phi(0,2) = (0,-1)  u3 = (-1, 0)  u4 = (0, -1/9)
    #   u = (6.25 - 2, -0.5 - 400/9)
    # sheep 2: sees nobody (shepherd at |(-26,3)| > 20) -> 0
    expected = arr((-17.35, -10.0), (4.25, -0.5 - 400 / 9), (0, 0))
    close(sheep_moves(sheep, shepherd, prev, P), expected)


def test_sheep_moves_two_sheep_two_shepherds_positive_alignment():
    sheep = arr((0, 0), (0, 10))
    # shepherd 0 is 5 from both sheep; shepherd 1 is exactly r = 20 from sheep 0 (not seen)
    # and |(-20,-10)| = 22.4 from sheep 1
    shepherds = arr((0, 5), (-20, 0))
    prev = arr((0, 0), (-7, 0))
    params = P.replace(alignment_sign=1)
    # sheep 0: offset to 1 (0,10): psi = (0, 0.01); u1 = (0, -0.01); u2 = +phi(-7,0) = (-1,0)
    #   u3 = (0, 1); u4 = -psi(0,5) = -(0, 5/125) = (0, -0.04)
    #   u = (0,-1) + (-0.5,0) + (0,2) + (0,-16) = (-0.5, -15)
    # sheep 1: u1 = (0, 0.01); u2 = +phi(0) = 0; u3 = (0,-1); u4 = -psi(0,-5) = (0, 0.04)
    #   u = (0,1) + 0 + (0,-2) + (0,16) = (0, 15)
    close(sheep_moves(sheep, shepherds, prev, params), arr((-0.5, -15), (0, 15)))


def test_sheep_neighbourhood_is_strict_at_r():
    prev = np.zeros((2, 2))
    # exactly 20 apart: not neighbours, no shepherd in range -> no movement at all
    close(sheep_moves(arr((0, 0), (20, 0)), FAR, prev, P), np.zeros((2, 2)))
    # also along a diagonal: |(12,16)| = 20 exactly
    close(sheep_moves(arr((0, 0), (12, 16)), FAR, prev, P), np.zeros((2, 2)))
    # 19.999 apart: neighbours; u1 = -(1/19.999^2, 0), u2 = 0 (zero headings), u3 = (1, 0)
    # sheep 0: u = 100 u1 + 2 u3 = (-100/19.999^2 + 2, 0); sheep 1 is its mirror image
    u0 = -100 / 19.999**2 + 2
    close(sheep_moves(arr((0, 0), (19.999, 0)), FAR, prev, P), arr((u0, 0), (-u0, 0)))


def test_coincident_sheep_are_not_neighbours():
    # distance 0 is excluded: if it counted, alignment would give 0.5 * -phi(1,0) = (-0.5, 0)
    prev = arr((1, 0), (0, 1))
    close(sheep_moves(arr((0, 0), (0, 0)), FAR, prev, P), np.zeros((2, 2)))


def test_sheep_sees_shepherds_strictly_within_r():
    prev = np.zeros((1, 2))
    # |(12,16)| = 20 = r: not seen -> no movement
    close(sheep_moves(arr((0, 0)), arr((12, 16)), prev, P), arr((0, 0)))
    # at 50 (inside r' = 100 but outside r = 20): the sheep does not react
    close(sheep_moves(arr((0, 0)), arr((0, 50)), prev, P), arr((0, 0)))
    # at 19.999: u4 = -psi(0, 19.999) = (0, -1/19.999^2); u = 400 u4
    close(sheep_moves(arr((0, 0)), arr((0, 19.999)), prev, P), arr((0, -400 / 19.999**2)))


# --- shepherd target (Eq. 3) ---------------------------------------------------------------


def test_target_alpha_zero_and_one_choose_different_sheep():
    goal = np.array([0.0, 0.0])
    shepherd = arr((10, 0))
    sheep = arr((20, 0), (0, 15), (-30, 0))
    seen = np.ones((1, 3), bool)
    # |p - g|:           20, 15, 30
    # |p - q|:           10, sqrt(325) = 18.03, 40
    # alpha = 1 scores:  10, -3.03, -10   -> sheep 0
    # alpha = 0 scores:  20, 15, 30       -> sheep 2
    targets, has = nearer_target(sheep, shepherd, seen, 1.0, goal)
    close(targets, arr((20, 0)))
    assert has.tolist() == [True]
    targets, _ = nearer_target(sheep, shepherd, seen, 0.0, goal)
    close(targets, arr((-30, 0)))


def test_target_tie_goes_to_lowest_index():
    goal = np.array([0.0, 0.0])
    shepherd = arr((10, 0))
    seen = np.ones((1, 3), bool)
    # (0,-10) and (0,10): |p-g| = 10, |p-q| = sqrt(200) each -> equal scores 10 - 14.14;
    # (1,0): 1 - 9 = -8 is larger, so make it unseen to leave the tie on top
    seen[0, 2] = False
    targets, _ = nearer_target(arr((0, -10), (0, 10), (1, 0)), shepherd, seen, 1.0, goal)
    close(targets, arr((0, -10)))
    targets, _ = nearer_target(arr((0, 10), (0, -10), (1, 0)), shepherd, seen, 1.0, goal)
    close(targets, arr((0, 10)))


def test_target_is_chosen_only_among_seen_sheep():
    goal = np.array([0.0, 0.0])
    # alpha = 0: sheep 1 is farther from the goal (40 > 5) but unseen
    targets, has = nearer_target(
        arr((5, 0), (40, 0)),
        arr((0, 0), (0, 0)),
        np.array([[True, False], [False, False]]),
        0.0,
        goal,
    )
    close(targets[0], [5, 0])
    assert has.tolist() == [True, False]


def test_shepherd_moves_proposed_vs_fat_choose_different_targets():
    params = P.replace(goal=(0, 0))
    shepherd = arr((10, 0))
    sheep = arr((20, 0), (0, 15), (-30, 0))
    # all three within r' = 100 of the shepherd (10, 18.03, 40); only v1 differs.
    # proposed targets (20,0): v1 = phi(10,0) = (1,0); fat targets (-30,0): v1 = phi(-40,0) = (-1,0)
    # so proposed - fat = d1 ((1,0) - (-1,0)) = (5, 0)
    diff = shepherd_moves("proposed", sheep, shepherd, params) - shepherd_moves(
        "fat", sheep, shepherd, params
    )
    close(diff, arr((5, 0)))


@pytest.mark.parametrize("algorithm", ["fat", "fat_occ"])
def test_fat_ignores_a_configured_alpha(algorithm):
    params = P.replace(goal=(0, 0))
    shepherd = arr((10, 0))
    sheep = arr((20, 0), (0, 15), (-30, 0))
    a = shepherd_moves(algorithm, sheep, shepherd, params.replace(alpha=1.0))
    b = shepherd_moves(algorithm, sheep, shepherd, params.replace(alpha=7.5))
    close(a, b)
    # with alpha ignored the target is the farthest from the goal, (-30,0): v1 = (-1, 0).
    # v2 = -mean(psi(10,0), psi(-10,15), psi(-40,0)) (no occlusion: bearings 0, 2.16, pi)
    #    = -((0.01, 0) + (-10,15)/325^1.5 + (-1/1600, 0))/3
    # v3 = -phi(g - q) = -phi(-10, 0) = (1, 0); v4 = 0 (one shepherd)
    v2 = -(arr((0.01, 0)) + arr((-10, 15)) / 325**1.5 + arr((-1 / 1600, 0))) / 3
    close(a, arr((-2.5, 0)) + 100 * v2 + arr((1, 0)))


# --- shepherd terms ------------------------------------------------------------------------


def test_chase_is_zero_without_a_target():
    targets = arr((3, 4), (3, 4))
    shepherds = arr((0, 0), (0, 0))
    # shepherd 0: phi(3,4) = (0.6,0.8); shepherd 1 has no target -> 0
    close(chase(targets, np.array([True, False]), shepherds), arr((0.6, 0.8), (0, 0)))


def test_keep_distance():
    offsets = np.array([[[0.0, 5.0], [0.0, 1.0]], [[7.0, 0.0], [7.0, 0.0]]])
    seen = np.array([[True, True], [False, False]])
    # -mean(psi(0,5), psi(0,1)) = -((0, 5/125) + (0, 1/9))/2 = (0, -0.02 - 1/18); empty -> 0
    close(keep_distance(offsets, seen, 3.0), arr((0, -0.02 - 1 / 18), (0, 0)))


def test_away_from_goal():
    goal = np.array([50.0, 50.0])
    # x_g - q = (0, 40) -> -(0, 1); (50, 50) -> -(1/sqrt2, 1/sqrt2); at the goal -> 0
    close(away_from_goal(arr((50, 10), (0, 0), (50, 50)), goal), arr((0, -1), (-R2, -R2), (0, 0)))


def test_spread_out_weights_by_distance_to_goal():
    goal = np.array([6.0, 8.0])
    shepherds = arr((0, 0), (3, 4), (0, -10))
    # r' = 12: pairs 0-1 (5) and 0-2 (10) see each other; 1-2 is sqrt(9 + 196) = 14.3 apart
    # k=0: mean(psi(3,4), psi(0,-10)) = ((0.024,0.032) + (0,-0.01))/2 = (0.012, 0.011)
    #      weight |g - q0| = 10 -> (-0.12, -0.11)
    # k=1: psi(q0 - q1) = psi(-3,-4) = (-0.024, -0.032); weight |(3,4)| = 5 -> (0.12, 0.16)
    # k=2: psi(q0 - q2) = psi(0,10) = (0, 0.01); weight |(6,18)| = sqrt(360) -> (0, -0.01 sqrt360)
    expected = arr((-0.12, -0.11), (0.12, 0.16), (0, -0.01 * math.sqrt(360)))
    close(spread_out(shepherds, goal, 12.0, 3.0), expected)


def test_spread_out_is_strict_at_r_shepherd():
    goal = np.array([50.0, 50.0])
    # exactly r' = 100 apart: not neighbours
    close(spread_out(arr((0, 0), (100, 0)), goal, 100.0, 3.0), np.zeros((2, 2)))
    # 99.999 apart: k=0: -|(50,50)| psi(99.999,0) = (-sqrt(5000)/99.999^2, 0)
    #               k=1: -|(50-99.999, 50)| psi(-99.999,0) = (+sqrt(49.999^2+2500)/99.999^2, 0)
    expected = arr((-math.sqrt(5000) / 99.999**2, 0), (math.sqrt(49.999**2 + 2500) / 99.999**2, 0))
    close(spread_out(arr((0, 0), (99.999, 0)), goal, 100.0, 3.0), expected)


def test_shepherd_sees_sheep_strictly_within_r_shepherd():
    shepherd = arr((0, 0))
    # v3 = -phi((50,50) - 0) = (-1/sqrt2, -1/sqrt2); one shepherd -> v4 = 0
    # |(60,80)| = 100 = r': unseen, v1 = v2 = 0
    close(shepherd_moves("proposed", arr((60, 80)), shepherd, P), arr((-R2, -R2)))
    # 99.999: v1 = phi(99.999,0) = (1,0); v2 = -psi = (-1/99.999^2, 0)
    expected = arr((2.5 - 100 / 99.999**2 - R2, -R2))
    close(shepherd_moves("proposed", arr((99.999, 0)), shepherd, P), expected)


@pytest.mark.parametrize("algorithm", ["proposed", "fat", "fat_occ"])
def test_v1_is_zero_when_the_shepherd_sees_no_sheep(algorithm):
    # sheep 200 away; shepherd at (50, 10): v3 = -phi(0, 40) = (0, -1), nothing else
    close(shepherd_moves(algorithm, arr((50, 210)), arr((50, 10)), P), arr((0, -1)))


def test_shepherd_moves_worked_by_hand():
    params = P.replace(goal=(30, -40))
    sheep = arr((30, 40), (60, -25))
    shepherds = arr((0, 0), (60, 0))
    # distances: q0-p0 50, q0-p1 65, q1-p0 50, q1-p1 25, q0-q1 60: all < r' = 100
    # |p0 - g| = 80, |p1 - g| = |(30,15)| = 33.54
    # scores k=0: 80 - 50 = 30 vs 33.54 - 65 < 0 -> p0; k=1: 30 vs 33.54 - 25 = 8.54 -> p0
    # v1_0 = phi(30,40) = (0.6, 0.8);  v1_1 = phi(-30,40) = (-0.6, 0.8)
    # v2_0 = -(psi(30,40) + psi(60,-25))/2 = -((30,40)/125000 + (60,-25)/65^3)/2
    # v2_1 = -(psi(-30,40) + psi(0,-25))/2 = -((-0.00024,0.00032) + (0,-0.0016))/2
    #      = (0.00012, 0.00064)
    # v3_0 = -phi(30,-40) = (-0.6, 0.8);  v3_1 = -phi(-30,-40) = (0.6, 0.8)
    # v4_0 = -|g - q0| psi(60,0) = -50 (60,0)/216000 = (-1/72, 0);  v4_1 = (1/72, 0)
    # v_0 = (1.5, 2) + 100 v2_0 + (-0.6, 0.8) + (-1/36, 0)
    #     = (0.9 - 0.012 - 3000/274625 - 1/36, 2.8 - 0.016 + 1250/274625)
    # v_1 = (-1.5, 2) + (0.012, 0.064) + (0.6, 0.8) + (1/36, 0) = (-0.888 + 1/36, 2.864)
    expected = arr(
        (0.888 - 3000 / 274625 - 1 / 36, 2.784 + 1250 / 274625),
        (-0.888 + 1 / 36, 2.864),
    )
    for algorithm in ("proposed", "fat", "fat_occ"):  # same target; no occlusion here
        close(shepherd_moves(algorithm, sheep, shepherds, params), expected)


# --- FAT-OCC occlusion ---------------------------------------------------------------------


def polar(rho: float, angle: float) -> tuple[float, float]:
    return rho * math.cos(angle), rho * math.sin(angle)


def test_occlusion_keeps_only_the_nearest_on_a_ray():
    offsets = arr((10, 0), (5, 0), (20, 0))
    kept = visible_under_occlusion(offsets, np.ones(3, bool), 0.05)
    assert kept.tolist() == [False, True, False]


@pytest.mark.parametrize(
    "angle, visible",
    [(0.051, True), (0.049, False), (-0.051, True), (-0.049, False), (0.5, True)],
)
def test_occlusion_angle_threshold(angle, visible):
    # the nearer sheep (10) on bearing 0 is kept; the farther (20) only if its bearing
    # differs by more than theta = 0.05
    offsets = arr((10, 0), polar(20, angle))
    kept = visible_under_occlusion(offsets, np.ones(2, bool), 0.05)
    assert kept.tolist() == [True, visible]


def test_occlusion_visits_nearest_first_not_index_order():
    # index 0 is farther (20) at bearing 0.03, index 1 nearer (10) at bearing 0: 1 wins
    offsets = arr(polar(20, 0.03), (10, 0))
    assert visible_under_occlusion(offsets, np.ones(2, bool), 0.05).tolist() == [False, True]


def test_occlusion_compares_only_with_kept_sheep():
    # A (10, bearing 0) kept; B (20, 0.03) hidden by A; C (30, 0.06) is 0.06 > theta from A
    # and B is not kept, so C stays visible
    offsets = arr((10, 0), polar(20, 0.03), polar(30, 0.06))
    assert visible_under_occlusion(offsets, np.ones(3, bool), 0.05).tolist() == [True, False, True]


def test_occlusion_wraps_around_pi():
    # bearings pi - 0.01 and -pi + 0.01 are 0.02 apart across the cut (naively 2 pi - 0.02)
    offsets = arr(polar(10, math.pi - 0.01), polar(20, -math.pi + 0.01))
    assert visible_under_occlusion(offsets, np.ones(2, bool), 0.05).tolist() == [True, False]
    # 0.1 apart across the cut: both visible
    offsets = arr(polar(10, math.pi - 0.05), polar(20, -math.pi + 0.05))
    assert visible_under_occlusion(offsets, np.ones(2, bool), 0.05).tolist() == [True, True]


def test_occlusion_ignores_unseen_sheep():
    # the unseen nearer sheep neither is kept nor hides the seen one behind it
    offsets = arr((5, 0), (10, 0))
    assert visible_under_occlusion(offsets, np.array([False, True]), 0.05).tolist() == [
        False,
        True,
    ]


def test_fat_occ_targets_from_full_set_but_repels_only_from_visible():
    params = P.replace(goal=(-40, 0))
    shepherd = arr((0, 0))
    # p1 = (10, 0.2) is at bearing atan(0.02) = 0.02 < theta behind p0 = (5, 0): occluded
    sheep = arr((5, 0), (10, 0.2))
    # target (alpha = 0, full N'): |p0 - g| = 45 < |p1 - g| = sqrt(2500.04) -> p1
    # v1 = (10, 0.2)/sqrt(100.04); v3 = -phi(-40, 0) = (1, 0); v4 = 0 (one shepherd)
    v1 = arr((10, 0.2)) / math.sqrt(100.04)
    # fat_occ v2 = -psi(5,0) = -(5,0)/125 = (-0.04, 0)
    occ = 2.5 * v1 + 100 * arr((-0.04, 0)) + arr((1, 0))
    close(shepherd_moves("fat_occ", sheep, shepherd, params), occ)
    # fat v2 = -((0.04, 0) + (10, 0.2)/100.04^1.5)/2
    fat_v2 = -(arr((0.04, 0)) + arr((10, 0.2)) / 100.04**1.5) / 2
    close(shepherd_moves("fat", sheep, shepherd, params), 2.5 * v1 + 100 * fat_v2 + arr((1, 0)))


# --- OTS -----------------------------------------------------------------------------------


@pytest.mark.parametrize("behind_farthest", [False, True])
def test_ots_gathered_drives_from_behind_the_centre(behind_farthest):
    sheep = arr((0, 0), (2, 0), (1, 3))
    # pbar = (1, 1); distances to pbar: sqrt2, sqrt2, 2 -> p# = (1,3), 2 <= 25: gathered
    # xi = pbar + 4 phi(pbar - g) = (1,1) + 4 phi(-3,-4) = (1,1) + 4 (-0.6,-0.8) = (-1.4, -2.2)
    goal = np.array([4.0, 5.0])
    close(ots_target(sheep, goal, P, behind_farthest), [-1.4, -2.2])


def test_ots_scattered_collects_from_centre_or_behind_farthest():
    sheep = arr((0, 0), (0, 0), (0, 0), (40, 0))
    goal = np.array([50.0, 50.0])
    # pbar = (10, 0), p# = (40, 0), |p# - pbar| = 30 > 25; phi(p# - pbar) = (1, 0)
    # ots: pbar + 4 (1,0) = (14, 0); ots_strombom: p# + 4 (1,0) = (44, 0)
    close(ots_target(sheep, goal, P, behind_farthest=False), [14, 0])
    close(ots_target(sheep, goal, P, behind_farthest=True), [44, 0])


def test_ots_switch_is_inclusive_at_r_ots_and_farthest_tie_is_lowest_index():
    sheep = arr((-25, 0), (25, 0))
    goal = np.array([0.0, -10.0])
    # pbar = (0,0); both 25 from it, p# = (-25,0) (index 0); 25 <= 25: gathered
    # xi = 0 + 4 phi(0 - g) = 4 phi(0, 10) = (0, 4), for both variants
    for behind in (False, True):
        close(ots_target(sheep, goal, P, behind), [0, 4])
    # with R_ots = 24.999 it is scattered: phi(p# - pbar) = (-1, 0)
    # ots: (0,0) + (-4,0) = (-4, 0); ots_strombom: (-25,0) + (-4,0) = (-29, 0)
    params = P.replace(ots_radius=24.999)
    close(ots_target(sheep, goal, params, False), [-4, 0])
    close(ots_target(sheep, goal, params, True), [-29, 0])


@pytest.mark.parametrize("algorithm", ["ots", "ots_strombom"])
def test_ots_chases_even_when_the_shepherd_sees_no_sheep(algorithm):
    params = P.replace(goal=(1, 5))
    sheep = arr((0, 0), (2, 0), (1, 3))
    # pbar = (1,1), gathered; xi = (1,1) + 4 phi((0,-4)) = (1, -3)
    # shepherd at (1,-303) sees nothing (>= 300 > r'): v1 = phi(0, 300) = (0, 1),
    # v2 = 0, v3 = -phi(g - q) = -phi(0, 308) = (0, -1), v4 = 0 -> v = (0, 2.5 - 1)
    close(shepherd_moves(algorithm, sheep, arr((1, -303)), params), arr((0, 1.5)))
    # the proposed rule has no target for this shepherd: v = v3 = (0, -1)
    close(shepherd_moves("proposed", sheep, arr((1, -303)), params), arr((0, -1)))


def test_ots_gives_every_shepherd_the_same_target():
    params = P.replace(goal=(0, 0))
    sheep = arr((0, 0), (0, 0), (0, 0), (40, 0))
    # scattered: ots xi = (14, 0) for both shepherds. With r' = 1 no shepherd sees a sheep
    # or the other shepherd (v2 = v4 = 0), so each v = 2.5 phi(xi - q) - phi(g - q)
    params = params.replace(r_shepherd=1.0)
    shepherds = arr((14, 10), (14, -20))
    # k=0: phi(0,-10) = (0,-1); v3 = -phi(-14,-10) = (14,10)/sqrt(296)
    # k=1: phi(0, 20) = (0, 1);  v3 = -phi(-14, 20) = (14,-20)/sqrt(596)
    expected = arr(
        (14 / math.sqrt(296), -2.5 + 10 / math.sqrt(296)),
        (14 / math.sqrt(596), 2.5 - 20 / math.sqrt(596)),
    )
    close(shepherd_moves("ots", sheep, shepherds, params), expected)


def test_ots_variants_agree_when_gathered_and_differ_when_scattered():
    rng = np.random.default_rng(7)
    shepherds = arr((-60, -60), (70, -10), (0, 90))
    for _ in range(20):
        # every sheep within 10 of (5, -3): max distance to the centre <= 20 <= 25
        angle, rho = 2 * np.pi * rng.random(30), 10 * np.sqrt(rng.random(30))
        sheep = np.column_stack((5 + rho * np.cos(angle), -3 + rho * np.sin(angle)))
        close(
            shepherd_moves("ots", sheep, shepherds, P),
            shepherd_moves("ots_strombom", sheep, shepherds, P),
        )
    scattered = arr((0, 0), (0, 0), (0, 0), (40, 0))
    a = shepherd_moves("ots", scattered, shepherds, P)
    b = shepherd_moves("ots_strombom", scattered, shepherds, P)
    assert np.all(np.abs(a - b).max(axis=1) > 1e-3)
    # they differ only through v1: b - a = d1 (phi((44,0) - q) - phi((14,0) - q))
    diff = 2.5 * (phi(arr((44, 0)) - shepherds) - phi(arr((14, 0)) - shepherds))
    close(b - a, diff)


# --- one synchronous step ------------------------------------------------------------------


def test_step_returns_old_plus_moves():
    sheep = arr((0, 0), (4, 0), (30, 0))
    shepherd = arr((4, 3))
    prev = arr((0, 2), (3, 4), (-5, 0))
    new_sheep, new_shepherds, u, v = step("proposed", sheep, shepherd, prev, P)
    # u as in test_sheep_moves_three_sheep_one_shepherd
    close(u, arr((-17.35, -10.0), (4.25, -0.5 - 400 / 9), (0, 0)))
    close(new_sheep, sheep + u)
    close(new_shepherds, shepherd + v)
    # inputs are not modified
    close(sheep, arr((0, 0), (4, 0), (30, 0)))


def test_step_alignment_uses_the_previous_moves():
    params = P.replace(c1=0, c2=1, c3=0, c4=0)  # only alignment moves the sheep
    sheep = arr((0, 0), (5, 0))
    prev = arr((0, 3), (4, 0))
    # t: u0 = -phi(prev_1) = -phi(4,0) = (-1, 0); u1 = -phi(prev_0) = -phi(0,3) = (0, -1)
    sheep1, _, u, _ = step("fat", sheep, FAR, prev, params)
    close(u, arr((-1, 0), (0, -1)))
    close(sheep1, arr((-1, 0), (5, -1)))
    # t+1 (sheep now |(6,-1)| = 6.08 apart): u0 = -phi(u1) = (0, 1); u1 = -phi(u0) = (1, 0)
    sheep2, _, u2, _ = step("fat", sheep1, FAR, u, params)
    close(u2, arr((0, 1), (1, 0)))
    close(sheep2, arr((-1, 1), (6, -1)))
    # zero previous moves (t = 0) give no alignment at all
    _, _, u0, _ = step("fat", sheep, FAR, np.zeros((2, 2)), params)
    close(u0, np.zeros((2, 2)))


def test_step_rejects_an_unknown_algorithm():
    with pytest.raises(ValueError, match="algorithm='nope'"):
        step("nope", arr((0, 0)), FAR, np.zeros((1, 2)), P)
