"""Failing shepherds and noisy sensing: semantics on hand-made configurations, the seed
streams they draw from, and their refusal of bad values."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from shepherding import ALGORITHMS, Params, initial_state, sensing, simulate, simulation, step
from shepherding.faults import failing_shepherds, fault_masks
from shepherding.kernel import simulate_fast
from shepherding.shepherds import shepherd_moves

SMALL = Params(N=20, sheep_radius=30.0, max_steps=250)


def arr(*rows) -> np.ndarray:
    return np.array(rows, dtype=float)


# --- freeze vs remove, one step by hand ------------------------------------------------------

# One sheep at the origin, shepherd 0 at (5, 0) (inside r = 20 of the sheep) and shepherd 1
# at (0, -30) (outside r, inside r' = 100 of shepherd 0). Shepherd 0 is the one that fails.
SHEEP, SHEPHERDS = arr((0, 0)), arr((5, 0), (0, -30))
ALONE = np.zeros((1, 2))


def test_the_sheep_is_repelled_by_a_frozen_shepherd_but_not_by_a_removed_one():
    healthy = step("proposed", SHEEP, SHEPHERDS, ALONE, Params())
    frozen = step("proposed", SHEEP, SHEPHERDS, ALONE, Params(), moving=[False, True])
    removed = step("proposed", SHEEP, SHEPHERDS, ALONE, Params(), [False, True], [False, True])
    # u_4 = -psi((5, 0)) = -(5, 0) / 125; c4 = 400: u = (-16, 0), with or without the freeze
    np.testing.assert_allclose(healthy[2], arr((-16, 0)), atol=1e-12)
    np.testing.assert_array_equal(frozen[2], healthy[2])
    np.testing.assert_array_equal(removed[2], np.zeros((1, 2)))  # no shepherd within r


def test_a_failed_shepherd_does_not_move():
    for present in ([True, True], [False, True]):
        _, shepherds, _, v = step("fat", SHEEP, SHEPHERDS, ALONE, Params(), present, [False, True])
        np.testing.assert_array_equal(v[0], [0.0, 0.0])
        np.testing.assert_array_equal(shepherds[0], SHEPHERDS[0])
        assert np.linalg.norm(v[1]) > 0


def test_the_others_see_a_frozen_shepherd_and_not_a_removed_one():
    """Removed: shepherd 1 moves as if alone in the world; frozen: as if 0 were healthy."""
    alone = shepherd_moves("proposed", SHEEP, SHEPHERDS[1:], Params())[0]
    both = shepherd_moves("proposed", SHEEP, SHEPHERDS, Params())[1]
    _, _, _, frozen = step("proposed", SHEEP, SHEPHERDS, ALONE, Params(), None, [False, True])
    _, _, _, removed = step("proposed", SHEEP, SHEPHERDS, ALONE, Params(), [False, True], [0, 1])
    np.testing.assert_array_equal(frozen[1], both)
    np.testing.assert_array_equal(removed[1], alone)
    # only d4 v_14 differs: -|x_g - q_1| psi(q_0 - q_1), q_0 - q_1 = (5, 30), x_g - q_1 =
    # (50, 80); alone, M'_1 is empty and v_14 = 0
    v14 = -np.sqrt(50**2 + 80**2) * np.array([5.0, 30.0]) / (5**2 + 30**2) ** 1.5
    np.testing.assert_allclose(both - alone, 2.0 * v14, rtol=1e-9)


def test_fault_masks_switch_at_the_fault_step():
    params = Params(fault_count=1, fault_step=3, fault_mode="freeze")
    failed = np.array([1])
    for t, down in [(0, False), (2, False), (3, True), (100, True)]:
        present, moving = fault_masks(3, failed, t, params)
        assert moving.tolist() == [True, not down, True] and present.all()
        present, _ = fault_masks(3, failed, t, params.replace(fault_mode="remove"))
        assert present.tolist() == [True, not down, True]


# --- freeze vs remove, whole trials ---------------------------------------------------------


@pytest.mark.parametrize("mode", ["freeze", "remove"])
@pytest.mark.parametrize("backend", ["fast", "reference"])
def test_failed_shepherds_stand_still_from_the_fault_step(mode, backend):
    t, M = 30, 4
    params = SMALL.replace(fault_count=2, fault_step=t, fault_mode=mode)
    res = simulate("proposed", M, "surrounding", 5, params, record=True, backend=backend)
    plain = simulate("proposed", M, "surrounding", 5, SMALL, record=True, backend=backend)
    failed = list(res.failed)
    assert len(failed) == 2 and res.steps > t
    q = res.trajectory.shepherds
    # the state at t is the plain model's; from then on the failed ones keep q(t)
    np.testing.assert_array_equal(q[: t + 1], plain.trajectory.shepherds[: t + 1])
    np.testing.assert_array_equal(q[t:, failed], np.broadcast_to(q[t, failed], q[t:, failed].shape))
    healthy = [k for k in range(M) if k not in failed]
    assert np.all(np.linalg.norm(np.diff(q[t:, healthy], axis=0), axis=-1).sum(axis=0) > 0)
    # path length: (1/M) sum over all M shepherds' whole runs
    moves = np.linalg.norm(np.diff(q, axis=0), axis=-1)
    assert res.path_length == pytest.approx(moves.sum() / M, rel=1e-12)


def test_freeze_and_remove_part_after_the_fault_step():
    t = 30
    runs = {
        mode: simulate(
            "fat",
            4,
            "surrounding",
            5,
            SMALL.replace(fault_count=2, fault_step=t, fault_mode=mode),
            record=True,
        )
        for mode in ("freeze", "remove")
    }
    a, b = runs["freeze"].trajectory, runs["remove"].trajectory
    np.testing.assert_array_equal(a.sheep[: t + 1], b.sheep[: t + 1])
    assert not np.array_equal(a.shepherds[: t + 10], b.shepherds[: t + 10])


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_every_shepherd_removed_at_zero_is_a_flock_without_shepherds(algorithm):
    """All M removed at t = 0: the sheep move exactly as with all M frozen far away."""
    M, params = 3, SMALL.replace(max_steps=60)
    sheep, shepherds = initial_state("bottom_left", M, 2, params)
    gone = params.replace(fault_count=M, fault_step=0, fault_mode="remove")
    far = params.replace(fault_count=M, fault_step=0, fault_mode="freeze")
    a = simulate_fast(algorithm, sheep, shepherds, gone, True, failed=range(M))
    b = simulate_fast(algorithm, sheep, shepherds + 1e6, far, True, failed=range(M))
    np.testing.assert_array_equal(a.trajectory.sheep, b.trajectory.sheep)
    np.testing.assert_array_equal(a.trajectory.shepherds[-1], shepherds)
    assert a.path_length == 0.0 and not a.success


def test_a_fault_after_the_last_step_changes_nothing():
    late = SMALL.replace(fault_count=3, fault_step=SMALL.max_steps)
    for backend in ("fast", "reference"):
        a = simulate("fat_occ", 3, "top_right", 4, late, backend=backend)
        b = simulate("fat_occ", 3, "top_right", 4, SMALL, backend=backend)
        assert (a.success, a.steps, a.path_length) == (b.success, b.steps, b.path_length)


# --- which shepherds fail: from the seed ------------------------------------------------------


def test_failure_indices_come_from_the_seed():
    params = Params(fault_count=3)
    drawn = [tuple(failing_shepherds(seed, 10, params)) for seed in range(20)]
    assert drawn == [tuple(failing_shepherds(seed, 10, params)) for seed in range(20)]
    assert len(set(drawn)) > 10  # different seeds fail different shepherds
    for seed, chosen in enumerate(drawn[:4]):
        assert len(set(chosen)) == 3 and all(0 <= k < 10 for k in chosen)
        # the failing set grows with k (common random numbers across k)
        assert set(failing_shepherds(seed, 10, params.replace(fault_count=2))) <= set(chosen)
        res = simulate("proposed", 10, "top_right", seed, params.replace(max_steps=5))
        assert res.failed == chosen
    assert failing_shepherds(0, 10, Params()).size == 0


def test_failures_do_not_change_the_starts():
    params = Params(fault_count=2, fault_step=0, max_steps=1)
    plain = simulate("fat", 4, "surrounding", 9, Params(max_steps=1), record=True)
    failing = simulate("fat", 4, "surrounding", 9, params, record=True)
    np.testing.assert_array_equal(failing.trajectory.sheep[0], plain.trajectory.sheep[0])
    np.testing.assert_array_equal(failing.trajectory.shepherds[0], plain.trajectory.shepherds[0])


# --- noisy sensing ---------------------------------------------------------------------------


def _same(a, b) -> None:
    assert (a.success, a.steps, a.path_length, a.sheep_in_goal) == (
        b.success,
        b.steps,
        b.path_length,
        b.sheep_in_goal,
    )
    np.testing.assert_array_equal(a.trajectory.sheep, b.trajectory.sheep)
    np.testing.assert_array_equal(a.trajectory.shepherds, b.trajectory.shepherds)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_zero_noise_is_bit_identical_to_no_noise(algorithm, monkeypatch):
    sheep, shepherds = initial_state("bottom_left", 3, 1, SMALL)
    exact = simulate_fast(algorithm, sheep, shepherds, SMALL, True)
    # the noisy code path fed zeros, in blocks of 7 steps, is the exact model
    zeros = (np.zeros((7, 3, SMALL.N + 3, 2)) for _ in itertools.count())
    _same(simulate_fast(algorithm, sheep, shepherds, SMALL, True, noise=zeros), exact)
    reference = simulate(algorithm, 3, "bottom_left", 1, SMALL, True, backend="reference")
    _same(reference, exact)
    # and sigma = 0 (or -0.0) is the plain Params: nothing is drawn
    monkeypatch.setattr(simulation, "noise_blocks", None)  # a draw would fail
    for sigma in (0.0, -0.0, 0):
        assert SMALL.replace(noise_sigma=sigma) == SMALL
        _same(
            simulate(algorithm, 3, "bottom_left", 1, SMALL.replace(noise_sigma=sigma), True), exact
        )


def test_zero_noise_step_equals_exact_step():
    sheep, shepherds = initial_state("surrounding", 5, 3, Params())
    prev = np.ones_like(sheep)
    zeros = np.zeros((5, 55, 2))
    for algorithm in ALGORITHMS:
        exact = step(algorithm, sheep, shepherds, prev, Params())
        noisy = step(algorithm, sheep, shepherds, prev, Params(), noise=zeros)
        for a, b in zip(exact, noisy, strict=True):
            np.testing.assert_array_equal(a, b)


def test_noise_is_reproducible_from_the_seed():
    params = SMALL.replace(noise_sigma=2.0)
    a = simulate("proposed", 3, "top_right", 8, params, record=True)
    _same(simulate("proposed", 3, "top_right", 8, params, record=True), a)
    plain = simulate("proposed", 3, "top_right", 8, SMALL, record=True)
    other = simulate("proposed", 3, "top_right", 9, params, record=True)
    assert not np.array_equal(a.trajectory.shepherds[:20], plain.trajectory.shepherds[:20])
    # the starts come from their own streams; the noise from another
    np.testing.assert_array_equal(a.trajectory.shepherds[0], plain.trajectory.shepherds[0])
    assert not np.array_equal(a.trajectory.sheep[0], other.trajectory.sheep[0])


def test_noise_does_not_depend_on_block_sizes(monkeypatch):
    params = SMALL.replace(noise_sigma=1.5)
    a = simulate("fat", 4, "surrounding", 2, params, record=True)
    monkeypatch.setattr(sensing, "FIRST_BLOCK_STEPS", 1)
    monkeypatch.setattr(sensing, "MAX_BLOCK_VALUES", 500)
    _same(simulate("fat", 4, "surrounding", 2, params, record=True), a)
    blocks = sensing.noise_blocks(2, 20, 4, 1.5)
    assert [len(next(blocks)) for _ in range(4)] == [1, 2, 2, 2]  # 500 // (4 * 24 * 2) = 2


def test_noise_blocks_are_sigma_times_standard_normals_of_stream_3():
    from shepherding.streams import NOISE_STREAM, stream

    first = next(sensing.noise_blocks(11, 6, 2, 2.5))
    assert first.shape == (sensing.FIRST_BLOCK_STEPS, 2, 8, 2)
    expected = 2.5 * stream(11, NOISE_STREAM).standard_normal(first.shape)
    np.testing.assert_array_equal(first, expected)


def test_each_shepherd_uses_only_what_it_observes():
    """A sheep the shepherd truly sees, observed beyond r', is out of its N'_k: with no
    other sheep it has no target and no v_k2, so only v_k3 and v_k4 remain."""
    sheep, shepherds = arr((0, 0)), arr((0, -99))
    noise = np.zeros((1, 2, 2))
    noise[0, 0] = (0.0, 2.0)  # observed at (0, 2): 101 away
    v = shepherd_moves("proposed", sheep, shepherds, Params(), noise=noise)
    alone = shepherd_moves("proposed", arr((500, 500)), shepherds, Params())
    np.testing.assert_array_equal(v, alone)
    # its own position is observed too: v_k3 = -phi(x_g - q_k) turns with the error
    noise = np.zeros((1, 2, 2))
    noise[0, 1] = (50.0, 149.0)  # sees itself at (50, 50): the goal, phi(0) = 0
    v = shepherd_moves("fat", arr((500, 500)), shepherds, Params(), noise=noise)
    np.testing.assert_array_equal(v, [[0.0, 0.0]])


# --- bad values -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "changes, text",
    [
        ({"fault_count": -1}, "fault_count=-1"),
        ({"fault_step": -1}, "fault_step=-1"),
        ({"fault_step": 2.5}, "fault_step=2.5"),
        ({"fault_mode": "melt"}, "fault_mode='melt'"),
        ({"fault_mode": 1}, "fault_mode=1"),
        ({"noise_sigma": -0.5}, "noise_sigma=-0.5"),
        ({"noise_sigma": float("nan")}, "noise_sigma=nan"),
    ],
)
def test_bad_robustness_values_are_one_line_errors(changes, text):
    with pytest.raises(ValueError) as caught:
        Params(**changes)
    assert text in str(caught.value) and "\n" not in str(caught.value)


def test_more_failures_than_shepherds_is_refused_before_work():
    with pytest.raises(ValueError) as caught:
        simulate("proposed", 5, "top_right", 0, Params(fault_count=6))
    message = str(caught.value)
    assert "fault_count=6" in message and "M=5" in message and "\n" not in message
    assert simulate("proposed", 5, "top_right", 0, Params(fault_count=5, max_steps=3)).failed == (
        0,
        1,
        2,
        3,
        4,
    )


def test_no_faults_means_step_and_mode_mean_nothing():
    assert Params(fault_step=7, fault_mode="remove") == Params()
    assert Params(fault_count=1, fault_step=7).fault_step == 7
