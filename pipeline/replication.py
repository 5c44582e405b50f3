"""``replication=precision``: the number of seeds per cell chosen for a target precision.

Stein's two-stage procedure (Stein 1945): run a pilot of n0 seeds, estimate the variance
from it alone, and take n = ceil((t_{n0-1, 0.975} s / h)^2) seeds (at least n0, at most
max_seeds), where h is the target half-width. Because n depends only on the pilot, not
on how the running interval looks, the final intervals keep their nominal coverage; a
rule that stops once a running interval first looks narrow enough is optimistic.

Two targets per cell, the larger n wins:
- success rate, half-width h_s (absolute); s^2 = p~(1 - p~) with p~ the Wilson centre
  (k + z^2/2) / (n0 + z^2) of the pilot, so a pilot of all successes (or none) still has
  a variance: 20 of 20 does not show that p is above 0.97;
- restricted mean time to success (the mean of min(T, max_steps), every trial counted),
  half-width h_t relative to the pilot's RMST; s the pilot's standard deviation of the
  capped times.
Seeds are consecutive from seed_offset, so the pilot is the first n0 of the n seeds and
every trial is an ordinary cached trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from omegaconf import open_dict
from scipy.stats import norm, t

from pipeline import store
from pipeline.config import trial_specs
from pipeline.report.survival import capped_times

LEVEL = 0.95


@dataclass(frozen=True)
class Plan:
    """Seeds chosen for one cell and why: n seeds in all, n_success and n_time the
    counts each target needs (at least the pilot, before the cap)."""

    n: int
    n_success: int
    n_time: int
    capped: bool


def stein_n(sd: float, halfwidth: float, n0: int) -> int:
    """Stein's second-stage total: max(n0, ceil((t_{n0-1, 0.975} sd / halfwidth)^2)),
    with sd estimated from the n0 pilot values."""
    quantile = t.ppf((1 + LEVEL) / 2, n0 - 1)
    return max(n0, math.ceil((quantile * sd / halfwidth) ** 2))


def seeds_needed(success, steps, max_steps, replication) -> Plan:
    """The seeds one cell needs, from its pilot's results (arrays [n0])."""
    success = np.asarray(success, dtype=bool)
    n0 = len(success)
    z2 = norm.ppf((1 + LEVEL) / 2) ** 2
    p = (success.sum() + z2 / 2) / (n0 + z2)
    n_success = stein_n(math.sqrt(p * (1 - p)), replication.halfwidth.success, n0)
    capped = capped_times(steps, success, max_steps)
    n_time = stein_n(capped.std(ddof=1), replication.halfwidth.time * capped.mean(), n0)
    wanted = max(n_success, n_time)
    return Plan(
        min(wanted, replication.max_seeds), n_success, n_time, wanted > replication.max_seeds
    )


def pilot_cfg(cfg):
    """The job's config with n_seeds = the pilot size (an ordinary fixed-seed job)."""
    return _with(cfg, n_seeds=cfg.replication.pilot)


def second_stage(cfg) -> list:
    """Per placement of the job, a config with the n_seeds its pilot asks for; prints,
    per cell, the seeds chosen and why. Call after the pilot has been run."""
    specs = trial_specs(pilot_cfg(cfg))
    jobs = []
    for pattern in dict.fromkeys(s.pattern for s in specs):
        keys = {s.key for s in specs if s.pattern == pattern}
        folder = store.partition_dir(cfg.results_dir, cfg.algo.name, pattern, cfg.M)
        pilot = store.stored_rows(cfg.results_dir, folder, keys).to_pandas().sort_values("seed")
        plan = seeds_needed(
            pilot["success"], pilot["steps"], specs[0].params.max_steps, cfg.replication
        )
        print(_explain(cfg, pattern, pilot, plan))
        jobs.append(_with(cfg, n_seeds=plan.n, pattern=[pattern]))
    return jobs


def _explain(cfg, pattern, pilot, plan: Plan) -> str:
    r, first = cfg.replication, cfg.seed_offset
    capped = capped_times(pilot["steps"], pilot["success"], pilot["max_steps"])
    why = (
        f"success ±{r.halfwidth.success:g} needs {plan.n_success}, "
        f"time ±{r.halfwidth.time:.0%} of RMST needs {plan.n_time}"
    )
    limit = f", capped at max_seeds={r.max_seeds}" if plan.capped else ""
    return (
        f"precision {cfg.algo.name} {pattern} M={cfg.M}: pilot seeds {first}-{first + r.pilot - 1}"
        f" solved {int(pilot['success'].sum())}/{len(pilot)}, RMST {capped.mean():.0f}"
        f" (sd {capped.std(ddof=1):.0f}); {why} -> seeds {first}-{first + plan.n - 1}"
        f" ({plan.n}{limit})"
    )


def _with(cfg, n_seeds: int, pattern: list[str] | None = None):
    job = cfg.copy()
    with open_dict(job):
        job.n_seeds = n_seeds
        if pattern is not None:
            job.pattern.names = pattern
    return job
