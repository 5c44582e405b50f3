"""Noisy sensing (robustness study): what each shepherd observes of the world.

Section 2: shepherd k detects p_j - x_g for the sheep and q_l - x_g for the shepherds,
itself included (l in {k} and M'_k), and derives every relative position from those,
e.g. p_j - q_k = (p_j - x_g) - (q_k - x_g). With noise it observes each with an
independent error of N(0, noise_sigma^2) per coordinate, drawn afresh every step, and
uses only its observations: its recognition sets N'_k, M'_k, its target (OTS's global
view included), v_k1..v_k4 and the goal weight of v_k4 all come from them; it moves from
where it truly is. The goal x_g is known exactly, so observing p_j - x_g + e equals
observing p_j + e; we add the error to the position. The sheep sense exactly.

Step t's errors are ``noise[k, j]`` for sheep j and ``noise[k, N + l]`` for shepherd l:
the t-th [M, N + M, 2] block of the trial's noise stream, times noise_sigma. The draws
do not depend on who fails, so failures and noise combine with common random numbers.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from shepherding.streams import NOISE_STREAM, stream

FIRST_BLOCK_STEPS = 32  # steps in the first block; each next one doubles
MAX_BLOCK_VALUES = 1 << 19  # values per block at most (4 MiB of float64)


def noise_blocks(seed: int, N: int, M: int, sigma: float) -> Iterator[np.ndarray]:
    """Consecutive blocks [n, M, N + M, 2] of the observation errors of steps 0, 1, ...

    The blocks grow from FIRST_BLOCK_STEPS steps up to MAX_BLOCK_VALUES values, so a
    trial that ends early draws little and N = 1000 stays within a few MiB. The values do
    not depend on the block sizes (the generator fills them in order); endless.
    """
    rng = stream(seed, NOISE_STREAM)
    per_step = M * (N + M) * 2
    cap = max(1, MAX_BLOCK_VALUES // per_step)
    size = FIRST_BLOCK_STEPS
    while True:
        n = min(size, cap)
        yield sigma * rng.standard_normal((n, M, N + M, 2))
        size *= 2


def views(
    sheep: np.ndarray, shepherds: np.ndarray, noise: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(sheep as each shepherd sees them [M, N, 2], shepherds as each sees them [M, M, 2]).

    [k, j]: what shepherd k observes of agent j; its own position is shepherds' [k, k].
    Without noise every shepherd sees the true positions (read-only broadcasts).
    """
    M, N = len(shepherds), len(sheep)
    if noise is None:
        return np.broadcast_to(sheep, (M, N, 2)), np.broadcast_to(shepherds, (M, M, 2))
    return sheep[None, :, :] + noise[:, :N], shepherds[None, :, :] + noise[:, N:]
