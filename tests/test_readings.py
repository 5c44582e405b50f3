"""Issue 17's readings: the first author's harness's choices as config options (sequential
updates, FAT's target offset and scope, the ring placements), their keys, and the preset.

Every option's default is the paper's reading, so every existing key is unchanged
(tests/test_keys.py, tests/test_golden.py); a non-default value names a new trial.
"""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from pipeline.config import CONF_DIR, _preset_values, preflight, trial_specs
from pipeline.trial_rows import TrialSpec
from shepherding import ALGORITHMS, Params, initial_state, simulate, step
from shepherding.kernel import step_fast_py
from shepherding.params import EXTENSION_DEFAULTS
from shepherding.placement import PLACEMENTS, RING_FIELDS, place_shepherds, turned
from shepherding.shepherds import shepherd_moves
from tests.cli import ran_counts, run_cli, table
from tests.test_kernel import ROBUST_STATES, STATES

READINGS = {
    "update": "sequential",
    "target_offset": 2.0,
    "target_scope": "all",
    "ring_base_x": -40.0,
    "ring_base_y": -60.0,
    "ring_inner": 30.0,
    "ring_outer": 70.0,
}


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


# --- fields and keys ---------------------------------------------------------------------


def test_the_defaults_are_the_paper_reading_and_leave_keys_alone():
    assert {name: EXTENSION_DEFAULTS[name] for name in READINGS} == {
        "update": "synchronous",
        "target_offset": 0.0,
        "target_scope": "in_range",
        "ring_base_x": -50.0,
        "ring_base_y": -50.0,
        "ring_inner": 40.0,
        "ring_outer": 60.0,
    }
    assert not set(READINGS) & set(Params().identity())


@pytest.mark.parametrize("name", ["update", "target_offset", "target_scope"])
def test_a_model_option_off_its_default_names_a_new_fat_trial(name):
    plain = TrialSpec("fat_occ", "bottom_left", 5, 0, Params())
    other = TrialSpec("fat_occ", "bottom_left", 5, 0, Params(**{name: READINGS[name]}))
    assert other.key != plain.key
    assert other.params.identity()[name] == READINGS[name]


def test_only_fat_and_fat_occ_read_the_target_options():
    harness = Params(target_offset=2.0, target_scope="all")
    for algo in ("proposed", "ots", "ots_strombom"):
        spec = TrialSpec(algo, "top_right", 3, 1, harness)
        assert spec.key == TrialSpec(algo, "top_right", 3, 1, Params()).key, algo
        assert (spec.params.target_offset, spec.params.target_scope) == (0.0, "in_range")
    for algo in ("fat", "fat_occ"):
        assert TrialSpec(algo, "top_right", 3, 1, harness).key != (
            TrialSpec(algo, "top_right", 3, 1, Params()).key
        )


def test_only_the_ring_placements_read_the_ring_fields():
    moved = Params(**{n: READINGS[n] for n in RING_FIELDS})
    for pattern in ("bottom_left", "top_right", "surrounding"):
        spec = TrialSpec("proposed", pattern, 3, 1, moved)
        assert spec.key == TrialSpec("proposed", pattern, 3, 1, Params()).key
        assert spec.params == Params()
    for pattern in ("ring_bottom_left", "ring_top_right"):
        ring = TrialSpec("proposed", pattern, 3, 1, moved)
        assert ring.key != TrialSpec("proposed", pattern, 3, 1, Params()).key
        assert ring.params == moved


@pytest.mark.parametrize(
    "changes, text",
    [
        ({"update": "foo"}, "update='foo' is not known: use one of synchronous, sequential"),
        ({"target_scope": "near"}, "target_scope='near' is not known: use one of in_range, all"),
        ({"target_offset": -1.0}, "target_offset=-1.0 is not allowed: must be >= 0"),
        ({"ring_inner": -1.0}, "ring_inner=-1.0 is not allowed: must be >= 0"),
        ({"ring_outer": 30.0}, "ring_outer=30.0 is not allowed: must be >= ring_inner=40.0"),
    ],
)
def test_bad_values_are_refused_in_one_line(changes, text):
    with pytest.raises(ValueError) as caught:
        Params(**changes)
    assert str(caught.value) == text


