"""The kernel's small helpers on their edge cases, bit for bit against the
reference or values worked out by hand: the goal count at exactly R^g, the empty mean,
phi(0), and the shepherds' two ways to their sheep distances (a row of the shared
table, or their own)."""

from __future__ import annotations

import numpy as np
import pytest

from shepherding import Params
from shepherding.kernel import (
    _mean,
    _phi,
    count_in_goal,
    pack_model,
)
from shepherding.operators import phi
from shepherding.reference import in_goal
from tests.test_large_flocks import moves_with_and_without_table

PARAMS = Params()
GOAL = np.asarray(PARAMS.goal)


def _bits(x: float) -> bytes:
    return np.float64(x).tobytes()


def test_goal_count_at_exactly_the_radius_and_a_hair_either_side():
    """The closed disc: |p - x_g| = R^g is in (3-4-5 offsets make the distance exactly
    20), the next float out is not, the next float in is; NaN and inf are never in."""
    R, (gx, gy) = PARAMS.goal_radius, PARAMS.goal
    on = GOAL + np.array([(R, 0.0), (0.0, -R), (12.0, 16.0), (-16.0, 12.0)])
    assert (np.linalg.norm(on - GOAL, axis=-1) == R).all()  # the setup: exactly on it
    out = [(np.nextafter(gx + R, np.inf), gy), (gx, np.nextafter(gy - R, -np.inf))]
    near = [(np.nextafter(gx + R, 0.0), gy), (gx, gy)]
    odd = [(np.nan, gy), (np.inf, gy)]
    model = pack_model(PARAMS)
    for sheep, expected in ((on, 4), (out, 0), (near, 2), (odd, 0)):
        sheep = np.array(sheep, dtype=float)
        assert count_in_goal(sheep, model) == expected == int(in_goal(sheep, PARAMS).sum())
    rng = np.random.default_rng(3)
    for _ in range(20):  # random flocks straddling the rim, and an empty one
        n = int(rng.integers(0, 60))
        angle = rng.uniform(0, 2 * np.pi, n)
        rho = R + rng.choice([-1e-13, 0.0, 1e-13, -3.0, 3.0], n)
        sheep = GOAL + rho[:, None] * np.column_stack((np.cos(angle), np.sin(angle)))
        assert count_in_goal(sheep.reshape(n, 2), model) == int(in_goal(sheep, PARAMS).sum())


def test_empty_mean_is_plus_zero_and_full_means_divide():
    """An empty sum is +0, and +0 / 1 gives the +0 (not -0) the reference's mean does."""
    assert _bits(_mean(0.0, 0)) == _bits(0.0)
    assert _mean(3.0, 4) == 0.75
    assert _bits(_mean(-0.0, 2)) == _bits(-0.0)  # a non-empty sum keeps its sign


@pytest.mark.parametrize("x, y", [(0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0)])
def test_phi_of_zero_is_plus_zero(x, y):
    assert tuple(map(_bits, _phi(x, y))) == (_bits(0.0), _bits(0.0))


def test_phi_equals_the_reference_by_hand_and_at_the_extremes():
    """3-4-5 by hand; the smallest subnormal (its square underflows: |x| = 0, phi = 0)
    and NaN (not > 0: phi = 0) as the reference's phi has them."""
    assert _phi(3.0, -4.0) == (3.0 / 5.0, -4.0 / 5.0)
    for x, y in [(5e-324, 0.0), (1e-160, 1e-160), (1e150, -1e100), (np.nan, 1.0)]:
        expected = phi(np.array([[x, y]]))[0]
        assert tuple(map(_bits, _phi(x, y))) == tuple(map(_bits, expected))


@pytest.mark.parametrize("algorithm", ["proposed", "fat", "fat_occ", "ots_strombom"])
def test_shepherds_on_a_sheep_and_without_a_table_move_alike(algorithm):
    """A shepherd standing on a sheep (distance 0: in no set) and twin shepherds; the
    moves from the shared table's rows equal those computed from each shepherd's own
    distances, and a failed shepherd stays put."""
    rng = np.random.default_rng(5)
    N = 40
    sheep = rng.uniform(0.0, 90.0, (N, 2))
    shepherds = np.vstack([sheep[7], sheep[7] + 30.0, sheep[7] + 30.0, [-20.0, 5.0]])
    moving = np.array([True, True, True, False])
    table, with_table, own = moves_with_and_without_table(algorithm, sheep, shepherds, moving)
    assert table[0, 7] == 0.0
    np.testing.assert_array_equal(with_table, own)
    assert with_table[3].tolist() == [0.0, 0.0] and np.isfinite(with_table).all()
