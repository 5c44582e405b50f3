"""A trial's identity (its key) and its computation into one stored row.

Kept in the installed package so worker processes, local or on a cluster, can import
what they are sent.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import json
import sys
import time

from shepherding import ALGORITHMS, MODEL_VERSION, Params, simulate
from shepherding.algorithms import lookup
from shepherding.placement import canonical
from shepherding.results import metric_values


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """Everything that determines one trial's result.

    ``params`` is kept as the algorithm reads it (:meth:`shepherding.Algorithm.canonical`:
    fields it does not read at one fixed value), so ``algo=fat algo.alpha=1`` and
    ``algo.alpha=0`` are one trial, stored with the alpha FAT uses (0); likewise the ring
    fields for a placement that is not a ring (:func:`shepherding.placement.canonical`)."""

    algo: str
    pattern: str
    M: int
    seed: int
    params: Params

    def __post_init__(self) -> None:
        params = canonical(self.pattern, lookup(self.algo).canonical(self.params))
        object.__setattr__(self, "params", params)

    @functools.cached_property
    def key(self) -> str:
        """Stable hash of what determines the trial: algorithm name (for a plug-in rule,
        module:function@version), placement, M, seed, the parameters it reads and
        model_version. Computed once: the sweep's main process needs it to look the trial
        up, and a worker sent the spec gets it with it (the JSON and hash took a tenth of
        a trial's time outside the kernel).

        The robustness fields enter only when they differ from their defaults
        (:meth:`shepherding.Params.identity`), and the fields the algorithm does not read
        at their canonical values, so paper trials keep the keys they had before either
        existed and stored trials are found again."""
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
    """Simulate one trial (on the fast path when its algorithm can run there); its
    result and identity as one row (partition keys included)."""
    start = time.perf_counter()
    backend = lookup(spec.algo).backends[0]
    res = simulate(spec.algo, spec.M, spec.pattern, spec.seed, spec.params, backend=backend)
    return {
        "algo": spec.algo,
        "pattern": spec.pattern,
        "M": spec.M,
        "seed": spec.seed,
        **metric_values(res),
        **param_columns(spec.params),
        "trial_key": spec.key,
        "model_version": MODEL_VERSION,
        "wall_time_s": time.perf_counter() - start,
    }


def trial_rows(specs: list[TrialSpec]) -> list[dict]:
    """The rows of several trials, computed in order (one task for an executor)."""
    return [trial_row(spec) for spec in specs]


def load_kernel() -> None:
    """Load the compiled kernel into this process (numba's import and its cached
    functions, 0.6 s), as a worker's first trial would: one step of a paper trial, of
    the first algorithm of the table the kernel runs."""
    algorithm = next(name for name in ALGORITHMS if "fast" in lookup(name).backends)
    with _numba_without_blas():
        simulate(algorithm, 1, "bottom_left", 0, Params(max_steps=1), backend="fast")


@contextlib.contextmanager
def _numba_without_blas():
    """numba, loading its NumPy support (numba.np.arraymath) at the first compiled call,
    imports scipy.linalg only to record whether BLAS is there: 0.3 s of the 0.9 s a
    worker took to load the kernel, before its first trial. While numba loads, scipy.linalg
    is unimportable here, so numba records no BLAS. What that changes: np.correlate and
    np.convolve compiled in this process would sum with numba's own loop, not BLAS's
    (the kernel calls neither); np.dot and np.linalg import scipy.linalg again when
    compiled, as before."""
    if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        yield
        return
    sys.modules["scipy.linalg"] = None  # an import of it raises ImportError
    try:
        yield
    finally:
        del sys.modules["scipy.linalg"]