@pytest.mark.parametrize(
    "override, text",
    [
        ("world.update=foo", "update='foo' is not known"),
        ("algo.target_scope=near", "target_scope='near' is not known"),
        ("algo.target_offset=-2", "target_offset=-2.0 is not allowed"),
        ("world.ring_inner=-1", "ring_inner=-1.0 is not allowed"),
        ("reading=nope", "reading='nope' is not known: use one of alignment, fat_offset"),
        ("pattern.names=[ring_left]", "pattern='ring_left' is not known"),
    ],
)
def test_the_command_line_refuses_bad_values_before_any_work(override, text):
    with pytest.raises(ValueError, match=text):
        preflight([override])


def test_config_keys_reach_params():
    (spec, *_) = trial_specs(
        cfg(
            "algo=fat",
            "world.update=sequential",
            "algo.target_offset=2",
            "algo.target_scope=all",
            "pattern=ring_top_right",
            "world.ring_base_x=-40",
            "world.ring_base_y=-60",
            "world.ring_inner=30",
            "world.ring_outer=70",
            "n_seeds=1",
        )
    )
    assert spec.pattern == "ring_top_right" and spec.params == Params(alpha=0.0, **READINGS)


# --- the ring placements -------------------------------------------------------------------


def test_the_harness_angle_rule_by_hand():
    pi = math.pi
    # bottom_left: an angle in (-pi/4, 3pi/4) is turned by -pi; the rest stay
    angles = [-pi / 4, -pi / 4 + 1e-9, 0.0, pi / 2, 3 * pi / 4, pi, -pi / 2, -3 * pi / 4]
    expected = [-pi / 4, -5 * pi / 4 + 1e-9, -pi, -pi / 2, 3 * pi / 4, pi, -pi / 2, -3 * pi / 4]
    np.testing.assert_allclose(turned(angles, "bottom_left"), expected, rtol=0, atol=1e-15)
    # top_right: one below -pi/4 or above 3pi/4 is turned by -pi; the rest stay
    expected = [-pi / 4, -pi / 4 + 1e-9, 0.0, pi / 2, 3 * pi / 4, 0.0, -3 * pi / 2, -7 * pi / 4]
    np.testing.assert_allclose(turned(angles, "top_right"), expected, rtol=0, atol=1e-15)


class FixedDraws:
    """A stand-in Generator whose random(n) returns the next given values."""

    def __init__(self, *draws):
        self.draws = [np.asarray(d, float) for d in draws]

    def random(self, n):
        out = self.draws.pop(0)
        assert out.shape == (n,)
        return out


def test_ring_positions_from_fixed_draws_by_hand():
    # radius sqrt(40^2 + (60^2 - 40^2) u): u = 0 -> 40, 1 -> 60 (the open end), 0.5 -> sqrt(2600);
    # angle pi - 2 pi v: v = 0.5 -> 0, 0.25 -> pi/2, 0.75 -> -pi/2
    rho, v = [0.0, 0.5, 0.999999], [0.5, 0.25, 0.75]
    shepherds = place_shepherds("ring_bottom_left", 3, FixedDraws(rho, v), Params())
    r2 = math.sqrt(2600.0)
    r3 = math.sqrt(1600.0 + 2000.0 * 0.999999)
    # bottom_left turns 0 and pi/2 by -pi (to -pi and -pi/2), keeps -pi/2
    expected = [[-50 - 40, -50], [-50, -50 - r2], [-50, -50 - r3]]
    np.testing.assert_allclose(shepherds, expected, atol=1e-12)
    shepherds = place_shepherds("ring_top_right", 3, FixedDraws(rho, v), Params())
    # top_right: base mirrored to (50, 50); keeps 0 and pi/2, turns -pi/2 to -3pi/2 = pi/2
    expected = [[50 + 40, 50], [50, 50 + r2], [50, 50 + r3]]
    np.testing.assert_allclose(shepherds, expected, atol=1e-12)


