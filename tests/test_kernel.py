"""The compiled kernel against the NumPy reference: one step, whole trials, determinism.

Tolerances. The kernel uses the reference's formulas, operations and summation order
(``|x|^3`` as ``|x| |x| |x|`` in both), so a step is bit-identical in practice, and whole
trials are too; only FAT-OCC's bearing test goes through a different ``atan2`` and could
flip within ~1e-16 of theta. One step is compared with rtol = 1e-9 and atol = 1e-12 (the
terms are at most ~1e3, whose last bit is ~1e-13: atol is the floor for a component that
cancels to about zero). The dynamics are chaotic (last-bit differences grow about 1.6x a
step in oscillating groups of sheep), so equal whole trials show the two paths do the
same arithmetic, not merely close arithmetic.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys

import numpy as np
import pytest

from shepherding import ALGORITHMS, Params, initial_state, simulate, step
from shepherding.kernel import _numpy_sum, simulate_fast, step_fast_py

RTOL, ATOL = 1e-9, 1e-12


def _disc(rng, n, radius, centre=(0.0, 0.0)):
    rho = radius * np.sqrt(rng.random(n))
    angle = 2 * np.pi * rng.random(n)
    return np.column_stack((rho * np.cos(angle), rho * np.sin(angle))) + np.asarray(centre)


def _states():
    """(label, sheep, shepherds, prev_move, params) covering the corner cases."""
    rng = np.random.default_rng(20261213)
    base = Params()
    out = []
    for N, M in [(1, 1), (2, 1), (5, 10), (50, 1), (50, 10), (200, 10), (200, 1)]:
        for radius in (30.0, 80.0):
            sheep = _disc(rng, N, radius)
            shepherds = _disc(rng, M, 40.0, centre=(-60.0, -50.0))
            prev = rng.normal(size=(N, 2))
            out.append((f"random N={N} M={M} R={radius}", sheep, shepherds, prev, base))
    # Crowded: every pair well inside r_floor (psi's inner branch), shepherds in the flock.
    sheep = _disc(rng, 40, 2.0)
    shepherds = _disc(rng, 3, 2.5)
    out.append(("inside r_floor", sheep, shepherds, rng.normal(size=(40, 2)), base))
    # Exactly coincident points: duplicated sheep, a shepherd on a sheep, twin shepherds,
    # resting sheep (phi(0) = 0 in the alignment term).
    sheep = _disc(rng, 30, 25.0)
    sheep[5] = sheep[4]
    sheep[6] = sheep[4]
    sheep[20] = sheep[11]
    shepherds = np.vstack([sheep[3], sheep[3] + [30.0, 0.0], sheep[3] + [30.0, 0.0], [-40, 9]])
    prev = rng.normal(size=(30, 2))
    prev[:10] = 0.0
    out.append(("coincident", sheep, shepherds, prev, base))
    out.append(("coincident theta=0", sheep, shepherds, prev, base.replace(theta=0.0)))
    # A lattice: exact ties in distance to goal and shepherd (argmax and sort ties),
    # distances exactly r_floor = 3, r = 20 and r' = 100 (strict sets), collinear sheep.
    grid = np.array([(x, y) for x in range(-9, 10, 3) for y in range(-9, 10, 3)], float)
    lattice_shepherds = np.array([[0.0, -100.0], [-20.0, 0.0], [0.0, 0.0], [50.0, 50.0]])
    out.append(("lattice", grid, lattice_shepherds, np.zeros_like(grid), base))
    out.append(("lattice M=1", grid, lattice_shepherds[:1], np.ones_like(grid), base))
    # Shepherds that see no sheep, sheep that see no shepherd.
    sheep = _disc(rng, 25, 30.0)
    blind = _disc(rng, 10, 20.0, centre=(900.0, -700.0))
    out.append(("blind shepherds", sheep, blind, rng.normal(size=(25, 2)), base))
    mixed = np.vstack([blind[:5], _disc(rng, 5, 10.0, centre=(0.0, -45.0))])
    out.append(("some blind", sheep, mixed, rng.normal(size=(25, 2)), base))
    # Parameter variants.
    sheep = _disc(rng, 60, 35.0)
    shepherds = _disc(rng, 10, 50.0, centre=(20.0, -60.0))
    prev = rng.normal(size=(60, 2))
    variants = [
        dict(alignment_sign=1),
        dict(alpha=0.0),
        dict(alpha=0.3),
        dict(alpha=4.0),
        dict(theta=0.0),  # FAT-OCC keeps all but exact bearing repeats
        dict(theta=0.5),
        dict(theta=4.0),  # > pi: only the nearest seen sheep is kept
        dict(r_floor=0.5, r=35.0, r_shepherd=60.0),
        dict(ots_radius=1000.0),  # OTS's "gathered" branch
        dict(ots_radius=0.0, ots_offset=9.0),  # OTS's "collect" branch
    ]
    for change in variants:
        out.append((f"params {change}", sheep, shepherds, prev, base.replace(**change)))
    return out


STATES = _states()


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("case", STATES, ids=[s[0] for s in STATES])
def test_one_step_equals_reference(algorithm, case):
    _, sheep, shepherds, prev, params = case
    expected = step(algorithm, sheep, shepherds, prev, params)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, params)
    for name, a, e in zip(("sheep", "shepherds", "u", "v"), actual, expected, strict=True):
        assert a.shape == e.shape, name
        np.testing.assert_allclose(a, e, rtol=RTOL, atol=ATOL, err_msg=name)


def _robustness_cases():
    """(label, sheep, shepherds, prev, params, present, moving, noise): fault masks and
    observation noise on some of the states above."""
    rng = np.random.default_rng(20261214)
    out = []
    for label in ("random N=50 M=10 R=30.0", "coincident", "lattice", "some blind"):
        _, sheep, shepherds, prev, params = next(s for s in STATES if s[0] == label)
        N, M = len(sheep), len(shepherds)
        down = np.arange(M) % 3 == 1  # every third shepherd fails
        noise = rng.normal(scale=2.0, size=(M, N + M, 2))
        for name, present, moving, step_noise in [
            ("frozen", None, ~down, None),
            ("removed", ~down, ~down, None),
            ("all removed", np.zeros(M, bool), np.zeros(M, bool), None),
            ("noise", None, None, noise),
            ("zero noise", None, None, np.zeros_like(noise)),
            ("noise, removed", ~down, ~down, noise),
            ("noise, frozen", None, ~down, 10 * noise),
        ]:
            out.append(
                (f"{label}, {name}", sheep, shepherds, prev, params, present, moving, step_noise)
            )
    return out


ROBUST_STATES = _robustness_cases()


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("case", ROBUST_STATES, ids=[s[0] for s in ROBUST_STATES])
def test_one_step_with_faults_and_noise_equals_reference(algorithm, case):
    _, sheep, shepherds, prev, params, present, moving, noise = case
    expected = step(algorithm, sheep, shepherds, prev, params, present, moving, noise)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, params, present, moving, noise)
    for name, a, e in zip(("sheep", "shepherds", "u", "v"), actual, expected, strict=True):
        assert a.shape == e.shape, name
        np.testing.assert_allclose(a, e, rtol=RTOL, atol=ATOL, err_msg=name)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_step_does_not_touch_its_inputs(algorithm):
    _, sheep, shepherds, prev, params = next(s for s in STATES if s[0] == "coincident")
    copies = [x.copy() for x in (sheep, shepherds, prev)]
    step_fast_py(algorithm, sheep, shepherds, prev, params)
    for before, after in zip(copies, (sheep, shepherds, prev), strict=True):
        np.testing.assert_array_equal(before, after)


def test_bad_shapes_are_refused():
    sheep, shepherds = np.zeros((4, 2)), np.ones((2, 2))
    with pytest.raises(ValueError, match="shape"):
        step_fast_py("proposed", np.zeros((4, 1)), shepherds, np.zeros((4, 1)), Params())
    with pytest.raises(ValueError, match="rows"):
        step_fast_py("proposed", sheep, shepherds, np.zeros((3, 2)), Params())
    with pytest.raises(ValueError, match="shape"):
        simulate_fast("fat", sheep, np.zeros((0, 2)), Params())
    with pytest.raises(ValueError, match="not known"):
        simulate_fast("fastest", sheep, shepherds, Params())


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 10, 16, 17, 100, 128, 129, 300, 1001])
def test_path_sum_follows_numpy_order(n):
    values = np.random.default_rng(n).random(n) * 10
    assert _numpy_sum(values, n) == values.sum()


# ----------------------------------------------------------------------------- trials

# Small flocks finish in a few hundred steps, so whole trials stay affordable for the
# reference. Measured here: 60 of 60 agree exactly; at the paper's defaults
# `python benchmarks/agreement.py` measures the same.
TRIAL_PARAMS = Params(N=30, sheep_radius=40.0, max_steps=600)
TRIAL_M, TRIAL_PATTERN, TRIAL_SEEDS = 4, "bottom_left", range(12)
MIN_EXACT_FRACTION = 1.0


@pytest.fixture(scope="module")
def trial_pairs():
    pairs = {}
    for algorithm in ALGORITHMS:
        for seed in TRIAL_SEEDS:
            trial = (algorithm, TRIAL_M, TRIAL_PATTERN, seed, TRIAL_PARAMS)
            ref = simulate(*trial, backend="reference")
            fast = simulate(*trial, backend="fast")
            pairs[algorithm, seed] = ref, fast
    return pairs


def test_whole_trials_mostly_agree_exactly(trial_pairs):
    same = {k: (r.success, r.steps) == (f.success, f.steps) for k, (r, f) in trial_pairs.items()}
    fraction = np.mean(list(same.values()))
    differing = sorted(k for k, ok in same.items() if not ok)
    print(f"exact (success, steps) agreement: {fraction:.3f}; differing: {differing}")
    assert fraction >= MIN_EXACT_FRACTION, differing
    assert np.mean([r.success == f.success for r, f in trial_pairs.values()]) >= 0.9
    for r, f in trial_pairs.values():
        if (r.success, r.steps) == (f.success, f.steps) and r.success:
            assert f.sheep_in_goal == r.sheep_in_goal == TRIAL_PARAMS.N


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_early_trajectories_agree(algorithm):
    """Whole recorded trajectories, far past the ~30 steps in which chaos would grow a
    last-bit difference to 1e-9, of a small flock and of the paper's."""
    for params, M, pattern, horizon in [
        (TRIAL_PARAMS, TRIAL_M, TRIAL_PATTERN, 300),
        (Params(), 10, "surrounding", 300),
        (Params(), 1, "top_right", 300),
    ]:
        params = params.replace(max_steps=horizon)
        for seed in (0, 3):
            trial = (algorithm, M, pattern, seed, params)
            ref = simulate(*trial, record=True, backend="reference")
            fast = simulate(*trial, record=True, backend="fast")
            assert fast.steps == ref.steps
            np.testing.assert_allclose(fast.trajectory.sheep, ref.trajectory.sheep, 1e-9, 1e-9)
            np.testing.assert_allclose(
                fast.trajectory.shepherds, ref.trajectory.shepherds, 1e-9, 1e-9
            )
            assert fast.path_length == pytest.approx(ref.path_length, rel=1e-9)
            assert fast.sheep_in_goal == ref.sheep_in_goal


