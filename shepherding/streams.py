"""A trial's independent random streams: one SeedSequence child per purpose.

The slots are fixed forever (changing one changes every stored trial): the flock (0), the
shepherds' starts (1), which shepherds fail (2, :mod:`shepherding.faults`) and the
shepherds' observation noise (3, :mod:`shepherding.sensing`). Separate streams give
common random numbers: every algorithm and gain setting sees the same flock for the same
seed, and turning failures or noise on leaves the starts unchanged.
"""

from __future__ import annotations

import numpy as np

SHEEP_STREAM, SHEPHERD_STREAM, FAULT_STREAM, NOISE_STREAM = 0, 1, 2, 3


def stream(seed: int, slot: int) -> np.random.Generator:
    """The trial's random stream number ``slot`` (independent of all others)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(slot,)))