@pytest.mark.parametrize("pattern, sign", [("ring_bottom_left", 1), ("ring_top_right", -1)])
def test_ring_radius_uniform_by_area_on_its_half(pattern, sign):
    n = 20000
    params = Params()
    _, shepherds = initial_state(pattern, n, 3, params)
    base = sign * np.array([-50.0, -50.0])
    offsets = shepherds - base
    rho = np.linalg.norm(offsets, axis=1)
    assert rho.min() >= 40.0 and rho.max() <= 60.0
    # by area: P(rho <= sqrt(40^2 + f (60^2 - 40^2))) = f (uniform in radius: not so)
    for f in (0.1, 0.25, 0.5, 0.75, 0.9):
        fraction = np.mean(rho <= math.sqrt(1600 + f * 2000))
        assert abs(fraction - f) < 5 * math.sqrt(f * (1 - f) / n), (f, fraction)
    # all on the half facing away from the flock's centre: bearing within pi/2 of
    # -sign (1, 1)'s, i.e. offsets . (1, 1) <= 0 for bottom_left (>= 0 for top_right)
    along = offsets @ np.array([1.0, 1.0]) * sign
    assert np.all(along <= 1e-9)
    # and spread over that half evenly: each quarter of it holds a quarter
    angle = np.arctan2(offsets[:, 1], offsets[:, 0])
    start = 3 * np.pi / 4 if sign == 1 else -np.pi / 4
    quarter = np.floor(np.mod(angle - start, 2 * np.pi) / (np.pi / 4))
    for q in range(4):
        assert abs(np.mean(quarter == q) - 0.25) < 5 * math.sqrt(0.25 * 0.75 / n)


def test_ring_placements_read_their_fields_and_keep_the_flock():
    moved = Params(ring_base_x=10.0, ring_base_y=0.0, ring_inner=5.0, ring_outer=5.0)
    sheep, shepherds = initial_state("ring_bottom_left", 50, 4, moved)
    np.testing.assert_allclose(np.linalg.norm(shepherds - [10.0, 0.0], axis=1), 5.0)
    np.testing.assert_array_equal(sheep, initial_state("bottom_left", 50, 4, Params())[0])


def test_the_placement_table_is_what_the_config_offers():
    options = sorted(p.stem for p in (CONF_DIR / "pattern").glob("*.yaml"))
    assert sorted(set(options) - {"all"}) == sorted(PLACEMENTS)
    from omegaconf import OmegaConf

    for name in PLACEMENTS:
        assert list(OmegaConf.load(CONF_DIR / "pattern" / f"{name}.yaml").names) == [name]
    paper = [name for name, row in PLACEMENTS.items() if row.paper]
    assert list(OmegaConf.load(CONF_DIR / "pattern" / "all.yaml").names) == paper


def test_a_new_placement_is_one_row():
    row = PLACEMENTS["bottom_left"]
    extra = row.__class__("corner", "corner", lambda M, rng, p: np.full((M, 2), 7.0), False)
    with mock.patch.dict(PLACEMENTS, {"corner": extra}):
        _, shepherds = initial_state("corner", 2, 0, Params())
        np.testing.assert_array_equal(shepherds, np.full((2, 2), 7.0))
        assert TrialSpec("fat", "corner", 2, 0, Params()).key


# --- sequential updates ---------------------------------------------------------------------

SEQUENTIAL = Params(update="sequential")


def test_sequential_sheep_by_hand():
    """Two sheep 10 apart, at rest, the shepherd far away. Synchronous: each moves by
    c1 (-psi) + c3 phi = -100 (10/10^3) + 2 = 1 towards the other. Sequential: sheep 0
    moves by (1, 0) first; sheep 1 then sees it 9 away with heading (1, 0):
    100 (9/9^3) + 0.5 (-1)(1) + 2 (-1) = 100/81 - 2.5 along x."""
    sheep, shepherds = np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([[500.0, 500.0]])
    prev = np.zeros((2, 2))
    for backend in (step, step_fast_py):
        _, _, sync, _ = backend("fat", sheep, shepherds, prev, Params())
        np.testing.assert_allclose(sync, [[1.0, 0.0], [-1.0, 0.0]], rtol=1e-15)
        after, _, moves, _ = backend("fat", sheep, shepherds, prev, SEQUENTIAL)
        np.testing.assert_allclose(moves, [[1.0, 0.0], [100 / 81 - 2.5, 0.0]], rtol=1e-15)
        np.testing.assert_allclose(after, [[1.0, 0.0], [10 + 100 / 81 - 2.5, 0.0]], rtol=1e-15)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_sequential_shepherds_see_the_ones_already_moved(algorithm):
    """Shepherd k's move is the synchronous rule's from the world at its turn: the sheep at
    p(t+1), shepherds before k at q(t+1), the rest at q(t)."""
    rng = np.random.default_rng(7)
    sheep, shepherds = rng.normal(scale=20, size=(30, 2)), rng.normal(scale=30, size=(4, 2))
    prev = rng.normal(size=(30, 2))
    new_sheep, new_shepherds, _, v = step(algorithm, sheep, shepherds, prev, SEQUENTIAL)
    world = shepherds.copy()
    for k in range(4):
        expected = shepherd_moves(algorithm, new_sheep, world, Params())[k]
        np.testing.assert_array_equal(v[k], expected)
        world[k] = world[k] + expected
    np.testing.assert_array_equal(new_shepherds, world)
    sync = step(algorithm, sheep, shepherds, prev, Params())
    assert not np.array_equal(sync[0], new_sheep) and not np.array_equal(sync[3], v)