ROBUST_TRIALS = [
    TRIAL_PARAMS.replace(max_steps=300, fault_count=2, fault_step=40, fault_mode="freeze"),
    TRIAL_PARAMS.replace(max_steps=300, fault_count=2, fault_step=40, fault_mode="remove"),
    TRIAL_PARAMS.replace(max_steps=300, fault_count=TRIAL_M, fault_step=0, fault_mode="remove"),
    TRIAL_PARAMS.replace(max_steps=300, noise_sigma=3.0),
    TRIAL_PARAMS.replace(max_steps=300, noise_sigma=1.0, fault_count=1, fault_step=20),
]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize(
    "params", ROBUST_TRIALS, ids=lambda p: f"k{p.fault_count}-{p.fault_mode}-s{p.noise_sigma:g}"
)
def test_whole_trials_with_faults_and_noise_are_bit_identical(algorithm, params):
    """The kernel and the reference draw the same failures and add the same noise, so
    whole recorded trials are equal to the last bit."""
    trial = (algorithm, TRIAL_M, TRIAL_PATTERN, 1, params)
    ref = simulate(*trial, record=True, backend="reference")
    fast = simulate(*trial, record=True, backend="fast")
    assert (fast.success, fast.steps, fast.sheep_in_goal) == (
        ref.success,
        ref.steps,
        ref.sheep_in_goal,
    )
    assert fast.failed == ref.failed and len(fast.failed) == params.fault_count
    assert fast.path_length == ref.path_length
    np.testing.assert_array_equal(fast.trajectory.sheep, ref.trajectory.sheep)
    np.testing.assert_array_equal(fast.trajectory.shepherds, ref.trajectory.shepherds)


