"""The compiled fast path: the trial loop of the NumPy reference, in numba.

Every term uses the reference's formula and is summed in the reference's order (over
neighbours in increasing index), and with the same operations (``|x|^3`` as ``|x| |x| |x|``,
as in the reference), so one step equals :func:`shepherding.step` bit for bit, FAT-OCC's
bearing test aside (see :func:`occlusion_visible`). Compiled with ``cache=True``,
without fastmath or threads, so a trial is bit-for-bit repeatable, and without numba's
reference counting (:func:`shepherding.kernel_cache.kernel_jit`).

Layout: :func:`sheep_moves`, :func:`shepherd_moves` (per shepherd: :func:`observe` its
noisy view, :func:`_prepare` and :func:`_target`, FAT-OCC's :func:`occlusion_visible`,
its bearing bins in :mod:`shepherding.kernel_bearing`),
:func:`advance` (one synchronous step in place; with params.update "sequential" the
harness's in-turn step, :func:`_advance_in_turn`, on paths of its own: the synchronous
ones are untouched) and :func:`run_steps` (the loop over a range of steps;
:func:`run_steps_in_turn` with sequential updates, compiled only when used);
:func:`simulate_fast` is what ``simulate`` calls. The robustness studies travel as
masks (present [M]: in the world; moving [M]: not failed) and as blocks of observation
noise drawn in NumPy (:mod:`shepherding.sensing`), so both back ends add the very same
numbers; without noise the kernel is handed no block at all.
The per-shepherd helpers are inlined (``inline="always"``), and so are
:func:`shepherd_moves` and :func:`count_in_goal` into the step: with numba's reference
counting, at M = 10 the calls cost more than the work, and the two took 2-4 % of a
step at N = 50, M = 1. Parameters travel as one float64 array with a slot per name in
MODEL_FIELDS; the algorithm as a small tuple of ints from its row's fields
(RULE_FIELDS, :mod:`shepherding.algorithms`), never as a name. Equation numbers are the
paper's as typeset: (1) the sheep forces, (3) the target rule, (4) v_k2.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from shepherding.algorithms import TARGET_RULES, lookup
from shepherding.choices import check_trial
from shepherding.kernel_bearing import (
    BINNED_FROM,
    MASKED_UP_TO,
    bearing_bins,
    bin_count,
    reference_gap,
    visible_by_bins,
    visible_by_masks,
)
from shepherding.kernel_cache import kernel_jit
from shepherding.kernel_grid import grid_work, neighbour_sums
from shepherding.kernel_work import fresh_work
from shepherding.params import TARGET_SCOPES, UPDATES, Params
from shepherding.results import SimulationResult, Trajectory

# The model array pack_model makes: one slot per name, a Params field each (the goal
# takes two). Every other Params field is read on the Python side only (PYTHON_ONLY).
MODEL_FIELDS = (
    "c1",
    "c2",
    "c3",
    "c4",
    "r",
    "goal_x",
    "goal_y",
    "goal_radius",
    "r_floor",
    "d1",
    "d2",
    "d3",
    "d4",
    "r_shepherd",
    "alpha",
    "theta",
    "ots_radius",
    "ots_offset",
    "alignment_sign",
    "update",
    "target_offset",
    "target_scope",
)
# N is the sheep array's length; max_steps the loop's bound; the rest place the agents
# (:mod:`shepherding.placement`) or become masks and noise blocks before the kernel runs.
PYTHON_ONLY = (
    "N",
    "max_steps",
    "sheep_radius",
    "placement_distance",
    "placement_spread",
    "ring_jitter",
    "fault_count",
    "fault_step",
    "fault_mode",
    "noise_sigma",
    "ring_base_x",
    "ring_base_y",
    "ring_inner",
    "ring_outer",
)
# The text fields, packed as the position of their value in the tuple of allowed ones.
CODED = {"update": UPDATES, "target_scope": TARGET_SCOPES}
_slot = MODEL_FIELDS.index
C1, C2, C3, C4, R = _slot("c1"), _slot("c2"), _slot("c3"), _slot("c4"), _slot("r")
GOAL_X, GOAL_Y, GOAL_RADIUS = _slot("goal_x"), _slot("goal_y"), _slot("goal_radius")
R_FLOOR, R_SHEPHERD = _slot("r_floor"), _slot("r_shepherd")
D1, D2, D3, D4 = _slot("d1"), _slot("d2"), _slot("d3"), _slot("d4")
ALPHA, THETA, ALIGNMENT_SIGN = _slot("alpha"), _slot("theta"), _slot("alignment_sign")
OTS_RADIUS, OTS_OFFSET = _slot("ots_radius"), _slot("ots_offset")
UPDATE, SEQUENTIAL = _slot("update"), UPDATES.index("sequential")
TARGET_OFFSET, TARGET_SCOPE = _slot("target_offset"), _slot("target_scope")
ALL_SHEEP = TARGET_SCOPES.index("all")

# The rule tuple rule_codes makes from an Algorithm row, which the kernel branches on:
# its target rule (a position in TARGET_RULES) and two flags.
RULE_FIELDS = ("target", "weighted", "occluded_repulsion")
TARGET, WEIGHTED, OCCLUDED = (RULE_FIELDS.index(f) for f in RULE_FIELDS)
OTS, OTS_BEHIND = TARGET_RULES.index("ots_printed"), TARGET_RULES.index("ots_behind")

# Squared distances this far above r^2 are certainly outside the open disc of radius r,
# so the exact test on sqrt(d2) is skipped for them (a shortcut, never a change of set).
_REACH_MARGIN = 1.0 + 1e-9
# Occlusion tests whose cosine lies within this of cos(theta) (a bearing gap within
# about 1e-9 / sin(theta) of theta) are decided by the reference's own atan2 formula.
_GAP_GUARD = 1e-9


def pack_model(params: Params) -> np.ndarray:
    """The model array [len(MODEL_FIELDS)] the kernel reads, from ``params``."""
    values = params.as_dict()
    values["goal_x"], values["goal_y"] = values.pop("goal")
    values |= {name: allowed.index(values[name]) for name, allowed in CODED.items()}
    return np.array([values[name] for name in MODEL_FIELDS], dtype=np.float64)


def rule_codes(algorithm) -> tuple[int, ...]:
    """The rule (one int per RULE_FIELDS name) of an algorithm the fast path can run."""
    row = lookup(algorithm)
    if "fast" not in row.backends:
        raise ValueError(f"algorithm {row.name} runs on the reference back end only")
    codes = {name: int(getattr(row, name)) for name in RULE_FIELDS if name != "target"}
    codes["target"] = TARGET_RULES.index(row.target)
    return tuple(codes[name] for name in RULE_FIELDS)


# --------------------------------------------------------------------------- operators


@kernel_jit
def _phi(x, y):
    """phi(x) = x / |x|, phi(0) = 0 (Section 2)."""
    norm = math.sqrt(x * x + y * y)
    inside = norm > 0.0  # two selects, not a branch: loops of phi vectorise
    return (x / norm if inside else 0.0), (y / norm if inside else 0.0)


@kernel_jit
def _psi_scale(norm, r_floor):
    """Denominator of the modified psi (Section 4.1): |x|^3 if |x| >= r_floor, else
    |x| r_floor^2; the caller skips |x| = 0, where psi is 0."""
    if norm >= r_floor:
        return norm * norm * norm
    return norm * (r_floor * r_floor)


@kernel_jit
def _mean(total, count):
    """total / count, or 0 for an empty set (the paper's rule after Eq. 1). One
    expression, which LLVM makes a select: loops of means vectorise."""
    return total / count if count > 0 else 0.0


@kernel_jit
def _numpy_sum(values, n):
    """sum(values[:n]) in NumPy's pairwise order, so path lengths match the reference."""
    if n < 8:
        total = 0.0
        for i in range(n):
            total += values[i]
        return total
    if n <= 128:
        r0, r1, r2, r3 = values[0], values[1], values[2], values[3]
        r4, r5, r6, r7 = values[4], values[5], values[6], values[7]
        i = 8
        while i < n - n % 8:
            r0 += values[i]
            r1 += values[i + 1]
            r2 += values[i + 2]
            r3 += values[i + 3]
            r4 += values[i + 4]
            r5 += values[i + 5]
            r6 += values[i + 6]
            r7 += values[i + 7]
            i += 8
        total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            total += values[i]
            i += 1
        return total
    half = n // 2
    half -= half % 8
    return _numpy_sum(values[:half], half) + _numpy_sum(values[half:], n - half)


# --------------------------------------------------------------------------- sheep


def sheep_work(N, M):
    """Scratch for sheep_moves: (heading, separation, alignment, cohesion, repulsion
    sums [N, 2], neighbour counts [N], shepherd counts [N], the neighbour grid, the
    sheep-shepherd distances [M, N]). Allocated by NumPy, as every scratch here: numba's
    own allocation code, with its error messages, took 5 s of a cold compile."""
    return (
        np.empty((N, 2)),
        np.empty((N, 2)),
        np.empty((N, 2)),
        np.empty((N, 2)),
        np.empty((N, 2)),
        np.empty(N, np.int64),
        np.empty(N, np.int64),
        grid_work(N),
        np.empty((M, N)),
    )


@kernel_jit(inline="always")
def _flat(points):
    """points [n, 2] (C order) as one array [2 n]: x0, y0, x1, y1, ... A loop reading
    flat[2 j] and flat[2 j + 1] vectorises with plain loads; read as points[j, 0], whose
    row length is a run-time value to LLVM, it gathers, at twice the cost."""
    return points.reshape(2 * points.shape[0])


@kernel_jit
def sheep_shepherd_distances(sheep, shepherds, table):
    """table[k, j] = |p_j - q_k| [M, N]: the pairs behind both M_i (within r) and
    N'_k (within r'), computed once a step for both (|q - p| and |p - q| are the same
    bits). The loop has no branch, so its square roots vectorise."""
    flat = _flat(sheep)
    for k in range(shepherds.shape[0]):
        qx, qy = shepherds[k, 0], shepherds[k, 1]
        row = table[k]
        for j in range(sheep.shape[0]):
            dx, dy = flat[2 * j] - qx, flat[2 * j + 1] - qy
            row[j] = math.sqrt(dx * dx + dy * dy)


@kernel_jit
def sheep_moves(sheep, shepherds, present, prev_move, model, move, work):
    """u_i(t) = c1 u_i1 + c2 u_i2 + c3 u_i3 + c4 u_i4 (Section 2, Eq. 1) into move [N, 2].

    sheep [N, 2], shepherds [M, 2] of which the sheep see only those ``present`` [M],
    prev_move [N, 2] = u(t-1). Each pair of sheep is visited once (i < j); its terms
    reach sheep i and j in increasing partner index, the reference's order, and
    psi(-x) = -psi(x) exactly (:func:`shepherding.kernel_grid.neighbour_sums`, from
    GRID_MIN_N sheep on with a grid).
    work: from sheep_work(N, M); its distance table is left holding
    :func:`sheep_shepherd_distances` of these positions, for the shepherds' N'_k.
    """
    heading, sep, ali, coh, rep, count, rep_count, grid, to_shepherds = work
    N, M = sheep.shape[0], shepherds.shape[0]
    r, r_floor, sign = model[R], model[R_FLOOR], model[ALIGNMENT_SIGN]
    reach2 = r * r * _REACH_MARGIN
    prev, head = _flat(prev_move), _flat(heading)
    for i in range(N):  # no branch (phi's test is a select): the quotients vectorise
        head[2 * i], head[2 * i + 1] = _phi(prev[2 * i], prev[2 * i + 1])
    for i in range(N):
        rep[i, 0], rep[i, 1], rep_count[i] = 0.0, 0.0, 0  # the pair sums: written in full
    neighbour_sums(sheep, heading, r, r_floor, reach2, sep, ali, coh, count, grid)
    sheep_shepherd_distances(sheep, shepherds, to_shepherds)
    for ell in range(M):  # ell increasing for every sheep: the reference's order
        if not present[ell]:
            continue
        qx, qy, row = shepherds[ell, 0], shepherds[ell, 1], to_shepherds[ell]
        close = 0
        for i in range(N):  # a count without a branch (it vectorises): in a replayed
            close += row[i] < r  # trial 0.48 (N = 50) and 0.53 (N = 200) of the rows had none
        if close == 0:
            continue
        for i in range(N):
            d = row[i]
            if 0.0 < d < r:  # M_i(t)
                dx, dy = qx - sheep[i, 0], qy - sheep[i, 1]
                scale = _psi_scale(d, r_floor)
                rep[i, 0] += dx / scale
                rep[i, 1] += dy / scale
                rep_count[i] += 1
    c1, c2, c3, c4 = model[C1], model[C2], model[C3], model[C4]
    sums = _flat(sep), _flat(ali), _flat(coh), _flat(rep)
    out = _flat(move)
    for a in range(2 * N):  # x and y of sheep a // 2; no branch: the quotients vectorise
        n, nl = count[a >> 1], rep_count[a >> 1]
        u1 = -_mean(sums[0][a], n)
        u2 = sign * _mean(sums[1][a], n)
        u3 = _mean(sums[2][a], n)
        u4 = -_mean(sums[3][a], nl)
        out[a] = c1 * u1 + c2 * u2 + c3 * u3 + c4 * u4


# --------------------------------------------------------------------------- shepherds


def shepherd_work(N, M=1):
    """Scratch for the shepherd functions of M shepherds: [N] each (to_goal, seen (for
    callers listing N'_k; FAT-OCC's sort uses it as scratch), distance, and for FAT-OCC
    unit offsets x (first the target's scores), unit offsets y (with unit offsets x,
    every rule's psi terms of v_k2), kept list, kept flags), FAT-OCC's bearing bins
    (bearing_bins()), then every shepherd's own sheep by distance [M, N], kept from step
    to step so that each step's sort starts nearly sorted."""
    by_distance = np.empty((M, N), np.int64)
    by_distance[:] = np.arange(N)
    return (
        np.empty(N),
        np.empty(N, np.int64),
        np.empty(N),
        np.empty(N + 8),  # 8 slots to spare for visible_by_masks's passes
        np.empty(N + 8),
        np.empty(N, np.int64),
        np.zeros(N, np.bool_),  # read by every rule's v_k2, so never left unset
        bearing_bins(),
        by_distance,
    )


@kernel_jit(inline="always")
def _distances_from(sheep, qx, qy, distance):
    """distance[j] = |p_j - q| for every sheep of a view (a loop that vectorises)."""
    flat = _flat(sheep)
    for j in range(sheep.shape[0]):
        dx, dy = flat[2 * j] - qx, flat[2 * j + 1] - qy
        distance[j] = math.sqrt(dx * dx + dy * dy)


def view_work(N, M):
    """Scratch for one shepherd's noisy view: (sheep [N, 2], shepherds [M, 2])."""
    return np.empty((N, 2)), np.empty((M, 2))


@kernel_jit
def _ots_point(sheep, model, behind_farthest):
    """OTS's xi^ots (Section 4.2.4): pbar + d phi(pbar - x_g) when gathered
    (|p# - pbar| <= R^ots), else pbar + d phi(p# - pbar), or from p# with
    ``behind_farthest`` (Strombom et al. 2014). p#: lowest index on ties."""
    N = sheep.shape[0]
    sx, sy = 0.0, 0.0
    for i in range(N):
        sx += sheep[i, 0]
        sy += sheep[i, 1]
    cx, cy = sx / N, sy / N
    far, far_d = 0, -math.inf
    for i in range(N):
        dx, dy = sheep[i, 0] - cx, sheep[i, 1] - cy
        d = math.sqrt(dx * dx + dy * dy)
        if d > far_d:
            far, far_d = i, d
    offset = model[OTS_OFFSET]
    if far_d <= model[OTS_RADIUS]:
        ux, uy = _phi(cx - model[GOAL_X], cy - model[GOAL_Y])
        return cx + offset * ux, cy + offset * uy
    fx, fy = sheep[far, 0], sheep[far, 1]
    ux, uy = _phi(fx - cx, fy - cy)
    if behind_farthest:
        return fx + offset * ux, fy + offset * uy
    return cx + offset * ux, cy + offset * uy


@kernel_jit
def _prepare(rule, sheep, model, to_goal):
    """What every shepherd sharing one view of the sheep needs for its target: OTS's
    point (returned), else |p_j - x_g| into to_goal [N] (and (0, 0) returned)."""
    if rule[TARGET] == OTS or rule[TARGET] == OTS_BEHIND:
        return _ots_point(sheep, model, rule[TARGET] == OTS_BEHIND)
    _distances_from(sheep, model[GOAL_X], model[GOAL_Y], to_goal)
    return 0.0, 0.0


@kernel_jit(inline="always")
def _target(rule, sheep, qx, qy, point, model, work, distance):
    """xi_k of the shepherd at (qx, qy): (x, y, has_target), given :func:`_prepare`'s
    point and to_goal (work[0]) for this view of the sheep, and distance[j] = |p_j - q_k|.

    proposed / fat / fat_occ: argmax over N'_k(t) of |p_j - x_g| - alpha |p_j - q_k|,
    Eq. (3), with alpha = 0 for FAT; lowest index on ties; no target if N'_k is empty.
    FAT / FAT-OCC: over every sheep with target_scope "all", aiming target_offset behind
    the chosen p_j, at p_j + offset phi(p_j - x_g).
    ots / ots_strombom: the one collecting or driving point.
    """
    if rule[TARGET] == OTS or rule[TARGET] == OTS_BEHIND:
        return point[0], point[1], True
    alpha = model[ALPHA] if rule[WEIGHTED] else 0.0
    farthest = not rule[WEIGHTED]  # FAT, FAT-OCC: they read target_scope and target_offset
    everyone = farthest and model[TARGET_SCOPE] == ALL_SHEEP
    r_shepherd, to_goal = model[R_SHEPHERD], work[0]
    score = work[3]  # FAT-OCC's unit offsets, free till v_k2
    for j in range(sheep.shape[0]):  # no branch: a loop that vectorises
        d = distance[j]
        member = everyone | ((0.0 < d) & (d < r_shepherd))  # N'_k(t), or every sheep
        score[j] = to_goal[j] - alpha * d if member else -math.inf  # -inf is never chosen
    best, best_score = -1, -math.inf
    for j in range(sheep.shape[0]):  # the first maximum (branching on the few new ones)
        if score[j] > best_score:
            best, best_score = j, score[j]
    chosen = max(best, 0)
    tx, ty = sheep[chosen, 0], sheep[chosen, 1]
    offset = model[TARGET_OFFSET] if farthest else 0.0
    if offset != 0.0:  # p + offset phi(p - x_g)
        ux, uy = _phi(tx - model[GOAL_X], ty - model[GOAL_Y])
        tx, ty = tx + offset * ux, ty + offset * uy
    return tx, ty, best >= 0


@kernel_jit(inline="always")
def _sort_key(distance, j):
    d = distance[j]
    return d if d <= math.inf else math.inf  # NaN counts as +inf


@kernel_jit
def _sort_by_distance(order, distance, keys, buckets, spare):
    """Sort the permutation order [N] by (distance[j], j), a NaN counting as +inf: the
    unique order NumPy's stable argsort gives, whatever order it starts in. An
    insertion sort, about linear from the last step's order (sheep move little in a
    step); past 8 N moves (a fresh or shuffled start, or a large flock, whose sheep
    pass each other in distance every step) the sheep are put in order of distance
    bucket (:func:`_bucket_by_distance`), which leaves the insertion sort only the
    sheep sharing a bucket, and past 8 N moves of that a heapsort. (A first limit of
    2 N made N = 50 slower: its sorts often need a few N moves.) keys [N] (float),
    buckets [N] and spare [N] (int): scratch."""
    N = order.shape[0]
    if _insertion_sort(order, distance, keys, spare, 8 * N):
        return
    _bucket_by_distance(order, distance, keys, buckets, spare)
    if not _insertion_sort(order, distance, keys, spare, 8 * N):
        _heap_sort(keys[:N], order)


@kernel_jit(inline="always")
def _insertion_sort(order, distance, keys, moved, limit):
    """Insertion-sort order [N] by (distance[j], j) on the keys gathered in its order
    into keys [N] (so the inner loop reads them in a row): True when sorted, False
    after more than ``limit`` moves, order and keys then still paired. A first pass
    lists, without a branch, the places whose key is at most the largest before them
    (those that may move: a sheep moves only past a larger key, or an equal one of a
    higher index) into moved [N] (int scratch), and only those are inserted: in a
    nearly sorted order, a branch per place on whether it moves was mispredicted at
    every place that did (issue 16, session 15: `benchmarks/occlusion.py` printed the
    sort at 0.334-0.338 us a shepherd before, 0.207-0.217 after, N = 50, M = 10)."""
    N = order.shape[0]
    for m in range(N):
        keys[m] = _sort_key(distance, order[m])
    largest, n = -math.inf, 0
    for m in range(N):
        moved[n] = m
        n += keys[m] <= largest
        largest = max(largest, keys[m])
    moves = 0
    for p in range(n):
        m = moved[p]
        d, j = keys[m], order[m]
        slot = m
        while slot > 0:
            e, ell = keys[slot - 1], order[slot - 1]
            if e < d or (e == d and ell < j):
                break
            keys[slot], order[slot] = e, ell
            slot -= 1
        keys[slot], order[slot] = d, j
        moves += m - slot
        if moves > limit:
            return False
    return True


@kernel_jit
def _bucket_by_distance(order, distance, keys, buckets, spare):
    """order [N] = the sheep by bucket of distance, N equal buckets from 0 to the
    largest finite key (the infinite in the last), lowest index first in a bucket:
    a counting sort. The bucket never decreases with the key, so only sheep sharing
    a bucket can still be out of order. keys [N] (sheep j's key, by j), buckets,
    spare [N]: scratch."""
    N = order.shape[0]
    largest = 0.0
    for j in range(N):
        keys[j] = key = _sort_key(distance, j)
        if key < math.inf:
            largest = max(largest, key)
    scale = (N - 1) / largest if largest > 0.0 else 0.0
    for b in range(N):
        buckets[b] = 0
    for j in range(N):
        at = keys[j] * scale  # NaN for an infinite key with scale 0
        b = int(at) if at < N - 1 else N - 1
        spare[j] = b
        buckets[b] += 1
    total = 0
    for b in range(N):  # buckets[b]: the first place of bucket b
        buckets[b], total = total, total + buckets[b]
    for j in range(N):
        b = spare[j]
        order[buckets[b]] = j
        buckets[b] += 1


@kernel_jit
def _heap_sort(keys, order):
    """Sort keys [n] and order [n] together by (key, order) in place. The pairs are all
    distinct, so the result is the one sorted order, as a stable sort from the identity
    would give; a heapsort needs no buffer (numba's argsort would allocate one, and its
    allocation code took seconds of a cold compile)."""
    n = keys.shape[0]
    for root in range(n // 2 - 1, -1, -1):
        _sift_down(keys, order, root, n)
    for end in range(n - 1, 0, -1):
        keys[0], keys[end] = keys[end], keys[0]
        order[0], order[end] = order[end], order[0]
        _sift_down(keys, order, 0, end)


@kernel_jit(inline="always")
def _sift_down(keys, order, root, n):
    """Move keys[root] (with order[root]) down the max-heap keys[:n] to its place."""
    while True:
        child = 2 * root + 1
        if child >= n:
            return
        if child + 1 < n and _before(keys[child], order[child], keys[child + 1], order[child + 1]):
            child += 1
        if not _before(keys[root], order[root], keys[child], order[child]):
            return
        keys[root], keys[child] = keys[child], keys[root]
        order[root], order[child] = order[child], order[root]
        root = child


@kernel_jit(inline="always")
def _before(d, j, e, ell):
    """(d, j) < (e, ell)."""
    return d < e or (d == e and j < ell)


@kernel_jit
def occlusion_visible(sheep, qx, qy, distance, n_seen, theta, work, k):
    """N'_k,occ of FAT-OCC (Section 4.2.3) for shepherd k at (qx, qy): sets work's kept[j].

    distance[j] = |p_j - q_k| for every sheep, of which n_seen are in N'_k
    (0 < distance < r'). Visit those nearest first (lowest index on ties, the
    reference's stable sort: shepherd k's permutation of the sheep in work is sorted by
    distance, and N'_k is the n_seen after those at distance 0) and keep one iff its bearing
    atan2(p_j - q_k) differs by more than theta, wrapped into [-pi, pi], from that of
    every sheep kept so far. The wrapped gap is the angle between the unit offsets, so
    for theta < pi the test is their dot product < cos(theta); within _GAP_GUARD of the
    threshold (and for theta >= pi) the reference's atan2 form decides. (The unit
    offsets, times 1 / distance, are within a few ulps of exact: ~1e-16 in a dot
    product, far inside the guard band, so they never change a set.)

    Each pair's test decides alone, so a sheep's tests against the kept are first only
    counted, without a branch (a loop that vectorises): any dot above the guard band
    hides it, none within the band or above keeps it, and only a dot within the band
    sends it through the pair-by-pair tests. Up to MASKED_UP_TO sheep in N'_k those
    counts are bit masks (:func:`shepherding.kernel_bearing.visible_by_masks`). Past it,
    once BINNED_FROM are kept and :func:`shepherding.kernel_bearing.bin_count` allows,
    only the kept sheep filed in the bearing bins around the sheep's own are tested
    (:func:`shepherding.kernel_bearing.visible_by_bins`): every other kept sheep is
    certainly clear of it.
    """
    seen, unit_x, unit_y, kept_list, kept, bins = (
        work[1],
        work[3],
        work[4],
        work[5],
        work[6],
        work[7],
    )
    by_distance = work[8][k]
    _sort_by_distance(by_distance, distance, unit_x, kept_list, seen)  # scratch till the visit
    first = 0
    while first < by_distance.shape[0] and distance[by_distance[first]] == 0.0:
        first += 1
    order = by_distance[first : first + n_seen]
    for m in range(n_seen):  # unit offsets in visiting order (to an ulp: see above)
        j = order[m]
        inverse = 1.0 / distance[j]
        unit_x[m] = (sheep[j, 0] - qx) * inverse
        unit_y[m] = (sheep[j, 1] - qy) * inverse
    low, high = math.cos(theta) - _GAP_GUARD, math.cos(theta) + _GAP_GUARD
    by_cosine = theta < math.pi
    if by_cosine and n_seen <= MASKED_UP_TO:
        visible_by_masks(sheep, qx, qy, order, theta, low, high, unit_x, unit_y, kept)
        return
    n_kept = np.int64(0)  # not 0 (see _keep_distance's n_seen): kept_list[:n_kept] are kept,
    # their unit offsets in unit_x/y[:n_kept]
    for m in range(n_seen):
        if n_kept == BINNED_FROM and by_cosine:
            n_bins = bin_count(theta, low)
            if n_bins > 0:  # the rest by bearing bins
                visible_by_bins(
                    sheep,
                    qx,
                    qy,
                    order,
                    m,
                    n_kept,
                    theta,
                    low,
                    high,
                    n_bins,
                    unit_x,
                    unit_y,
                    kept,
                    kept_list,
                    bins,
                )
                return
        j = order[m]
        jx, jy = unit_x[m], unit_y[m]
        hidden, unsure = 0, 0
        if by_cosine:
            for c in range(n_kept):
                dot = jx * unit_x[c] + jy * unit_y[c]
                hidden += dot > high
                unsure += dot >= low
        if not by_cosine or (hidden == 0 and unsure > 0):
            for c in range(n_kept):
                ell = kept_list[c]
                if by_cosine:
                    dot = jx * unit_x[c] + jy * unit_y[c]
                    if dot < low:
                        continue
                ax, ay = sheep[j, 0] - qx, sheep[j, 1] - qy
                bx, by = sheep[ell, 0] - qx, sheep[ell, 1] - qy
                if not reference_gap(ax, ay, bx, by) > theta:
                    hidden += 1
                    break
        visible = hidden == 0  # kept without a branch: slot n_kept <= m is free
        kept[j] = visible
        kept_list[n_kept] = j
        unit_x[n_kept], unit_y[n_kept] = jx, jy
        n_kept += visible


@kernel_jit(inline="always")
def _keep_distance(sheep, k, qx, qy, model, occluded, work, distance):
    """v_k2 = -mean over N'_k (FAT-OCC: over N'_k,occ) of psi(p_j - q_k), Eq. (4), of
    shepherd k at (qx, qy), given distance[j] = |p_j - q_k| for every j.

    Every sheep's term goes into work's unit offsets (FAT-OCC's scratch, free again),
    +0 for those outside the set, and the sums then run over all j in increasing j:
    the same sums as over the set alone (a sum started at +0 is never -0, and x + 0 = x
    for every other x), with the quotients taken in vector registers."""
    unit_x, unit_y, kept = work[3], work[4], work[6]
    N = sheep.shape[0]
    r_shepherd, r_floor = model[R_SHEPHERD], model[R_FLOOR]
    if occluded:
        n_seen = np.int64(0)  # not 0: numba passed that on as Literal[int](0), a second copy
        for j in range(N):  # |N'_k(t)|
            n_seen += 0.0 < distance[j] < r_shepherd
        occlusion_visible(sheep, qx, qy, distance, n_seen, model[THETA], work, k)
    flat, n = _flat(sheep), 0
    unfiltered = not occluded  # every sheep of N'_k counts
    for j in range(N):  # every sheep's term, without a branch: the quotients vectorise
        d = distance[j]
        # N'_k(t) (FAT-OCC: and kept, stale outside N'_k). kept[j] is read in every
        # case: read only after a test of occluded, or only for d < r' (`and`), it kept
        # the loop from vectorising, at twice its cost (issue 16, session 14)
        member = (0.0 < d < r_shepherd) & (kept[j] | unfiltered)
        scale = _psi_scale(d, r_floor)
        px, py = (flat[2 * j] - qx) / scale, (flat[2 * j + 1] - qy) / scale
        unit_x[j] = px if member else 0.0
        unit_y[j] = py if member else 0.0
        n += member
    sx, sy = 0.0, 0.0
    for j in range(N):  # in increasing j, as the reference
        sx += unit_x[j]
        sy += unit_y[j]
    return -_mean(sx, n), -_mean(sy, n)


@kernel_jit(inline="always")
def _spread_out(shepherds, k, present, model):
    """v_k4 = -|x_g - q_k| mean over M'_k of psi(q_l - q_k) (Section 3); shepherd k is
    at shepherds[k], and only the ``present`` ones can be in M'_k."""
    qx, qy = shepherds[k, 0], shepherds[k, 1]
    r_shepherd, r_floor = model[R_SHEPHERD], model[R_FLOOR]
    sx, sy, n = 0.0, 0.0, 0
    for ell in range(shepherds.shape[0]):
        if not present[ell]:
            continue
        dx, dy = shepherds[ell, 0] - qx, shepherds[ell, 1] - qy
        d = math.sqrt(dx * dx + dy * dy)
        if 0.0 < d < r_shepherd:  # M'_k(t)
            scale = _psi_scale(d, r_floor)
            sx += dx / scale
            sy += dy / scale
            n += 1
    wx, wy = model[GOAL_X] - qx, model[GOAL_Y] - qy
    weight = math.sqrt(wx * wx + wy * wy)
    return -weight * _mean(sx, n), -weight * _mean(sy, n)


@kernel_jit
def observe(sheep, shepherds, noise, k, seen_sheep, seen_shepherds):
    """Shepherd k's view (see :mod:`shepherding.sensing`): p_j + noise[k, j] into
    seen_sheep [N, 2] and q_l + noise[k, N + l] into seen_shepherds [M, 2]."""
    N = sheep.shape[0]
    for j in range(N):
        seen_sheep[j, 0] = sheep[j, 0] + noise[k, j, 0]
        seen_sheep[j, 1] = sheep[j, 1] + noise[k, j, 1]
    for ell in range(shepherds.shape[0]):
        seen_shepherds[ell, 0] = shepherds[ell, 0] + noise[k, N + ell, 0]
        seen_shepherds[ell, 1] = shepherds[ell, 1] + noise[k, N + ell, 1]


@kernel_jit(inline="always")
def _shepherd_move(rule, sheep, shepherds, k, present, point, model, work, distance):
    """v_k = d1 v_k1 + d2 v_k2 + d3 v_k3 + d4 v_k4 of shepherd k from a view (sheep,
    shepherds) in which it stands at shepherds[k], given :func:`_prepare`'s point and
    distance[j] = |p_j - q_k| [N] of this view."""
    qx, qy = shepherds[k, 0], shepherds[k, 1]
    tx, ty, has_target = _target(rule, sheep, qx, qy, point, model, work, distance)
    v1x, v1y = 0.0, 0.0
    if has_target:
        v1x, v1y = _phi(tx - qx, ty - qy)
    v2x, v2y = _keep_distance(sheep, k, qx, qy, model, rule[OCCLUDED] != 0, work, distance)
    gx, gy = _phi(model[GOAL_X] - qx, model[GOAL_Y] - qy)
    v3x, v3y = -gx, -gy
    v4x, v4y = _spread_out(shepherds, k, present, model)
    d1, d2, d3, d4 = model[D1], model[D2], model[D3], model[D4]
    return d1 * v1x + d2 * v2x + d3 * v3x + d4 * v4x, d1 * v1y + d2 * v2y + d3 * v3y + d4 * v4y


@kernel_jit(inline="always")
def shepherd_moves(
    rule, sheep, shepherds, present, moving, noise, model, move, work, views, distances
):
    """v_k(t) = d1 v_k1 + d2 v_k2 + d3 v_k3 + d4 v_k4 (Section 3) into move [M, 2].

    v_k1 = phi(xi_k - q_k) (0 without a target), v_k2 Eq. (4), v_k3 = -phi(x_g - q_k),
    v_k4 the goal-weighted repulsion between the ``present`` shepherds. A shepherd not
    ``moving`` (failed) has v_k = 0. noise [M, N + M, 2]: each shepherd computes from its
    own view (:func:`observe` into ``views`` from view_work(N, M)); an empty one (shape
    [0, ...]) means exact sensing, where all share the true positions and one
    :func:`_prepare`. work: from shepherd_work(N, M). distances [M, N]: |p_j - q_k| of these
    positions (:func:`sheep_shepherd_distances`, which :func:`sheep_moves` leaves in its
    work), read under exact sensing; with noise each shepherd computes its own view's.
    """
    if noise.shape[0] == 0:
        point = _prepare(rule, sheep, model, work[0])
        for k in range(shepherds.shape[0]):
            move[k, 0], move[k, 1] = 0.0, 0.0
            if moving[k]:
                move[k, 0], move[k, 1] = _shepherd_move(
                    rule, sheep, shepherds, k, present, point, model, work, distances[k]
                )
        return
    seen_sheep, seen_shepherds = views
    distance = work[2]
    for k in range(shepherds.shape[0]):
        move[k, 0], move[k, 1] = 0.0, 0.0
        if moving[k]:
            observe(sheep, shepherds, noise, k, seen_sheep, seen_shepherds)
            point = _prepare(rule, seen_sheep, model, work[0])
            _distances_from(seen_sheep, seen_shepherds[k, 0], seen_shepherds[k, 1], distance)
            move[k, 0], move[k, 1] = _shepherd_move(
                rule, seen_sheep, seen_shepherds, k, present, point, model, work, distance
            )


# --------------------------------------------------------------------------- steps, trials


class World(NamedTuple):
    """What a step reads and advances in place: sheep [N, 2], shepherds [M, 2], and the
    masks present [M] (in the world) and moving [M] (not failed)."""

    sheep: np.ndarray
    shepherds: np.ndarray
    present: np.ndarray
    moving: np.ndarray


class Scratch(NamedTuple):
    """What a step writes besides the world: shepherd_move [M, 2] = v(t), and the
    buffers of sheep_work(N), shepherd_work(N) and view_work(N, M)."""

    shepherd_move: np.ndarray
    sheep: tuple
    shepherds: tuple
    views: tuple


def scratch(N, M):
    """Fresh Scratch for N sheep and M shepherds."""
    return Scratch(np.empty((M, 2)), sheep_work(N, M), shepherd_work(N, M), view_work(N, M))


@kernel_jit
def advance(rule, model, world, prev_sheep_move, sheep_move, noise, work):
    """One step in place (Sections 2-3): u(t) into sheep_move and v(t) into
    work.shepherd_move, both from the world at t (u(t-1) = prev_sheep_move), then
    p += u and q += v (with params.update "sequential", :func:`_advance_in_turn`).
    noise [M, N + M, 2] (or empty) as in :func:`shepherd_moves`."""
    sheep, shepherds, present, moving = world
    parts = (rule, model, sheep, shepherds, present, moving, prev_sheep_move, sheep_move, noise)
    buffers = (work.shepherd_move, work.sheep, work.shepherds, work.views)
    if model[UPDATE] == SEQUENTIAL:  # the harness's in-turn step
        _advance_in_turn(*parts, *buffers)
    else:
        _advance(*parts, *buffers)


@kernel_jit
def _advance(
    rule,
    model,
    sheep,
    shepherds,
    present,
    moving,
    prev_sheep_move,
    sheep_move,
    noise,
    shepherd_move,
    sheep_scratch,
    shepherd_scratch,
    views,
):
    """:func:`advance`'s synchronous step on the structures' parts (run_steps unpacks
    World and Scratch once per call and calls this)."""
    sheep_moves(sheep, shepherds, present, prev_sheep_move, model, sheep_move, sheep_scratch)
    shepherd_moves(
        rule,
        sheep,
        shepherds,
        present,
        moving,
        noise,
        model,
        shepherd_move,
        shepherd_scratch,
        views,
        sheep_scratch[-1],  # the sheep-shepherd distances sheep_moves just computed
    )
    position, step = _flat(sheep), _flat(sheep_move)
    for m in range(position.shape[0]):
        position[m] += step[m]
    for k in range(shepherds.shape[0]):
        shepherds[k, 0] += shepherd_move[k, 0]
        shepherds[k, 1] += shepherd_move[k, 1]


@kernel_jit
def sheep_moves_in_turn(sheep, shepherds, present, move, model, heading):
    """Sequential updates (the first author's harness): sheep i = 0, 1, ..., N-1 in turn
    moves by u_i(t) (Eq. 1) from the flock as it stands, sheep j < i already at p_j(t+1)
    with heading phi(u_j(t)), the others at p_j(t) with phi(u_j(t-1)); the ``present``
    shepherds at q(t). move [N, 2]: u(t-1) in, u(t) out; sheep moved in place. Sums run
    over j in increasing index, as in the reference; always the O(N^2) loop (no grid).
    heading: [N, 2] scratch."""
    N, M = sheep.shape[0], shepherds.shape[0]
    r, r_floor, sign = model[R], model[R_FLOOR], model[ALIGNMENT_SIGN]
    c1, c2, c3, c4 = model[C1], model[C2], model[C3], model[C4]
    reach2 = r * r * _REACH_MARGIN
    for i in range(N):
        heading[i, 0], heading[i, 1] = _phi(move[i, 0], move[i, 1])
    for i in range(N):
        xi, yi = sheep[i, 0], sheep[i, 1]
        sx, sy, ax, ay, hx, hy, n = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0
        for j in range(N):
            dx, dy = sheep[j, 0] - xi, sheep[j, 1] - yi  # p_j - p_i
            d2 = dx * dx + dy * dy
            if d2 >= reach2:
                continue
            d = math.sqrt(d2)
            if not (0.0 < d < r):  # N_i(t)
                continue
            scale = _psi_scale(d, r_floor)
            sx += dx / scale
            sy += dy / scale
            hx += dx / d
            hy += dy / d
            ax += heading[j, 0]
            ay += heading[j, 1]
            n += 1
        rx, ry, nl = 0.0, 0.0, 0
        for ell in range(M):
            if not present[ell]:
                continue
            dx, dy = shepherds[ell, 0] - xi, shepherds[ell, 1] - yi
            d2 = dx * dx + dy * dy
            if d2 >= reach2:
                continue
            d = math.sqrt(d2)
            if 0.0 < d < r:  # M_i(t)
                scale = _psi_scale(d, r_floor)
                rx += dx / scale
                ry += dy / scale
                nl += 1
        move[i, 0] = (
            c1 * -_mean(sx, n)
            + c2 * (sign * _mean(ax, n))
            + c3 * _mean(hx, n)
            + c4 * -_mean(rx, nl)
        )
        move[i, 1] = (
            c1 * -_mean(sy, n)
            + c2 * (sign * _mean(ay, n))
            + c3 * _mean(hy, n)
            + c4 * -_mean(ry, nl)
        )
        sheep[i, 0] += move[i, 0]
        sheep[i, 1] += move[i, 1]
        heading[i, 0], heading[i, 1] = _phi(move[i, 0], move[i, 1])


@kernel_jit
def shepherd_moves_in_turn(
    rule, sheep, shepherds, present, moving, noise, model, move, work, views
):
    """Sequential updates: shepherd k = 0, 1, ..., M-1 in turn moves by v_k(t) (as in
    :func:`shepherd_moves`) from the world as it stands, shepherds l < k already at
    q_l(t+1); q_k += v_k in place, v(t) into move [M, 2]. Each computes its own sheep
    distances: the sheep have moved since sheep_moves_in_turn."""
    exact = noise.shape[0] == 0
    point = _prepare(rule, sheep, model, work[0]) if exact else (0.0, 0.0)
    seen_sheep, seen_shepherds = views
    distance = work[2]
    for k in range(shepherds.shape[0]):
        move[k, 0], move[k, 1] = 0.0, 0.0
        if moving[k] and exact:
            _distances_from(sheep, shepherds[k, 0], shepherds[k, 1], distance)
            move[k, 0], move[k, 1] = _shepherd_move(
                rule, sheep, shepherds, k, present, point, model, work, distance
            )
        elif moving[k]:
            observe(sheep, shepherds, noise, k, seen_sheep, seen_shepherds)
            point = _prepare(rule, seen_sheep, model, work[0])
            _distances_from(seen_sheep, seen_shepherds[k, 0], seen_shepherds[k, 1], distance)
            move[k, 0], move[k, 1] = _shepherd_move(
                rule, seen_sheep, seen_shepherds, k, present, point, model, work, distance
            )
        shepherds[k, 0] += move[k, 0]
        shepherds[k, 1] += move[k, 1]


@kernel_jit
def _advance_in_turn(
    rule,
    model,
    sheep,
    shepherds,
    present,
    moving,
    prev_sheep_move,
    sheep_move,
    noise,
    shepherd_move,
    sheep_scratch,
    shepherd_scratch,
    views,
):
    """:func:`_advance` with sequential updates (params.update "sequential"): the sheep in
    turn, then the shepherds in turn, each moved in place as soon as its move is known;
    u(t) into sheep_move (from u(t-1) = prev_sheep_move), v(t) into shepherd_move."""
    for i in range(sheep_move.shape[0]):  # a slice copy would allocate (overlap check)
        sheep_move[i, 0], sheep_move[i, 1] = prev_sheep_move[i, 0], prev_sheep_move[i, 1]
    sheep_moves_in_turn(sheep, shepherds, present, sheep_move, model, sheep_scratch[0])
    shepherd_moves_in_turn(
        rule,
        sheep,
        shepherds,
        present,
        moving,
        noise,
        model,
        shepherd_move,
        shepherd_scratch,
        views,
    )


def step_fast(rule, model, world, prev_sheep_move, noise):
    """One step from a copy of the world: (sheep(t+1), shepherds(t+1), u(t), v(t)),
    like :func:`shepherding.step`. rule: from :func:`rule_codes`."""
    N, M = world.sheep.shape[0], world.shepherds.shape[0]
    copy = World(world.sheep.copy(), world.shepherds.copy(), world.present, world.moving)
    sheep_move, work = np.empty((N, 2)), scratch(N, M)
    advance(rule, model, copy, prev_sheep_move, sheep_move, noise, work)
    return copy.sheep, copy.shepherds, sheep_move, work.shepherd_move


@kernel_jit(inline="always")
def count_in_goal(sheep, model):
    """How many sheep lie in the closed goal disc |p_i - x_g| <= R^g."""
    gx, gy, radius = model[GOAL_X], model[GOAL_Y], model[GOAL_RADIUS]
    flat, inside = _flat(sheep), 0
    for i in range(sheep.shape[0]):  # no branch: the square roots vectorise
        dx, dy = flat[2 * i] - gx, flat[2 * i + 1] - gy
        inside += math.sqrt(dx * dx + dy * dy) <= radius
    return inside


@kernel_jit
def run_steps(rule, model, world, prev_move, faults, noise, first, stop, travelled, paths, work):
    """:func:`_run_loop` with synchronous updates (the paper's)."""
    return _run_loop(
        _advance, rule, model, world, prev_move, faults, noise, first, stop, travelled, paths, work
    )


@kernel_jit
def run_steps_in_turn(
    rule, model, world, prev_move, faults, noise, first, stop, travelled, paths, work
):
    """:func:`_run_loop` with sequential updates (params.update "sequential"). A function
    of its own, so that numba compiles this path only when a trial uses it (a quarter
    of a cold compile)."""
    return _run_loop(
        _advance_in_turn,
        rule,
        model,
        world,
        prev_move,
        faults,
        noise,
        first,
        stop,
        travelled,
        paths,
        work,
    )


def trial_work(N, M):
    """run_steps' buffers for N sheep and M shepherds: (Scratch, u [N, 2], the shepherds'
    speeds [M], the empty noise block of exact sensing)."""
    return scratch(N, M), np.zeros((N, 2)), np.empty(M), np.empty((0, 0, 2))


@kernel_jit(inline="always")
def _run_loop(
    step, rule, model, world, prev_move, faults, noise, first, stop, travelled, paths, work
):
    """Steps t = first .. stop - 1, each by ``step`` (:func:`_advance` or
    :func:`_advance_in_turn`), until every sheep is in the goal (checked after each
    step); the state carries over between calls, so a trial may run in several.
    work: from :func:`trial_work`, reused by every call of a trial.

    world (sheep, shepherds, present, moving) and prev_move [N, 2] = u(first - 1) are
    advanced in place. faults = (failed indices, fault step, remove): at t = fault step
    the failed stop moving and, with remove, leave the world. noise [stop - first, M,
    N + M, 2] holds the steps' observation errors, or is empty (shape [0, ...]) for exact
    sensing. paths = (sheep [T, N, 2], shepherds [T, M, 2]): with T = max_steps + 1 the
    world after step t goes to row t + 1 (the caller stores t = 0); with T = 1 nothing
    is recorded. travelled: sum_t sum_k |v_k(t)| before ``first``, to which each step
    adds in turn (as the reference does). Returns (success, steps done in all,
    travelled, sheep in goal at the end).
    """
    sheep, shepherds, present, moving = world
    sheep_path, shepherd_path = paths
    record = sheep_path.shape[0] > 1
    N, M = sheep.shape[0], shepherds.shape[0]
    failed, fault_step, remove = faults
    buffers, move, speeds, exact = work
    shepherd_move, sheep_scratch, shepherd_scratch, views = buffers
    given_prev, swapped = prev_move, False
    steps, inside = first, 0
    while steps < stop:
        if steps == fault_step:
            for k in failed:
                moving[k] = False
                if remove:
                    present[k] = False
        step_noise = noise[steps - first] if noise.shape[0] > 0 else exact
        step(
            rule,
            model,
            sheep,
            shepherds,
            present,
            moving,
            prev_move,
            move,
            step_noise,
            shepherd_move,
            sheep_scratch,
            shepherd_scratch,
            views,
        )
        steps += 1
        for k in range(M):
            vx, vy = shepherd_move[k, 0], shepherd_move[k, 1]
            speeds[k] = math.sqrt(vx * vx + vy * vy)
        travelled += _numpy_sum(speeds, M)
        if record:  # element by element: no shape checks to compile
            for i in range(N):
                sheep_path[steps, i, 0], sheep_path[steps, i, 1] = sheep[i, 0], sheep[i, 1]
            for k in range(M):
                shepherd_path[steps, k, 0] = shepherds[k, 0]
                shepherd_path[steps, k, 1] = shepherds[k, 1]
        prev_move, move, swapped = move, prev_move, not swapped
        inside = count_in_goal(sheep, model)
        if inside == N:
            break
    if swapped:  # u(steps - 1) is in the local buffer: hand it back for the next call
        for i in range(N):
            given_prev[i, 0], given_prev[i, 1] = prev_move[i, 0], prev_move[i, 1]
    return inside == N, steps, travelled, inside


# --------------------------------------------------------------------------- Python side


def _state(array, name: str, rows: int | None = None) -> np.ndarray:
    """A C-ordered float64 copy of a [rows, 2] array (the kernel moves it in place and
    does not check bounds, so shapes are checked here)."""
    state = np.array(array, dtype=np.float64, order="C", copy=True)
    if state.ndim != 2 or state.shape[1] != 2 or len(state) < 1:
        raise ValueError(f"{name} has shape {state.shape}: need [n, 2] with n >= 1")
    if rows is not None and len(state) != rows:
        raise ValueError(f"{name} has {len(state)} rows: need one per sheep ({rows})")
    return state


def step_fast_py(
    algorithm,
    sheep,
    shepherds,
    prev_sheep_move,
    params: Params,
    present=None,
    moving=None,
    noise=None,
):
    """:func:`step_fast` called like :func:`shepherding.step`."""
    check_trial(algorithm=algorithm)
    sheep, shepherds = _state(sheep, "sheep"), _state(shepherds, "shepherds")
    N, M = len(sheep), len(shepherds)
    return step_fast(
        rule_codes(algorithm),
        pack_model(params),
        World(sheep, shepherds, _mask(present, M), _mask(moving, M)),
        _state(prev_sheep_move, "prev_sheep_move", rows=len(sheep)),
        np.empty((0, 0, 2)) if noise is None else _noise(noise, (M, N + M, 2)),
    )


def _mask(values, M: int) -> np.ndarray:
    """A bool [M] copy of a mask, all True when None."""
    mask = np.ones(M, np.bool_) if values is None else np.array(values, np.bool_)
    if mask.shape != (M,):
        raise ValueError(f"mask has shape {mask.shape}: need one flag per shepherd ({M})")
    return mask


def _noise(block, shape) -> np.ndarray:
    block = np.ascontiguousarray(block, dtype=np.float64)
    if block.shape[-3:] != shape:
        raise ValueError(f"noise has shape {block.shape}: need [..., {', '.join(map(str, shape))}]")
    return block


def simulate_fast(
    algorithm, sheep, shepherds, params: Params, record: bool = False, failed=(), noise=None
):
    """One trial from sheep [N, 2] and shepherds [M, 2] at t = 0 -> SimulationResult.

    failed: indices of the shepherds that fail at params.fault_step (ignored unless
    params.fault_count > 0); noise: an iterator of consecutive noise blocks
    [n, M, N + M, 2] (:func:`shepherding.sensing.noise_blocks`) or None for exact sensing.
    Without noise the whole trial is one call into the kernel; with it, one per block.
    """
    check_trial(algorithm=algorithm)
    sheep, shepherds = _state(sheep, "sheep"), _state(shepherds, "shepherds")
    N, M = len(sheep), len(shepherds)
    failed = np.array(failed if params.faulty else (), dtype=np.int64)
    if len(failed) and (failed.min() < 0 or failed.max() >= M):
        raise ValueError(f"failed={failed.tolist()} is not allowed: shepherds are 0..{M - 1}")
    faults = (failed, params.fault_step, params.fault_mode == "remove")
    rows = params.max_steps + 1 if record else 1
    sheep_path, shepherd_path = np.empty((rows, N, 2)), np.empty((rows, M, 2))
    sheep_path[0], shepherd_path[0] = sheep, shepherds
    paths = (sheep_path, shepherd_path)
    world, prev_move = World(sheep, shepherds, _mask(None, M), _mask(None, M)), np.zeros((N, 2))
    code, model = rule_codes(algorithm), pack_model(params)
    run = run_steps_in_turn if params.update == "sequential" else run_steps
    work = fresh_work(trial_work, N, M)
    steps, travelled, success, inside = 0, 0.0, False, 0
    while steps < params.max_steps and not success:
        block = np.empty((0, M, N + M, 2)) if noise is None else _noise(next(noise), (M, N + M, 2))
        stop = params.max_steps if noise is None else min(params.max_steps, steps + len(block))
        success, steps, travelled, inside = run(
            code, model, world, prev_move, faults, block, steps, stop, travelled, paths, work
        )
    trajectory = None
    if record:
        trajectory = Trajectory(sheep_path[: steps + 1].copy(), shepherd_path[: steps + 1].copy())
    return SimulationResult(
        bool(success), int(steps), travelled / M, int(inside), trajectory, tuple(failed.tolist())
    )
