"""One step of the whole world: the readable NumPy specification."""

from __future__ import annotations

import numpy as np

from shepherding.choices import check_trial
from shepherding.params import Params
from shepherding.sheep import sheep_moves, sheep_moves_in_turn
from shepherding.shepherds import shepherd_moves


def step(
    algorithm: str,
    sheep: np.ndarray,
    shepherds: np.ndarray,
    prev_sheep_move: np.ndarray,
    params: Params,
    present: np.ndarray | None = None,
    moving: np.ndarray | None = None,
    noise: np.ndarray | None = None,
):
    """Advance every agent from the state at t (Sections 2-3, all updates synchronous;
    with params.update "sequential", :func:`step_in_turn`).

    sheep [N, 2], shepherds [M, 2], prev_sheep_move [N, 2] = u(t-1) (zeros at t = 0).
    The robustness studies' state (defaults: the paper's model): present [M], shepherds
    in the world (a removed one is seen by no sheep and no shepherd); moving [M],
    shepherds that move (a failed one's v_k(t) = 0); noise [M, N + M, 2], this step's
    observation errors (:mod:`shepherding.sensing`), None for exact sensing.
    Returns (sheep(t+1), shepherds(t+1), u(t), v(t)).
    """
    check_trial(algorithm=algorithm)
    M = len(shepherds)
    present = np.ones(M, bool) if present is None else np.asarray(present, bool)
    moving = np.ones(M, bool) if moving is None else np.asarray(moving, bool)
    if params.update == "sequential":
        return step_in_turn(
            algorithm, sheep, shepherds, prev_sheep_move, params, present, moving, noise
        )
    sheep_move = sheep_moves(sheep, shepherds[present], prev_sheep_move, params)
    shepherd_move = shepherd_moves(algorithm, sheep, shepherds, params, present, noise)
    shepherd_move = np.where(moving[:, None], shepherd_move, 0.0)
    return sheep + sheep_move, shepherds + shepherd_move, sheep_move, shepherd_move


def step_in_turn(algorithm, sheep, shepherds, prev_sheep_move, params, present, moving, noise):
    """:func:`step` with sequential updates (the first author's harness): the sheep move one
    at a time in index order (:func:`shepherding.sheep.sheep_moves_in_turn`), then shepherd
    k = 0, 1, ..., M-1 in turn moves by v_k(t) computed from the world as it stands: the
    sheep at p(t+1), shepherds l < k already at q_l(t+1). Its observation errors are
    noise[k], as in a synchronous step; a failed one's v_k(t) = 0."""
    sheep, sheep_move = sheep_moves_in_turn(sheep, shepherds[present], prev_sheep_move, params)
    shepherds, shepherd_move = shepherds.copy(), np.zeros_like(shepherds)
    for k in range(len(shepherds)):
        if moving[k]:
            moves = shepherd_moves(algorithm, sheep, shepherds, params, present, noise)
            shepherd_move[k] = moves[k]
        shepherds[k] = shepherds[k] + shepherd_move[k]
    return sheep, shepherds, sheep_move, shepherd_move


def in_goal(sheep: np.ndarray, params: Params) -> np.ndarray:
    """Which sheep lie in the closed goal disc; shape [N]."""
    return np.linalg.norm(sheep - np.asarray(params.goal), axis=-1) <= params.goal_radius
