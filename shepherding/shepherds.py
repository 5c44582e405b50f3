"""Shepherd movement, Section 3: q_k(t+1) = q_k(t) + sum_m d_m v_km(t).

The algorithms (:mod:`shepherding.algorithms`) differ only in the target xi_k (Eq. 3,
OTS's collecting point or a plug-in rule) and in which sheep v_k2 averages over.
Shapes: sheep [N, 2], shepherds [M, 2].
Each shepherd computes from its own view of the world (:mod:`shepherding.sensing`):
sheep [M, N, 2] and shepherds [M, M, 2], row k what shepherd k observes; functions that
take views also take plain [N, 2] / [M, 2] arrays, meaning everyone sees the truth.
"""

from __future__ import annotations

import numpy as np

from shepherding.algorithms import lookup
from shepherding.operators import masked_mean, neighbours, phi, psi
from shepherding.params import Params
from shepherding.sensing import views


def own_positions(shepherds: np.ndarray) -> np.ndarray:
    """Where each shepherd sees itself: the diagonal [k, k] of a view [M, M, 2]; [M, 2]."""
    if shepherds.ndim == 2:
        return shepherds
    index = np.arange(len(shepherds))
    return shepherds[index, index]


def nearer_target(
    sheep: np.ndarray, shepherds: np.ndarray, seen: np.ndarray, alpha: float, goal: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """xi_k = argmax_{j in N'_k} (|p_j - x_g| - alpha |p_j - q_k|), Eq. (3).

    sheep: [N, 2] or each shepherd's view [M, N, 2]; shepherds [M, 2]: where each sees
    itself. Lowest index on ties. Returns (targets [M, 2], has_target [M]); a shepherd
    that sees no sheep has no target.
    """
    sheep = np.broadcast_to(sheep, seen.shape + (2,))
    to_goal = np.linalg.norm(sheep - goal, axis=-1)
    to_shepherd = np.linalg.norm(sheep - shepherds[:, None, :], axis=-1)
    score = np.where(seen, to_goal - alpha * to_shepherd, -np.inf)
    return sheep[np.arange(len(seen)), np.argmax(score, axis=1)], seen.any(axis=1)


def ots_target(
    sheep: np.ndarray, goal: np.ndarray, params: Params, behind_farthest: bool
) -> np.ndarray:
    """Online target switching (Section 4.2.4): the one point for every shepherd, from
    a view of the whole flock (global knowledge; with noise, each shepherd's own view).

    pbar is the flock's centre, p# the sheep farthest from it (lowest index on ties).
    Gathered (|p# - pbar| <= R^ots): drive from pbar + d phi(pbar - x_g). Otherwise
    collect from pbar + d phi(p# - pbar) as the paper prints it, or, with
    ``behind_farthest``, from p# + d phi(p# - pbar) as in Strombom et al. (2014).
    """
    centre = sheep.mean(axis=0)
    farthest = sheep[np.argmax(np.linalg.norm(sheep - centre, axis=-1))]
    if np.linalg.norm(farthest - centre) <= params.ots_radius:
        return centre + params.ots_offset * phi(centre - goal)
    base = farthest if behind_farthest else centre
    return base + params.ots_offset * phi(farthest - centre)


def visible_under_occlusion(offsets: np.ndarray, seen: np.ndarray, theta: float) -> np.ndarray:
    """N'_k,occ of FAT-OCC (Section 4.2.3) for one shepherd.

    Visit the seen sheep nearest first (stable on ties) and keep one iff its bearing
    atan2(p_j - q_k) differs by more than theta (wrapped into [-pi, pi]) from that of
    every sheep already kept. offsets: [N, 2] = p_j - q_k; seen: [N]; returns [N] mask.
    """
    bearing = np.arctan2(offsets[:, 1], offsets[:, 0])
    distance = np.linalg.norm(offsets, axis=-1)
    kept = np.zeros_like(seen)
    for j in np.flatnonzero(seen)[np.argsort(distance[seen], kind="stable")]:
        gap = np.angle(np.exp(1j * (bearing[j] - bearing[kept])))
        if np.all(np.abs(gap) > theta):
            kept[j] = True
    return kept


def chase(targets: np.ndarray, has_target: np.ndarray, shepherds: np.ndarray) -> np.ndarray:
    """v_k1 = phi(xi_k - q_k); zero for a shepherd with no target."""
    return np.where(has_target[:, None], phi(targets - shepherds), 0.0)


def keep_distance(offsets: np.ndarray, seen: np.ndarray, r_floor: float) -> np.ndarray:
    """v_k2 = -mean_{j in N'_k} psi(p_j - q_k), Eq. (4)."""
    return -masked_mean(psi(offsets, r_floor), seen)


def away_from_goal(shepherds: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """v_k3 = -phi(x_g - q_k)."""
    return -phi(goal - shepherds)


def spread_out(
    shepherds: np.ndarray,
    goal: np.ndarray,
    r_shepherd: float,
    r_floor: float,
    present: np.ndarray | None = None,
) -> np.ndarray:
    """v_k4 = -|x_g - q_k| mean_{l in M'_k} psi(q_l - q_k).

    shepherds: [M, 2] or each one's view [M, M, 2]; present [M]: who is in the world
    (a removed shepherd is in no M'_k; default all).
    """
    own = own_positions(shepherds)
    offsets = np.broadcast_to(shepherds, (len(own),) * 2 + (2,)) - own[:, None, :]
    seen = neighbours(np.linalg.norm(offsets, axis=-1), r_shepherd)  # [k, l]: q_l - q_k
    if present is not None:
        seen &= present[None, :]
    weight = np.linalg.norm(goal - own, axis=-1, keepdims=True)
    return -weight * masked_mean(psi(offsets, r_floor), seen)


def shepherd_moves(
    algorithm,
    sheep: np.ndarray,
    shepherds: np.ndarray,
    params: Params,
    present: np.ndarray | None = None,
    noise: np.ndarray | None = None,
) -> np.ndarray:
    """v_k(t) = d1 v_k1 + d2 v_k2 + d3 v_k3 + d4 v_k4 for every shepherd; shape [M, 2].

    algorithm: a name or :class:`shepherding.algorithms.Algorithm`, whose target rule and
    v_k2 variant are used. Each shepherd computes from its own view
    (:func:`shepherding.sensing.views` of ``noise``, [M, N + M, 2] or None for exact
    sensing); present [M]: shepherds in the world.
    """
    rule = lookup(algorithm)
    goal = np.asarray(params.goal)
    sheep_seen, shepherds_seen = views(sheep, shepherds, noise)
    own = own_positions(shepherds_seen)
    offsets = sheep_seen - own[:, None, :]  # [k, j] = p_j - q_k as shepherd k sees it
    seen = neighbours(np.linalg.norm(offsets, axis=-1), params.r_shepherd)
    targets, has_target = shepherd_targets(
        rule, sheep_seen, shepherds_seen, own, seen, params, present
    )
    repelled_by = seen
    if rule.occluded_repulsion:
        repelled_by = np.array(
            [
                visible_under_occlusion(o, s, params.theta)
                for o, s in zip(offsets, seen, strict=True)
            ]
        ).reshape(seen.shape)
    return (
        params.d1 * chase(targets, has_target, own)
        + params.d2 * keep_distance(offsets, repelled_by, params.r_floor)
        + params.d3 * away_from_goal(own, goal)
        + params.d4 * spread_out(shepherds_seen, goal, params.r_shepherd, params.r_floor, present)
    )


def shepherd_targets(rule, sheep_seen, shepherds_seen, own, seen, params: Params, present=None):
    """(xi_k [M, 2], has_target [M]) by ``rule``'s target rule: Eq. (3) scored over N'_k
    (alpha if the rule is weighted, else 0), OTS's point (as printed, or behind the
    straggler), or a plug-in; from each shepherd's view (own [M, 2], seen [M, N]).
    FAT and FAT-OCC (``rule.farthest``) score over all sheep with target_scope "all" and
    aim target_offset behind the chosen sheep p, at p + offset phi(p - x_g)."""
    goal = np.asarray(params.goal)
    if rule.target in ("ots_printed", "ots_behind"):
        behind = rule.target == "ots_behind"
        targets = np.array([ots_target(view, goal, params, behind) for view in sheep_seen])
        return targets, np.ones(len(own), bool)
    if rule.target == "plugin":
        return plugin_targets(rule, sheep_seen, shepherds_seen, seen, params, present)
    alpha = params.alpha if rule.weighted else 0.0
    if rule.farthest and params.target_scope == "all":
        seen = np.ones_like(seen)  # the farthest of all sheep, not only those in range
    targets, has_target = nearer_target(sheep_seen, own, seen, alpha, goal)
    if rule.farthest and params.target_offset != 0:
        targets = targets + params.target_offset * phi(targets - goal)  # p + o phi(p - x_g)
    return targets, has_target


class RuleError(ValueError):
    """A plug-in target rule failed or returned something other than a finite point."""


def plugin_targets(rule, sheep_seen, shepherds_seen, seen, params, present=None):
    """Each shepherd's target from a plug-in rule (:func:`shepherding.algorithms.plugin`):
    (targets [M, 2], has_target [M]). A rule that raises or returns anything but None
    or a finite point [2] raises RuleError saying what was wrong."""
    own = own_positions(shepherds_seen)
    M = len(own)
    others = np.broadcast_to(shepherds_seen, (M, M, 2))
    near = neighbours(np.linalg.norm(others - own[:, None, :], axis=-1), params.r_shepherd)
    if present is not None:
        near &= present[None, :]
    goal = np.asarray(params.goal)
    targets, has_target = np.zeros((M, 2)), np.zeros(M, bool)
    for k in range(M):
        args = (sheep_seen[k][seen[k]], others[k][near[k]], own[k].copy(), goal.copy(), params)
        try:
            returned = rule.rule(*args)
        except Exception as err:  # the user's code: report whatever it raised
            raise RuleError(f"shepherd {k}: raised {type(err).__name__}: {err}") from err
        if returned is None:
            continue
        point = _as_point(returned)
        if point is None:
            wrong = _describe(returned)
            raise RuleError(f"shepherd {k}: returned {wrong}, need a point [2] or None")
        if not np.all(np.isfinite(point)):
            raise RuleError(f"shepherd {k}: returned the non-finite point {point.tolist()}")
        targets[k], has_target[k] = point, True
    return targets, has_target


def _as_point(value) -> np.ndarray | None:
    """``value`` as a float [2], or None if it is not one."""
    try:
        point = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    return point if point.shape == (2,) else None


def _describe(value) -> str:
    try:
        return f"an array of shape {np.shape(value)}"
    except ValueError:
        return repr(value)[:60]
