"""Fig. 1's trajectories: re-simulate a few stored trials from their seed and parameters.

Each chosen trial succeeded at its stored ``steps``, so it is re-run with ``max_steps``
set to that number: a faithful re-run succeeds exactly there, a diverging one is caught
(it stops earlier or fails by then) at no more cost than the stored trial.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from pipeline.trial_rows import params_from_columns
from shepherding import Params, SimulationResult, simulate


@dataclass(frozen=True)
class Replay:
    """A stored trial and its re-simulation: ``matches`` when success and steps agree."""

    algo: str
    pattern: str
    M: int
    seed: int
    stored_steps: int
    params: Params
    result: SimulationResult  # with its trajectory

    @property
    def steps(self) -> int:
        return self.result.steps

    @property
    def success(self) -> bool:
        return self.result.success

    @property
    def matches(self) -> bool:
        return self.success and self.steps == self.stored_steps


def replay(row: pd.Series) -> Replay:
    """Re-simulate one stored successful trial with its trajectory recorded."""
    stored = int(row["steps"])
    params = params_from_columns(row).replace(max_steps=stored)
    algo, pattern, M, seed = str(row["algo"]), str(row["pattern"]), int(row["M"]), int(row["seed"])
    res = simulate(algo, M, pattern, seed, params, record=True)
    return Replay(algo, pattern, M, seed, stored, params, res)