@pytest.mark.parametrize(
    "N, steps", [(10, 300), (1000, 3)], ids=["N=10 whole trial", "N=1000 first steps"]
)
def test_flock_sizes_from_10_to_1000_are_bit_identical(N, steps):
    params = Params(N=N, max_steps=steps, fault_count=3, fault_step=1, noise_sigma=1.0)
    trial = ("proposed", 5, "surrounding", 4, params)
    ref = simulate(*trial, record=True, backend="reference")
    fast = simulate(*trial, record=True, backend="fast")
    assert (fast.success, fast.steps, fast.path_length) == (ref.success, ref.steps, ref.path_length)
    assert fast.trajectory.sheep.shape == (fast.steps + 1, N, 2)
    np.testing.assert_array_equal(fast.trajectory.sheep, ref.trajectory.sheep)
    np.testing.assert_array_equal(fast.trajectory.shepherds, ref.trajectory.shepherds)


def test_success_and_counts_at_the_end():
    """A flock that starts inside the goal succeeds after the first step."""
    params = Params(N=10, sheep_radius=2.0, goal=(0.0, 0.0), max_steps=50)
    sheep, shepherds = initial_state("bottom_left", 2, 0, params)
    for backend in ("fast", "reference"):
        result = simulate("proposed", 2, "bottom_left", 0, params, backend=backend)
        assert (result.success, result.steps, result.sheep_in_goal) == (True, 1, 10)
    fast = simulate_fast("proposed", sheep, shepherds, params, True)
    assert fast.trajectory.sheep.shape == (2, 10, 2)