SEQUENTIAL_STATES = [
    s
    for s in STATES
    if s[0]
    in (
        "random N=1 M=1 R=30.0",
        "random N=5 M=10 R=80.0",
        "random N=50 M=10 R=30.0",
        "random N=200 M=1 R=30.0",  # above the grid's threshold: sequential has no grid
        "inside r_floor",
        "coincident",
        "lattice",
        "blind shepherds",
        "params {'alignment_sign': 1}",
        "params {'r_floor': 0.5, 'r': 35.0, 'r_shepherd': 60.0}",
    )
]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("case", SEQUENTIAL_STATES, ids=[s[0] for s in SEQUENTIAL_STATES])
def test_one_sequential_step_is_bit_equal(algorithm, case):
    _, sheep, shepherds, prev, params = case
    params = params.replace(update="sequential")
    expected = step(algorithm, sheep, shepherds, prev, params)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, params)
    for name, a, e in zip(("sheep", "shepherds", "u", "v"), actual, expected, strict=True):
        np.testing.assert_array_equal(a, e, err_msg=name)


SEQUENTIAL_ROBUST = [s for s in ROBUST_STATES if s[0].startswith(("coincident", "some blind"))]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("case", SEQUENTIAL_ROBUST, ids=[s[0] for s in SEQUENTIAL_ROBUST])
def test_one_sequential_step_with_faults_and_noise_is_bit_equal(algorithm, case):
    _, sheep, shepherds, prev, params, present, moving, noise = case
    params = params.replace(update="sequential")
    expected = step(algorithm, sheep, shepherds, prev, params, present, moving, noise)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, params, present, moving, noise)
    for name, a, e in zip(("sheep", "shepherds", "u", "v"), actual, expected, strict=True):
        np.testing.assert_array_equal(a, e, err_msg=name)


SMALL_TRIAL = Params(N=20, sheep_radius=30.0, max_steps=150, update="sequential")
SEQUENTIAL_TRIALS = [
    (1, "bottom_left", SMALL_TRIAL),
    (4, "surrounding", SMALL_TRIAL.replace(N=12, fault_count=2, fault_step=30)),
    (3, "top_right", SMALL_TRIAL.replace(fault_count=1, fault_step=0, fault_mode="remove")),
    (5, "ring_bottom_left", SMALL_TRIAL.replace(noise_sigma=2.0, r_shepherd=60.0)),
]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize(
    "M, pattern, params", SEQUENTIAL_TRIALS, ids=[f"M={t[0]}-{t[1]}" for t in SEQUENTIAL_TRIALS]
)
def test_whole_sequential_trials_are_bit_equal(algorithm, M, pattern, params):
    trial = (algorithm, M, pattern, 2, params)
    ref = simulate(*trial, record=True, backend="reference")
    fast = simulate(*trial, record=True, backend="fast")
    assert (fast.success, fast.steps, fast.path_length, fast.failed) == (
        ref.success,
        ref.steps,
        ref.path_length,
        ref.failed,
    )
    np.testing.assert_array_equal(fast.trajectory.sheep, ref.trajectory.sheep)
    np.testing.assert_array_equal(fast.trajectory.shepherds, ref.trajectory.shepherds)
    synchronous = simulate(*trial[:4], params.replace(update="synchronous"), record=True)
    assert not np.array_equal(synchronous.trajectory.sheep[1], fast.trajectory.sheep[1])


# --- FAT's target offset and scope -----------------------------------------------------------

