"""A trial's independent random streams: one SeedSequence child per purpose.

The slots are fixed forever (changing one changes every stored trial): the flock (0), the
shepherds' starts (1), which shepherds fail (2, :mod:`shepherding.faults`) and the
shepherds' observation noise (3, :mod:`shepherding.sensing`). Separate streams give
common random numbers: every algorithm and gain setting sees the same flock for the same
seed, and turning failures or noise on leaves the starts unchanged.
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.random.bit_generator import ISeedSequence

SHEEP_STREAM, SHEPHERD_STREAM, FAULT_STREAM, NOISE_STREAM = 0, 1, 2, 3


def stream(seed: int, slot: int) -> np.random.Generator:
    """The trial's random stream number ``slot`` (independent of all others): PCG64
    seeded by ``SeedSequence(seed, spawn_key=(slot,))``, as ``np.random.default_rng``
    would be."""
    return np.random.Generator(np.random.PCG64(_SeedWords(_seed_words(seed, slot))))


@functools.lru_cache(maxsize=4096)
def _seed_words(seed: int, slot: int) -> np.ndarray:
    """The four words PCG64 takes from the stream's SeedSequence. Hashing the seed into
    them took 20 us, a tenth of a trial's Python; a worker meets each seed's flock and
    shepherd streams again in every job of a sweep, so they are kept."""
    words = np.random.SeedSequence(seed, spawn_key=(slot,)).generate_state(4, np.uint64)
    words.flags.writeable = False
    return words


class _SeedWords(ISeedSequence):
    """A SeedSequence's state words, handed to a bit generator as the sequence would."""

    def __init__(self, words: np.ndarray) -> None:
        self.words = words

    def generate_state(self, n_words: int, dtype=np.uint32) -> np.ndarray:
        if n_words != len(self.words) or np.dtype(dtype) != np.uint64:
            raise ValueError(f"only {len(self.words)} uint64 words are kept, not {n_words} {dtype}")
        return self.words.copy()
