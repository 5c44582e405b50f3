"""Initial positions (Section 4.1) drawn from independent SeedSequence streams.

Common random numbers: the flock depends only on (seed, N, sheep_radius) and the
shepherds only on (seed, pattern, M, placement parameters), so every algorithm and
every gain setting sees the same flock for the same seed. Failures and sensing noise
draw from streams of their own, so turning them on leaves the starts unchanged.
"""

from __future__ import annotations

import numpy as np

from shepherding.choices import PATTERNS, check_trial
from shepherding.params import Params
from shepherding.streams import SHEEP_STREAM, SHEPHERD_STREAM, stream

# The clustered patterns: the side of the origin their centre lies on, along (1, 1).
CLUSTER_DIRECTIONS = {"bottom_left": -1.0, "top_right": 1.0}


def uniform_disc(rng: np.random.Generator, n: int, radius: float) -> np.ndarray:
    """n points uniform over the area of the disc of ``radius`` at the origin; [n, 2]."""
    rho = radius * np.sqrt(rng.random(n))
    angle = 2 * np.pi * rng.random(n)
    return np.column_stack((rho * np.cos(angle), rho * np.sin(angle)))


def place_shepherds(pattern: str, M: int, rng: np.random.Generator, params: Params) -> np.ndarray:
    """Shepherd starts for ``pattern``; shape [M, 2].

    bottom_left / top_right: each uniform over the disc of radius placement_spread
    centred placement_distance * (-1, -1)/sqrt(2) or (1, 1)/sqrt(2). surrounding: shepherd
    k at angle a0 + 2 pi k / M on the circle of radius placement_distance, a0 uniform,
    each moved uniformly within a disc of radius ring_jitter.
    """
    if pattern == "surrounding":
        a0 = 2 * np.pi * rng.random()
        angles = a0 + 2 * np.pi * np.arange(M) / M
        ring = params.placement_distance * np.column_stack((np.cos(angles), np.sin(angles)))
        return ring + uniform_disc(rng, M, params.ring_jitter)
    if pattern not in CLUSTER_DIRECTIONS:
        raise ValueError(f"pattern={pattern!r} is not known: use one of {', '.join(PATTERNS)}")
    direction = CLUSTER_DIRECTIONS[pattern]
    centre = direction * params.placement_distance * np.array([1.0, 1.0]) / np.sqrt(2)
    return centre + uniform_disc(rng, M, params.placement_spread)


def initial_state(pattern: str, M: int, seed: int, params: Params) -> tuple[np.ndarray, np.ndarray]:
    """(sheep [N, 2], shepherds [M, 2]) at t = 0 for this trial."""
    check_trial(pattern=pattern, M=M, seed=seed)
    sheep = uniform_disc(stream(seed, SHEEP_STREAM), params.N, params.sheep_radius)
    return sheep, place_shepherds(pattern, M, stream(seed, SHEPHERD_STREAM), params)
