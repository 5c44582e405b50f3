"""Sheep movement, Section 2: p_i(t+1) = p_i(t) + sum_m c_m u_im(t), forces of Eq. (1).

Each term takes the pairwise offsets and recognition masks, so the four read like
the paper. Shapes: sheep [N, 2], shepherds [M, 2].
"""

from __future__ import annotations

import numpy as np

from shepherding.operators import masked_mean, neighbours, phi, psi
from shepherding.params import Params


def separation(offsets: np.ndarray, seen: np.ndarray, r_floor: float) -> np.ndarray:
    """u_i1 = -mean_{j in N_i} psi(p_j - p_i)."""
    return -masked_mean(psi(offsets, r_floor), seen)


def alignment(prev_moves: np.ndarray, seen: np.ndarray, sign: int) -> np.ndarray:
    """u_i2 = s * mean_{j in N_i} phi(u_j(t-1)); the paper prints s = -1."""
    headings = np.broadcast_to(phi(prev_moves)[None, :, :], seen.shape + (2,))
    return sign * masked_mean(headings, seen)


def cohesion(offsets: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """u_i3 = mean_{j in N_i} phi(p_j - p_i)."""
    return masked_mean(phi(offsets), seen)


def repulsion(shepherd_offsets: np.ndarray, seen: np.ndarray, r_floor: float) -> np.ndarray:
    """u_i4 = -mean_{l in M_i} psi(q_l - p_i)."""
    return -masked_mean(psi(shepherd_offsets, r_floor), seen)


def sheep_moves(
    sheep: np.ndarray,
    shepherds: np.ndarray,
    prev_moves: np.ndarray,
    params: Params,
    rows: slice | list[int] = slice(None),
) -> np.ndarray:
    """u_i(t) = c1 u_i1 + c2 u_i2 + c3 u_i3 + c4 u_i4 for every sheep (or only the sheep
    ``rows``); shape [N, 2] (or [len(rows), 2])."""
    offsets = sheep[None, :, :] - sheep[rows, None, :]  # [i, j] = p_j - p_i
    seen = neighbours(np.linalg.norm(offsets, axis=-1), params.r)
    to_shepherds = shepherds[None, :, :] - sheep[rows, None, :]  # [i, l] = q_l - p_i
    seen_shepherds = neighbours(np.linalg.norm(to_shepherds, axis=-1), params.r)
    return (
        params.c1 * separation(offsets, seen, params.r_floor)
        + params.c2 * alignment(prev_moves, seen, params.alignment_sign)
        + params.c3 * cohesion(offsets, seen)
        + params.c4 * repulsion(to_shepherds, seen_shepherds, params.r_floor)
    )


def sheep_moves_in_turn(
    sheep: np.ndarray, shepherds: np.ndarray, prev_moves: np.ndarray, params: Params
) -> tuple[np.ndarray, np.ndarray]:
    """Sequential updates (the first author's harness): sheep i = 0, 1, ..., N-1 in turn
    moves by u_i(t) computed from the flock as it stands, sheep j < i already at
    p_j(t+1) with their new move u_j(t) (alignment reads it), the others at p_j(t) with
    u_j(t-1); the shepherds stay at q(t). Returns (p(t+1), u(t)), both [N, 2]."""
    sheep, moves = sheep.copy(), prev_moves.copy()
    for i in range(len(sheep)):
        moves[i] = sheep_moves(sheep, shepherds, moves, params, rows=[i])[0]
        sheep[i] = sheep[i] + moves[i]
    return sheep, moves
