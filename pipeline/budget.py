"""Start-up guards for work that cannot fit or finish: estimates made before any trial.

Memory per trial follows from N, M and whether paths are recorded (the kernel's state
and scratch arrays, :mod:`shepherding.kernel`, plus a noise block when sensing is noisy);
time from N^2 x steps: each step compares every agent with every other, so a step costs
((N + M) / (N0 + M0))^2 steps of the paper's size (N0 = 50 sheep, M0 = 5 shepherds). A
sweep is measured in such *trial-steps* (an upper bound: a trial stops when the flock is
home) against ``budget.trial_steps``; above it the sweep runs only with ``confirm=true``.
"""

from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass

from shepherding.sensing import MAX_BLOCK_VALUES

PAPER_AGENTS = 50 + 5  # the paper's flock and M = 5: the unit of a trial-step
# A paper-size step took 15-53 us on this 2-core machine under load (benchmarks/sweep.py
# measures the real figure); 30 us makes the time estimate about right for every rule.
SECONDS_PER_TRIAL_STEP = 30e-6
WORKER_BYTES = 300e6  # one worker process: Python, NumPy, pandas and the loaded kernel
BYTES_PER_SHEEP = 8 * 40  # state, previous move, moves, per-sheep scratch (float64/int64)
BYTES_PER_SHEPHERD = 8 * 16


@dataclass(frozen=True)
class Job:
    """What the estimates read of one job."""

    N: int
    M: int
    max_steps: int
    trials: int
    noisy: bool


def trial_bytes(N: int, M: int, max_steps: int, record: bool = False, noisy: bool = False):
    """Bytes one trial holds at once: the kernel's arrays, a noise block of at most
    MAX_BLOCK_VALUES values when noisy, and with ``record`` the paths
    [max_steps + 1, N + M, 2]."""
    size = BYTES_PER_SHEEP * N + BYTES_PER_SHEPHERD * M
    if noisy:
        size += 8 * min(MAX_BLOCK_VALUES, 32 * M * (N + M) * 2)
    if record:
        size += 8 * (max_steps + 1) * (N + M) * 2
    return size


def trial_steps(job: Job) -> float:
    """The job's work in paper-size trial-steps (an upper bound)."""
    return job.trials * job.max_steps * ((job.N + job.M) / PAPER_AGENTS) ** 2


def available_bytes() -> float:
    """Memory the kernel can still hand out (MemAvailable), or infinity when unknown."""
    try:
        with open("/proc/meminfo") as info:
            for line in info:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):
        return math.inf


def check(jobs: list[Job], workers: int, budget: float, confirm: bool) -> None:
    """A one-line ValueError when the largest trial would not fit in memory on
    ``workers`` workers, or when the sweep exceeds ``budget`` trial-steps without
    ``confirm``."""
    biggest = max(jobs, key=lambda j: trial_bytes(j.N, j.M, j.max_steps, noisy=j.noisy))
    need = workers * (WORKER_BYTES + trial_bytes(biggest.N, biggest.M, biggest.max_steps))
    have = available_bytes()
    if need > have:
        raise ValueError(
            f"sheep.N={biggest.N} M={biggest.M} needs about {_bytes(need)} on {workers} "
            f"worker(s), more than the {_bytes(have)} of memory available: use a smaller "
            "sheep.N or M, or fewer workers"
        )
    work = sum(trial_steps(j) for j in jobs)
    if work > budget and not confirm:
        trials = sum(j.trials for j in jobs)
        hours = work * SECONDS_PER_TRIAL_STEP / 3600
        raise ValueError(
            f"this sweep is up to {work:.2g} trial-steps ({trials} trials of up to "
            f"{max(j.max_steps for j in jobs)} steps, N up to {max(j.N for j in jobs)}, "
            f"M up to {max(j.M for j in jobs)}: about {hours:,.3g} CPU-hours), above "
            f"budget.trial_steps={budget:g}: add confirm=true to run it"
        )


READ = ("sheep.N", "M", "world.max_steps", "n_seeds", "patterns", "noise.sigma")


def jobs_of(values: dict[str, list], others: int) -> list[Job]:
    """Every combination of the values of READ (patterns: the number of placements),
    each with its number of trials; ``others``: how many combinations the swept keys
    that the estimates do not read make (algorithms, alpha, ...)."""
    return [
        Job(N, M, steps, others * seeds * patterns, sigma > 0)
        for N, M, steps, seeds, patterns, sigma in itertools.product(*(values[k] for k in READ))
    ]


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"
