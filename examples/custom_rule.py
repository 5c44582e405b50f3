"""A target rule of your own, as a plug-in: here the paper's own rule, Eq. (3).

Run it through the sweep like a built-in algorithm (this folder on the Python path):

    PYTHONPATH=examples python -m pipeline.run -m algo=custom \
        algo.rule=custom_rule:nearer_and_far_from_goal algo.version=1 M=1,5

Its trials are stored as ``custom_rule:nearer_and_far_from_goal@1`` and equal the
built-in ``proposed`` trial by trial. Change the rule and bump ``algo.version``: trials
are keyed by the rule's name and your version, so old and new results never mix.
"""

from __future__ import annotations

import numpy as np


def nearer_and_far_from_goal(sheep, shepherds, own, goal, params):
    """xi_k = argmax over the sheep in range of |p_j - x_g| - alpha |p_j - q_k|, Eq. (3).

    sheep [n, 2]: the sheep this shepherd sees (N'_k, as observed, increasing index);
    shepherds [m, 2]: the other shepherds it sees (M'_k); own [2]: where it sees itself;
    goal [2]: x_g; params: the trial's shepherding.Params. Returns the point [2] to
    head for, or None for no target (then v_k1 = 0).
    """
    if len(sheep) == 0:
        return None
    to_goal = np.linalg.norm(sheep - goal, axis=-1)
    to_me = np.linalg.norm(sheep - own, axis=-1)
    return sheep[np.argmax(to_goal - params.alpha * to_me)]
