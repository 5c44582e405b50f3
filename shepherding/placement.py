"""Initial positions (Section 4.1) drawn from independent SeedSequence streams.

Common random numbers: the flock depends only on (seed, N, sheep_radius) and the
shepherds only on (seed, pattern, M, placement parameters), so every algorithm and
every gain setting sees the same flock for the same seed. Failures and sensing noise
draw from streams of their own, so turning them on leaves the starts unchanged.

The placements are one table, :data:`PLACEMENTS` (name -> :class:`Placement`): a new
pattern is its function, one row and its ``conf/pattern/<name>.yaml``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from shepherding.params import EXTENSION_DEFAULTS, Params
from shepherding.streams import SHEEP_STREAM, SHEPHERD_STREAM, stream

# The Params fields only the ring placements read: a trial of another placement is named
# and stored with them at their defaults (:func:`canonical`).
RING_FIELDS = ("ring_base_x", "ring_base_y", "ring_inner", "ring_outer")


def uniform_disc(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    """n points uniform over the area of the disc of ``radius`` at the origin; [n, 2]."""
    rho = radius * np.sqrt(rng.random(n))
    angle = 2 * np.pi * rng.random(n)
    return np.column_stack((rho * np.cos(angle), rho * np.sin(angle)))


def cluster(direction: float) -> Callable:
    """Shepherds uniform over the disc of radius placement_spread centred
    placement_distance * direction * (1, 1)/sqrt(2) (direction -1: bottom-left, +1:
    top-right of the flock)."""

    def place(M: int, rng: np.random.Generator, params: Params) -> np.ndarray:
        centre = direction * params.placement_distance * np.array([1.0, 1.0]) / np.sqrt(2)
        return centre + uniform_disc(rng, M, params.placement_spread)

    return place


def surrounding(M: int, rng: np.random.Generator, params: Params) -> np.ndarray:
    """Shepherd k at angle a0 + 2 pi k / M on the circle of radius placement_distance,
    a0 uniform, each moved uniformly within a disc of radius ring_jitter."""
    a0 = 2 * np.pi * rng.random()
    angles = a0 + 2 * np.pi * np.arange(M) / M
    ring = params.placement_distance * np.column_stack((np.cos(angles), np.sin(angles)))
    return ring + uniform_disc(rng, M, params.ring_jitter)


def turned(angle: np.ndarray, side: str) -> np.ndarray:
    """The harness's half ring (shepherding-public, model/shepherd.py): for "bottom_left"
    an angle in (-pi/4, 3pi/4) is turned by -pi, for "top_right" one below -pi/4 or above
    3pi/4 is; so bottom_left keeps the half facing (-1, -1), top_right the half facing
    (1, 1)."""
    angle = np.asarray(angle, dtype=float)
    if side == "bottom_left":
        turn = (angle > -0.25 * np.pi) & (angle < 0.75 * np.pi)
    else:
        turn = (angle < -0.25 * np.pi) | (angle > 0.75 * np.pi)
    return np.where(turn, angle - np.pi, angle)


def half_ring(side: str) -> Callable:
    """The first author's harness's placement: each shepherd at radius uniform by area in
    [ring_inner, ring_outer] (sqrt of a uniform draw in [inner^2, outer^2]) and angle
    uniform in (-pi, pi], :func:`turned` onto the ``side`` half, around the base point
    (ring_base_x, ring_base_y) for bottom_left and its mirror through the flock's centre
    (the origin) for top_right, so the two are mirror images like our clusters."""
    mirror = 1.0 if side == "bottom_left" else -1.0

    def place(M: int, rng: np.random.Generator, params: Params) -> np.ndarray:
        inner2, outer2 = params.ring_inner**2, params.ring_outer**2
        rho = np.sqrt(inner2 + (outer2 - inner2) * rng.random(M))
        angle = turned(np.pi - 2 * np.pi * rng.random(M), side)  # pi - [0, 2pi): (-pi, pi]
        base = mirror * np.array([params.ring_base_x, params.ring_base_y])
        return base + np.column_stack((rho * np.cos(angle), rho * np.sin(angle)))

    return place


@dataclass(frozen=True)
class Placement:
    """One placement pattern: how it places M shepherds from a stream and Params, the
    report's label, whether it is one of the paper's three (Section 4.1) and whether it
    reads RING_FIELDS."""

    name: str
    label: str
    place: Callable[[int, np.random.Generator, Params], np.ndarray]
    paper: bool
    ring: bool = False


# fmt: off
PLACEMENTS = {p.name: p for p in (
    Placement("bottom_left", "bottom-left", cluster(-1.0), paper=True),
    Placement("top_right", "top-right", cluster(1.0), paper=True),
    Placement("surrounding", "surrounding", surrounding, paper=True),
    Placement("ring_bottom_left", "ring bottom-left", half_ring("bottom_left"), False, True),
    Placement("ring_top_right", "ring top-right", half_ring("top_right"), False, True),
)}
# fmt: on


def placement(pattern: str) -> Placement:
    """The table's row for ``pattern``, or a one-line ValueError naming the known ones."""
    if pattern not in PLACEMENTS:
        raise ValueError(f"pattern={pattern!r} is not known: use one of {', '.join(PLACEMENTS)}")
    return PLACEMENTS[pattern]


def canonical(pattern: str, params: Params) -> Params:
    """``params`` with the ring fields at their defaults unless ``pattern`` reads them, so
    trials that differ only in what their placement does not read are one trial."""
    if placement(pattern).ring:
        return params
    changed = {
        n: EXTENSION_DEFAULTS[n] for n in RING_FIELDS if getattr(params, n) != EXTENSION_DEFAULTS[n]
    }
    return params.replace(**changed) if changed else params


def place_shepherds(pattern: str, M: int, rng: np.random.Generator, params: Params) -> np.ndarray:
    """Shepherd starts for ``pattern`` (a name of :data:`PLACEMENTS`); shape [M, 2]."""
    return placement(pattern).place(M, rng, params)


def initial_state(pattern: str, M: int, seed: int, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(sheep [N, 2], shepherds [M, 2]) at t = 0 for this trial."""
    from shepherding.choices import check_trial  # choices reads this module's table

    check_trial(pattern=pattern, M=M, seed=seed)
    sheep = _flock(seed, params.N, params.sheep_radius).copy()
    return sheep, _shepherds(pattern, M, seed, params).copy()


@functools.lru_cache(maxsize=1024)
def _flock(seed: int, N: int, sheep_radius: float) -> np.ndarray:
    """The flock at t = 0, which depends on these alone (read-only: callers copy it). A
    sweep's worker meets each seed's flock again in every job; drawing it took 25 us."""
    sheep = uniform_disc(stream(seed, SHEEP_STREAM), N, sheep_radius)
    sheep.flags.writeable = False
    return sheep


@functools.lru_cache(maxsize=16384)
def _shepherds(pattern: str, M: int, seed: int, params: Params) -> np.ndarray:
    """The shepherds at t = 0 (read-only: callers copy them). A sweep's worker meets each
    (pattern, M, seed) again for every algorithm, and Params hold only values, so equal
    Params place them alike; drawing them took 30 us warm and over 100 us after a trial.
    16,384 keeps a sweep of 100 seeds x 3 placements x many M and settings."""
    shepherds = place_shepherds(pattern, M, stream(seed, SHEPHERD_STREAM), params)
    shepherds.flags.writeable = False
    return shepherds
