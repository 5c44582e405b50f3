"""A whole trial: run steps until every sheep is in the goal or max_steps is reached."""

from __future__ import annotations

import dataclasses

import numpy as np

from shepherding.algorithms import Algorithm, lookup
from shepherding.choices import check_trial
from shepherding.faults import failing_shepherds, fault_masks
from shepherding.params import Params
from shepherding.placement import initial_state
from shepherding.reference import in_goal, step
from shepherding.results import SimulationResult, Trajectory
from shepherding.sensing import noise_blocks
from shepherding.shepherds import RuleError

BACKENDS = ("fast", "reference")


def simulate(
    algorithm: str | Algorithm,
    M: int,
    pattern: str,
    seed: int,
    params: Params | None = None,
    record: bool = False,
    backend: str = "fast",
) -> SimulationResult:
    """Run one trial. ``backend="fast"`` uses the compiled kernel, ``"reference"`` loops
    over :func:`shepherding.step`; both give the same trial. algorithm: a name of
    :data:`shepherding.ALGORITHMS`, a plug-in ``module:function@version`` (reference
    back end only) or an :class:`shepherding.Algorithm` row.

    The seed fixes the starts (streams 0, 1), which shepherds fail (stream 2,
    :mod:`shepherding.faults`) and the sensing noise (stream 3, :mod:`shepherding.sensing`);
    with fault_count = 0 and noise_sigma = 0 nothing is drawn from the last two.
    """
    params = Params() if params is None else params
    check_trial(algorithm=algorithm, pattern=pattern, M=M, seed=seed, params=params)
    if backend not in BACKENDS:
        raise ValueError(f"backend={backend!r} is not known: use one of {', '.join(BACKENDS)}")
    rule = lookup(algorithm)
    if backend not in rule.backends:
        raise ValueError(
            f"backend={backend!r} cannot run algorithm {rule.name}: use {', '.join(rule.backends)}"
        )
    sheep, shepherds = initial_state(pattern, M, seed, params)
    failed = failing_shepherds(seed, M, params)
    noise = noise_blocks(seed, params.N, M, params.noise_sigma) if params.noisy else None
    if backend == "fast":
        from shepherding.kernel import simulate_fast

        result = simulate_fast(rule, sheep, shepherds, params, record, failed, noise)
    else:
        try:
            result = _simulate_reference(rule, sheep, shepherds, params, record, failed, noise)
        except RuleError as err:
            trial = f"algo={rule.name} pattern={pattern} M={M} seed={seed} step={err.step}"
            raise ValueError(f"rule {rule.name} failed in trial {trial}: {err}") from None
    if not record:
        return result
    trial = {"algorithm": rule.name, "pattern": pattern, "M": M, "seed": seed, "params": params}
    return dataclasses.replace(result, trajectory=dataclasses.replace(result.trajectory, **trial))


def _noise_steps(blocks):
    """Each step's noise [M, N + M, 2] from the blocks, or None forever without noise."""
    while True:
        if blocks is None:
            yield None
        else:
            yield from next(blocks)


def _simulate_reference(
    algorithm, sheep, shepherds, params, record, failed, noise
) -> SimulationResult:
    sheep_path, shepherd_path = [sheep], [shepherds]
    sheep_move = np.zeros_like(sheep)
    travelled = 0.0
    per_step = _noise_steps(noise)
    for steps in range(1, params.max_steps + 1):
        present, moving = fault_masks(len(shepherds), failed, steps - 1, params)
        try:
            sheep, shepherds, sheep_move, shepherd_move = step(
                algorithm, sheep, shepherds, sheep_move, params, present, moving, next(per_step)
            )
        except RuleError as err:
            err.step = steps - 1
            raise
        travelled += np.linalg.norm(shepherd_move, axis=-1).sum()
        if record:
            sheep_path.append(sheep)
            shepherd_path.append(shepherds)
        inside = in_goal(sheep, params)
        if inside.all():
            break
    trajectory = Trajectory(np.array(sheep_path), np.array(shepherd_path)) if record else None
    return SimulationResult(
        bool(inside.all()),
        steps,
        travelled / len(shepherds),
        int(inside.sum()),
        trajectory,
        tuple(int(k) for k in failed),
    )
