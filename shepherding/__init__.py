"""Communication-free shepherding with multiple steering agents (Li, Ogura, Wakamiya).

A NumPy reference that follows the paper's equations (:func:`step`) and a compiled
trial loop proven equal to it (:func:`simulate`, ``backend="fast"``). The robustness
studies (failing shepherds, noisy sensing) are :class:`Params` fields, modelled in
:mod:`shepherding.faults` and :mod:`shepherding.sensing`. :func:`plot_trial` draws a
recorded trial on a matplotlib axes (imported on first use, so simulating needs no
matplotlib import).
"""

from shepherding.algorithms import ALGORITHMS, Algorithm
from shepherding.choices import PATTERNS
from shepherding.params import MODEL_VERSION, Params
from shepherding.placement import initial_state
from shepherding.reference import step
from shepherding.results import SimulationResult, Trajectory
from shepherding.simulation import simulate

__version__ = "0.1.0"

__all__ = [
    "ALGORITHMS",
    "Algorithm",
    "MODEL_VERSION",
    "PATTERNS",
    "Params",
    "SimulationResult",
    "Trajectory",
    "initial_state",
    "plot_trial",
    "simulate",
    "step",
]


def __getattr__(name: str):
    if name == "plot_trial":
        from shepherding.drawing import plot_trial

        return plot_trial
    raise AttributeError(f"module 'shepherding' has no attribute {name!r}")