@pytest.mark.parametrize("record", [False, True])
def test_recorded_shapes(record):
    params = Params(N=17, max_steps=40)
    result = simulate("fat_occ", 3, "surrounding", 5, params, record=record)
    if not record:
        assert result.trajectory is None
        return
    T = result.steps
    assert result.trajectory.sheep.shape == (T + 1, 17, 2)
    assert result.trajectory.shepherds.shape == (T + 1, 3, 2)
    sheep, shepherds = initial_state("surrounding", 3, 5, params)
    np.testing.assert_array_equal(result.trajectory.sheep[0], sheep)
    np.testing.assert_array_equal(result.trajectory.shepherds[0], shepherds)
    plain = simulate("fat_occ", 3, "surrounding", 5, params, record=False)
    assert (plain.success, plain.steps, plain.path_length) == (
        result.success,
        result.steps,
        result.path_length,
    )


# ----------------------------------------------------------------------------- determinism

_FINGERPRINT = """
import hashlib
from shepherding import Params, simulate
r = simulate("proposed", 10, "surrounding", 7, Params(max_steps=400), record=True)
h = hashlib.sha256(r.trajectory.sheep.tobytes() + r.trajectory.shepherds.tobytes())
print(r.success, r.steps, repr(r.path_length), r.sheep_in_goal, h.hexdigest())
"""


def _fingerprint_here() -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(_FINGERPRINT, {})  # the lines the fresh process runs
    return out.getvalue()


def test_same_trial_twice_is_bit_identical():
    assert _fingerprint_here() == _fingerprint_here()


def test_fresh_process_is_bit_identical():
    child = subprocess.run([sys.executable, "-c", _FINGERPRINT], capture_output=True, text=True)
    assert child.returncode == 0, child.stderr
    assert child.stdout == _fingerprint_here()


@pytest.mark.parametrize("failed", [(2,), (-1,), (0, 5)])
def test_simulate_fast_refuses_a_failing_shepherd_it_does_not_have(failed):
    params = Params(fault_count=1, max_steps=3)
    sheep, shepherds = initial_state("bottom_left", 2, 0, params)
    with pytest.raises(ValueError, match=r"is not allowed: shepherds are 0\.\.1"):
        simulate_fast("fat", sheep, shepherds, params, failed=failed)
    simulate_fast("fat", sheep, shepherds, params, failed=(1,))  # in range: runs
