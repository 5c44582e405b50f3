"""Pictures of one recorded trial on a matplotlib axes (no files; saving is the caller's).

:func:`plot_trial` draws a whole trial at once (the report's Fig. 1 panels);
:class:`TrialScene` draws it one state at a time, for animations
(:func:`pipeline.animate.animate` writes them as GIFs). Both read everything from the
:class:`~shepherding.SimulationResult`: positions, goal, radii, which shepherds fail and
when, and the sensing noise, which is drawn again from the trial's seed.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from shepherding.algorithms import lookup
from shepherding.faults import fault_masks
from shepherding.operators import neighbours
from shepherding.params import Params
from shepherding.results import SimulationResult, Trajectory
from shepherding.sensing import noise_blocks, views
from shepherding.shepherds import own_positions, shepherd_targets

SHEPHERD = "#d62728"
FAILED = "0.45"
SHEEP = "0.3"
SHEEP_PATH = "0.55"
GOAL = "#2ca02c"


def _trajectory(result: SimulationResult) -> Trajectory:
    traj = result.trajectory
    if traj is None or traj.params is None:
        raise ValueError("this result has no trajectory to draw: run simulate(..., record=True)")
    return traj


def plot_trial(result: SimulationResult, ax=None, *, legend: bool = True, label: bool = True):
    """Draw a whole recorded trial on ``ax`` (a new pyplot axes if None) and return it.

    Sheep paths (grey) and shepherd paths (red), each from a hollow start marker to a
    filled end marker; failing shepherds' end markers are grey crosses; the goal disc.
    ``label``: the outcome in the lower-right corner ("solved in 260 steps" or "unsolved
    at 3000: 41/50 in goal"). ``legend``: a legend of all of these on the axes.
    """
    traj = _trajectory(result)
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.subplots(figsize=(5, 5))[1]
    sheep, shepherds = traj.sheep, traj.shepherds
    ax.add_patch(_goal_disc(traj.params))
    ax.add_collection(
        LineCollection(list(sheep.transpose(1, 0, 2)), colors=SHEEP_PATH, linewidths=0.7)
    )
    ax.add_collection(
        LineCollection(list(shepherds.transpose(1, 0, 2)), colors=SHEPHERD, linewidths=1.2)
    )
    ax.scatter(*sheep[0].T, s=9, facecolors="none", edgecolors=SHEEP, linewidths=0.6)
    ax.scatter(*sheep[-1].T, s=7, color=SHEEP, zorder=3)
    ax.scatter(*shepherds[0].T, s=40, facecolors="none", edgecolors=SHEPHERD, linewidths=1.3)
    working = np.setdiff1d(np.arange(traj.M), result.failed)
    ax.scatter(*shepherds[-1, working].T, s=20, color=SHEPHERD, zorder=4)
    if result.failed:
        ax.scatter(*shepherds[-1, list(result.failed)].T, s=40, marker="X", color=FAILED, zorder=4)
    _fit(ax, traj)
    if label:
        ax.text(
            0.97,
            0.03,
            outcome_text(result),
            transform=ax.transAxes,
            ha="right",
            va="bottom",
            fontsize=10,
            fontweight="bold",
            bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none", "pad": 1.5},
        )
    if legend:
        ax.legend(handles=legend_handles(bool(result.failed)), loc="upper left", fontsize=7)
    return ax


def outcome_text(result: SimulationResult) -> str:
    if result.success:
        return f"solved in {result.steps} steps"
    N = _trajectory(result).params.N
    return f"unsolved at {result.steps}: {result.sheep_in_goal}/{N} in goal"


def legend_handles(failed: bool = False) -> list[Line2D]:
    """The legend entries of :func:`plot_trial` (for a figure-level legend)."""
    hollow = {"markerfacecolor": "none", "linestyle": ""}
    handles = [
        Line2D([], [], color=SHEPHERD, label="shepherd path"),
        Line2D([], [], color=SHEPHERD, marker="o", **hollow, label="shepherd start"),
        Line2D(
            [], [], color=SHEPHERD, marker="o", markersize=5, linestyle="", label="shepherd end"
        ),
        Line2D([], [], color=SHEEP_PATH, linewidth=0.8, label="sheep path"),
        Line2D([], [], color=SHEEP, marker="o", markersize=4, **hollow, label="sheep start"),
        Line2D([], [], color=SHEEP, marker="o", markersize=3, linestyle="", label="sheep end"),
        Line2D([], [], color=GOAL, marker="o", markersize=12, **hollow, label="goal region"),
    ]
    if failed:
        handles.append(
            Line2D([], [], color=FAILED, marker="X", linestyle="", label="failed shepherd")
        )
    return handles


def _goal_disc(params: Params) -> Circle:
    return Circle(params.goal, params.goal_radius, color=GOAL, alpha=0.12, linewidth=1.5)


def _fit(ax, traj: Trajectory, pad: float = 0.05) -> None:
    """Equal-aspect limits holding every position and the goal disc."""
    goal, radius = np.asarray(traj.params.goal), traj.params.goal_radius
    points = np.concatenate(
        [
            traj.sheep.reshape(-1, 2),
            traj.shepherds.reshape(-1, 2),
            goal + [[-radius] * 2, [radius] * 2],
        ]
    )
    low, high = points.min(axis=0), points.max(axis=0)
    centre, half = (low + high) / 2, (high - low).max() / 2 * (1 + pad)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal", adjustable="box")


def targets_at(algorithm, sheep, shepherds, params: Params, noise=None):
    """(targets xi_k [M, 2], has_target [M]) at one state, as :func:`shepherd_moves`
    chooses them (:func:`shepherding.shepherds.shepherd_targets`), from each shepherd's
    view (``noise`` [M, N + M, 2] or None)."""
    sheep_seen, shepherds_seen = views(sheep, shepherds, noise)
    own = own_positions(shepherds_seen)
    seen = neighbours(np.linalg.norm(sheep_seen - own[:, None, :], axis=-1), params.r_shepherd)
    return shepherd_targets(lookup(algorithm), sheep_seen, shepherds_seen, own, seen, params)


def noise_at(traj: Trajectory, steps) -> dict:
    """{t: the observation errors [M, N + M, 2] of step t} for the given steps (empty
    without noise), drawn again from the trial's noise stream."""
    params, wanted, found = traj.params, sorted(set(steps)), {}
    if not params.noisy or not wanted:
        return found
    t0 = 0
    for block in noise_blocks(traj.seed, params.N, traj.M, params.noise_sigma):
        for t in wanted:
            if t0 <= t < t0 + len(block):
                found[t] = block[t - t0]
        t0 += len(block)
        if t0 > wanted[-1]:
            return found


class TrialScene:
    """One recorded trial drawn state by state on ``ax``: :meth:`show` (t) moves every
    artist to step t. Sheep; shepherds with their last ``trail`` steps; each working
    shepherd's target (a cross and a faint line to it); the goal disc; the recognition
    range r' of one highlighted shepherd (the first that never fails) and, with noisy
    sensing, where it sees the sheep; failed shepherds as grey crosses (frozen) or faint
    hollow circles (removed); the step and the sheep in the goal. ``times``: the steps
    that will be shown, whose sensing noise is drawn once up front (default: all)."""

    def __init__(self, result: SimulationResult, ax, trail: int = 40, times=None):
        traj = _trajectory(result)
        self.result, self.traj, self.ax, self.trail = result, traj, ax, trail
        self.failed = np.asarray(result.failed, dtype=np.int64)
        healthy = np.setdiff1d(np.arange(traj.M), self.failed)
        self.highlight = int(healthy[0]) if len(healthy) else 0
        self.noise = noise_at(traj, range(len(traj.sheep)) if times is None else times)
        params = traj.params
        ax.add_patch(_goal_disc(params))
        _fit(ax, traj)
        ax.set_xticks([])
        ax.set_yticks([])
        self.range = ax.add_patch(
            Circle((0, 0), params.r_shepherd, fill=False, color=SHEPHERD, alpha=0.35, ls="--")
        )
        self.trails = ax.add_collection(
            LineCollection([], colors=SHEPHERD, linewidths=1.0, alpha=0.5)
        )
        self.aims = ax.add_collection(
            LineCollection([], colors=SHEPHERD, linewidths=0.6, alpha=0.3)
        )
        self.targets = ax.scatter([], [], s=30, marker="x", color=SHEPHERD, linewidths=1.0)
        self.seen = ax.scatter([], [], s=6, marker="+", color="#1f77b4", linewidths=0.6)
        self.sheep = ax.scatter([], [], s=8, color=SHEEP, zorder=3)
        self.working = ax.scatter([], [], s=30, color=SHEPHERD, zorder=4)
        self.frozen = ax.scatter([], [], s=45, marker="X", color=FAILED, zorder=4)
        self.removed = ax.scatter(
            [], [], s=30, facecolors="none", edgecolors=FAILED, alpha=0.5, zorder=4
        )
        self.clock = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9)
        self.moving = [
            self.range,
            self.trails,
            self.aims,
            self.targets,
            self.seen,
            self.sheep,
            self.working,
            self.frozen,
            self.removed,
            self.clock,
        ]  # what show() changes: the rest of the picture stays as it is

    def show(self, t: int) -> None:
        traj, params = self.traj, self.traj.params
        sheep, shepherds = traj.sheep[t], traj.shepherds[t]
        present, moving = fault_masks(traj.M, self.failed, t, params)
        if params.noisy and t not in self.noise:
            self.noise |= noise_at(traj, [t])
        noise = self.noise.get(t)
        targets, has = targets_at(traj.algorithm, sheep, shepherds, params, noise)
        aim = moving & has
        self.sheep.set_offsets(sheep)
        self.working.set_offsets(shepherds[moving])
        self.frozen.set_offsets(shepherds[~moving & present])
        self.removed.set_offsets(shepherds[~present])
        self.targets.set_offsets(targets[aim])
        self.aims.set_segments(list(np.stack([shepherds[aim], targets[aim]], axis=1)))
        start = max(0, t - self.trail)
        self.trails.set_segments(list(traj.shepherds[start : t + 1].transpose(1, 0, 2)))
        k = self.highlight
        self.range.set_center(shepherds[k])
        if noise is not None:
            self.seen.set_offsets(sheep + noise[k, : len(sheep)])
        inside = np.linalg.norm(sheep - np.asarray(params.goal), axis=-1) <= params.goal_radius
        self.clock.set_text(f"step {t}/{len(traj.sheep) - 1}   {inside.sum()}/{params.N} in goal")

    def title(self) -> str:
        """Which trial this is, as the CLI names it, and its robustness settings."""
        traj, params = self.traj, self.traj.params
        text = f"{traj.algorithm}  M={traj.M}  {traj.pattern}  seed={traj.seed}"
        if params.faulty:
            failing = f"{params.fault_count} of {traj.M} fail at step {params.fault_step}"
            text += f"\n{failing} ({params.fault_mode})"
        if params.noisy:
            text += f"\nsensing noise sigma={params.noise_sigma:g}; +: the ringed one's view"
        return text
