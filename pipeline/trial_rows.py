"""A trial's identity (its key) and its computation into one stored row.

Kept in the installed package so worker processes, local or on a cluster, can import
what they are sent.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time

from shepherding import MODEL_VERSION, Params, simulate


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """Everything that determines one trial's result."""

    algo: str
    pattern: str
    M: int
    seed: int
    params: Params

    @property
    def key(self) -> str:
        """Stable hash of algorithm, placement, M, seed, every parameter and model_version.

        The robustness fields enter only when they differ from their defaults
        (:meth:`shepherding.Params.identity`), so a plain trial keeps the key it had
        before they existed and stored trials are found again."""
        identity = {
            "algo": self.algo,
            "pattern": self.pattern,
            "M": self.M,
            "seed": self.seed,
            "params": self.params.identity(),
            "model_version": MODEL_VERSION,
        }
        text = json.dumps(identity, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:24]


def param_columns(params: Params) -> dict:
    """Params as flat columns named after its fields; the pair ``goal`` as goal_x, goal_y."""
    columns = params.as_dict()
    columns["goal_x"], columns["goal_y"] = columns.pop("goal")
    return columns


def params_from_columns(row) -> Params:
    """Inverse of :func:`param_columns` for a stored row (a mapping or pandas Series)."""
    names = [f.name for f in dataclasses.fields(Params) if f.name != "goal"]
    return Params(goal=(row["goal_x"], row["goal_y"]), **{n: row[n] for n in names})


def trial_row(spec: TrialSpec) -> dict:
    """Simulate one trial; its result and identity as one row (partition keys included)."""
    start = time.perf_counter()
    res = simulate(spec.algo, spec.M, spec.pattern, spec.seed, spec.params)
    return {
        "algo": spec.algo,
        "pattern": spec.pattern,
        "M": spec.M,
        "seed": spec.seed,
        "success": res.success,
        "steps": res.steps,
        "path_length": res.path_length,
        "sheep_in_goal": res.sheep_in_goal,
        **param_columns(spec.params),
        "trial_key": spec.key,
        "model_version": MODEL_VERSION,
        "wall_time_s": time.perf_counter() - start,
    }


def trial_rows(specs: list[TrialSpec]) -> list[dict]:
    """The rows of several trials, computed in order (one task for an executor)."""
    return [trial_row(spec) for spec in specs]