HARNESS_TARGET = {"target_offset": 2.0, "target_scope": "all"}
HARNESS_FAT = Params(**HARNESS_TARGET)
# Shepherd at (0, -50), r' = 100: sheep A = (0, 0) is in range (|p - x_g| = 50 sqrt 2),
# sheep B = (-120, 0) is not (130 away) and farther from the goal (|(-170, -50)|).
TARGET_SHEEP = np.array([[0.0, 0.0], [-120.0, 0.0]])
TARGET_SHEPHERD = np.array([[0.0, -50.0]])
ONLY_CHASE = dict(d2=0.0, d3=0.0, d4=0.0)  # v_k = d1 phi(xi_k - q_k), d1 = 2.5


def _unit(x):
    x = np.asarray(x, float)
    return x / np.linalg.norm(x)


@pytest.mark.parametrize(
    "changes, target",
    [
        ({}, [0.0, 0.0]),  # the paper: the farthest in range, A
        ({"target_scope": "all"}, [-120.0, 0.0]),  # B
        ({"target_offset": 2.0}, [-math.sqrt(2), -math.sqrt(2)]),  # A + 2 phi(A - x_g)
        (
            {"target_offset": 2.0, "target_scope": "all"},
            np.array([-120.0, 0.0]) + 2 * _unit([-170.0, -50.0]),
        ),
    ],
)
@pytest.mark.parametrize("algorithm", ["fat", "fat_occ"])
def test_fat_target_by_hand(algorithm, changes, target):
    params = Params(**ONLY_CHASE, **changes)
    expected = 2.5 * _unit(np.asarray(target) - TARGET_SHEPHERD[0])
    prev = np.zeros((2, 2))
    for backend in (step, step_fast_py):
        v = backend(algorithm, TARGET_SHEEP, TARGET_SHEPHERD, prev, params)[3]
        np.testing.assert_allclose(v[0], expected, rtol=1e-14)


@pytest.mark.parametrize("algorithm", ["proposed", "ots", "ots_strombom"])
def test_other_algorithms_ignore_the_target_options(algorithm):
    prev = np.zeros((2, 2))
    for backend in (step, step_fast_py):
        plain = backend(algorithm, TARGET_SHEEP, TARGET_SHEPHERD, prev, Params())
        harness = backend(algorithm, TARGET_SHEEP, TARGET_SHEPHERD, prev, HARNESS_FAT)
        for a, b in zip(plain, harness, strict=True):
            np.testing.assert_array_equal(a, b)


def test_fat_occ_occlusion_still_acts_on_its_repulsion_only():
    """With scope "all" FAT-OCC's v_k2 still averages over the unoccluded sheep in range:
    without the chase term its move is the same for either scope."""
    _, sheep, shepherds, prev, _ = next(s for s in STATES if s[0] == "random N=50 M=10 R=30.0")
    no_chase = Params(d1=0.0)
    for backend in (step, step_fast_py):
        in_range = backend("fat_occ", sheep, shepherds, prev, no_chase)[3]
        everyone = backend("fat_occ", sheep, shepherds, prev, no_chase.replace(**HARNESS_TARGET))
        np.testing.assert_array_equal(everyone[3], in_range)


TARGET_CASES = ("random N=50", "random N=200 M=10", "coincident", "lattice", "some blind")
TARGET_STATES = [s for s in STATES if s[0].startswith(TARGET_CASES)]
TARGET_CHANGES = [HARNESS_TARGET, {"target_offset": 7.5}, {"target_scope": "all"}]


@pytest.mark.parametrize("algorithm", ["fat", "fat_occ"])
@pytest.mark.parametrize("changes", TARGET_CHANGES, ids=str)
@pytest.mark.parametrize("case", TARGET_STATES, ids=[s[0] for s in TARGET_STATES])
def test_one_step_with_the_target_options_is_bit_equal(algorithm, changes, case):
    _, sheep, shepherds, prev, params = case
    params = params.replace(**changes)
    expected = step(algorithm, sheep, shepherds, prev, params)
    actual = step_fast_py(algorithm, sheep, shepherds, prev, params)
    for name, a, e in zip(("sheep", "shepherds", "u", "v"), actual, expected, strict=True):
        np.testing.assert_array_equal(a, e, err_msg=name)


HARNESS = SMALL_TRIAL.replace(r_shepherd=60.0, **HARNESS_TARGET)


