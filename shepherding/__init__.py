"""Communication-free shepherding with multiple steering agents (Li, Ogura, Wakamiya).

A NumPy reference that follows the paper's equations (:func:`step`) and a compiled
trial loop proven equal to it (:func:`simulate`, ``backend="fast"``). The robustness
studies (failing shepherds, noisy sensing) are :class:`Params` fields, modelled in
:mod:`shepherding.faults` and :mod:`shepherding.sensing`.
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
    "simulate",
    "step",
]