@pytest.mark.parametrize("algorithm", ["fat", "fat_occ"])
@pytest.mark.parametrize(
    "M, pattern, params",
    [
        (3, "bottom_left", HARNESS.replace(update="synchronous")),
        (4, "ring_top_right", HARNESS),
        (2, "ring_bottom_left", HARNESS.replace(noise_sigma=1.0, fault_count=1, fault_step=10)),
    ],
    ids=["synchronous", "harness", "harness-noise-fault"],
)
def test_whole_trials_with_the_target_options_are_bit_equal(algorithm, M, pattern, params):
    trial = (algorithm, M, pattern, 5, params)
    ref = simulate(*trial, record=True, backend="reference")
    fast = simulate(*trial, record=True, backend="fast")
    assert (fast.success, fast.steps, fast.path_length) == (ref.success, ref.steps, ref.path_length)
    np.testing.assert_array_equal(fast.trajectory.shepherds, ref.trajectory.shepherds)
    np.testing.assert_array_equal(fast.trajectory.sheep, ref.trajectory.sheep)


# --- the readings preset --------------------------------------------------------------------

READING_PARAMS = {  # reading -> (Params changes for FAT, placements)
    "paper": ({}, ["bottom_left", "top_right", "surrounding"]),
    "alignment": ({"alignment_sign": 1}, ["bottom_left", "top_right", "surrounding"]),
    "sequential": ({"update": "sequential"}, ["bottom_left", "top_right", "surrounding"]),
    "r60": ({"r_shepherd": 60.0}, ["bottom_left", "top_right", "surrounding"]),
    "fat_offset": (HARNESS_TARGET, ["bottom_left", "top_right", "surrounding"]),
    "rings": ({}, ["ring_bottom_left", "ring_top_right", "surrounding"]),
    "harness": (
        {"update": "sequential", "r_shepherd": 60.0, **HARNESS_TARGET},
        ["ring_bottom_left", "ring_top_right", "surrounding"],
    ),
}


def test_the_preset_sweeps_every_reading_algorithm_and_m():
    values = _preset_values(["readings"])
    assert values["reading"] == list(READING_PARAMS)
    assert values["algo"] == ["proposed", "fat", "fat_occ", "ots_strombom"]
    assert values["M"] == [1, 3, 5, 10] and values["n_seeds"] == [100]
    assert sorted(p.stem for p in (CONF_DIR / "reading").glob("*.yaml")) == sorted(READING_PARAMS)
    preflight(["-m", "+experiment=readings"])


@pytest.mark.parametrize("reading", READING_PARAMS)
def test_each_reading_changes_what_it_says_and_nothing_else(reading):
    changes, patterns = READING_PARAMS[reading]
    specs = trial_specs(cfg("algo=fat", f"reading={reading}", "n_seeds=1"))
    assert [s.pattern for s in specs] == patterns
    assert {s.params for s in specs} == {Params(alpha=0.0, **changes)}
    paper = {s.pattern: s.key for s in trial_specs(cfg("algo=proposed", "n_seeds=1"))}
    for spec in trial_specs(cfg("algo=proposed", f"reading={reading}", "n_seeds=1")):
        reused = (
            reading in ("paper", "fat_offset")
            or spec.pattern == "surrounding"
            and (reading == "rings")
        )
        assert (spec.key == paper.get(spec.pattern)) == reused, (reading, spec.pattern)


def test_readings_run_and_store_their_columns_through_the_cli(tmp_path):
    small = ["n_seeds=1", "world.max_steps=40", "M=2"]
    proc = run_cli(tmp_path, "-m", "reading=paper,harness", "algo=fat,proposed", *small)
    assert "fat M=2 reading=harness" in proc.stdout
    assert ran_counts(proc.stdout) == [3, 3, 3, 3]
    stored = table(tmp_path)
    harness = stored[stored["update"] == "sequential"]
    assert sorted(harness["pattern"].unique()) == READING_PARAMS["harness"][1]
    assert (harness["r_shepherd"] == 60.0).all()
    fat = harness[harness["algo"] == "fat"]
    assert (fat["target_offset"] == 2.0).all() and (fat["target_scope"] == "all").all()
    proposed = harness[harness["algo"] == "proposed"]
    assert (proposed["target_offset"] == 0.0).all()
    assert (proposed["target_scope"] == "in_range").all()
    plain = stored[stored["update"] == "synchronous"]
    assert len(plain) == 6 and (plain["ring_base_x"] == -50.0).all()
    again = run_cli(tmp_path, "-m", "reading=fat_offset", "algo=proposed", *small)
    assert ran_counts(again.stdout) == [0]
