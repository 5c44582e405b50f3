"""What each shepherd algorithm is, as data: one row per algorithm.

Every algorithm moves its shepherds by v_k = d1 v_k1 + d2 v_k2 + d3 v_k3 + d4 v_k4
(Section 3); they differ only in the target xi_k of v_k1 = phi(xi_k - q_k) and in which
sheep v_k2 (Eq. 4) averages over. A row says which target rule it uses, whether the
rule's closeness weight is ``alpha`` (else 0), and whether v_k2 sees through occlusion;
what :class:`Params` fields it reads follows from those, and the trial key holds only
those (:meth:`Algorithm.canonical`). Both back ends branch on these fields, never on a
name. The report's labels, colours, markers and legend order come from here too.

A researcher's own target rule is a plug-in, named ``"module:function@version"``
(:func:`plugin`); it runs on the reference back end only.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass

# The target rules: "scored" is Eq. (3), argmax over N'_k of |p_j - x_g| - w |p_j - q_k|
# (w = alpha if the row is weighted, else 0); "ots_printed" is Section 4.2.4's xi^ots as printed;
# "ots_behind" collects from behind the straggler (Strombom et al. 2014); "plugin" is a
# user's function (:func:`plugin`). The kernel's branch codes are the positions here.
TARGET_RULES = ("scored", "ots_printed", "ots_behind", "plugin")
# The Params fields only some algorithms read, and the value a trial of an algorithm that
# does not read one is named and stored with (alpha 0: what the baselines' configs have
# always stored; the others: the paper's values).
UNREAD_VALUES = {
    "alpha": 0.0,
    "theta": 0.05,
    "ots_radius": 25.0,
    "ots_offset": 4.0,
    "target_offset": 0.0,
    "target_scope": "in_range",
}
PLUGIN_PATTERN = re.compile(r"^([A-Za-z_][\w.]*):([A-Za-z_]\w*)@([\w.+-]+)$")


@dataclass(frozen=True)
class Algorithm:
    """One shepherd algorithm: its rule and how the report draws it.

    target: one of TARGET_RULES; weighted: the scored rule's weight is alpha (else 0);
    occluded_repulsion: v_k2 averages over N'_k,occ (Section 4.2.3, angle theta) instead
    of N'_k; rule: the plug-in function (target "plugin" only).
    """

    name: str
    label: str
    colour: str
    marker: str
    dashed: bool
    target: str
    weighted: bool
    occluded_repulsion: bool
    description: str
    rule: Callable | None = None

    def __post_init__(self) -> None:
        if self.target not in TARGET_RULES:
            raise ValueError(
                f"target={self.target!r} is not known: use one of {', '.join(TARGET_RULES)}"
            )

    @property
    def reads(self) -> frozenset[str]:
        """The algorithm-specific Params fields this algorithm reads (of UNREAD_VALUES)."""
        if self.target == "plugin":
            return frozenset(UNREAD_VALUES)
        fields = {"alpha"} if self.target == "scored" and self.weighted else set()
        fields |= {"theta"} if self.occluded_repulsion else set()
        fields |= {"ots_radius", "ots_offset"} if self.target.startswith("ots") else set()
        fields |= {"target_offset", "target_scope"} if self.farthest else set()
        return frozenset(fields)

    @property
    def farthest(self) -> bool:
        """Whether it aims at the sheep farthest from the goal (FAT, FAT-OCC: the scored rule
        without weight), whose target_offset and target_scope it then reads (the first
        author's harness aims 2 behind the farthest of all sheep)."""
        return self.target == "scored" and not self.weighted

    @property
    def backends(self) -> tuple[str, ...]:
        """The back ends that can run it: a plug-in runs on the reference only."""
        return ("reference",) if self.target == "plugin" else ("fast", "reference")

    def canonical(self, params):
        """``params`` with every field this algorithm does not read at UNREAD_VALUES, so
        trials that differ only in what is not read are one trial (and keep the keys
        they had before this reduction)."""
        unread = {
            name: value
            for name, value in UNREAD_VALUES.items()
            if name not in self.reads and getattr(params, name) != value
        }
        return params.replace(**unread) if unread else params


def _row(name, label, colour, marker, target, weighted, occluded, description, dashed=False):
    """An Algorithm from one line of TABLE (its columns in the order they read best)."""
    return Algorithm(name, label, colour, marker, dashed, target, weighted, occluded, description)


# fmt: off
TABLE = (
    _row("proposed", "Proposed", "#1f77b4", "o", "scored", True, False,
         "Eq. (3) with closeness weight alpha (the paper's alpha = 1)"),
    _row("fat", "FAT", "#ff7f0e", "s", "scored", False, False,
         "farthest-agent targeting: Eq. (3) with alpha = 0"),
    _row("fat_occ", "FAT-OCC", "#2ca02c", "^", "scored", False, True,
         "FAT whose v_k2 (Eq. 4) averages over the sheep not occluded (Section 4.2.3)"),
    _row("ots", "OTS (as printed)", "#9467bd", "D", "ots_printed", False, False,
         "online target switching as the paper prints xi^ots (Section 4.2.4)"),
    _row("ots_strombom", "OTS-Strömbom (ours)", "#8c564b", "v", "ots_behind", False, False,
         "OTS collecting from behind the straggler (Strombom et al. 2014; ours)", dashed=True),
)
# fmt: on
BUILT_IN = {a.name: a for a in TABLE}
ALGORITHMS = tuple(BUILT_IN)  # legend and table order
BASELINE = "proposed"  # the report's default reference for paired differences
PLUGIN_STYLE = {"colour": "#7f7f7f", "marker": "X"}


def lookup(algorithm) -> Algorithm:
    """The Algorithm for a built-in name, a plug-in name ``module:function@version``, or
    an Algorithm itself; a one-line ValueError for anything else."""
    if isinstance(algorithm, Algorithm):
        return algorithm
    if algorithm in BUILT_IN:
        return BUILT_IN[algorithm]
    if isinstance(algorithm, str) and PLUGIN_PATTERN.match(algorithm):
        return plugin(algorithm)
    raise ValueError(
        f"algorithm={algorithm!r} is not known: use one of {', '.join(ALGORITHMS)}, "
        "or a plug-in rule as module:function@version"
    )


@functools.cache
def plugin(name: str) -> Algorithm:
    """A user's target rule named ``module:function@version`` as an Algorithm.

    The function is called once per shepherd and step, as
    ``rule(sheep, shepherds, own, goal, params)`` with what that shepherd observes:
    sheep [n, 2], the sheep in its range N'_k in increasing index; shepherds [m, 2], the
    other shepherds in its range M'_k; own [2], where it sees itself; goal [2], x_g;
    params, the trial's :class:`Params`. It returns the point xi_k [2] to head for, or
    None for no target (v_k1 = 0). The version is the user's: bump it whenever the
    function's results change, since trials are keyed by the whole name.
    """
    match = PLUGIN_PATTERN.match(name)
    if match is None:
        raise ValueError(f"algo.rule={name!r} is not a plug-in name: use module:function@version")
    module_name, function_name, _ = match.groups()
    try:
        rule = getattr(importlib.import_module(module_name), function_name)
    except (ImportError, AttributeError) as err:
        raise ValueError(
            f"algo.rule={module_name}:{function_name} cannot be loaded: {err}"
        ) from None
    if not callable(rule):
        raise ValueError(f"algo.rule={module_name}:{function_name} is not a function")
    return dataclasses.replace(
        _row(
            name,
            name,
            PLUGIN_STYLE["colour"],
            PLUGIN_STYLE["marker"],
            "plugin",
            False,
            False,
            f"plug-in target rule {module_name}.{function_name}",
        ),
        rule=rule,
    )


def style(name: str) -> dict:
    """How the report draws an algorithm: {label, colour, marker, dashed}."""
    try:
        row = lookup(name)
    except ValueError:  # a stored plug-in whose module is not importable here
        return {"label": name, **PLUGIN_STYLE, "dashed": False}
    return {"label": row.label, "colour": row.colour, "marker": row.marker, "dashed": row.dashed}


def reads(name: str) -> frozenset[str]:
    """The algorithm-specific fields ``name`` reads; every one for a stored plug-in whose
    module is not importable here."""
    try:
        return lookup(name).reads
    except ValueError:
        return frozenset(UNREAD_VALUES)


def order(names) -> list[str]:
    """``names`` in legend order: the built-ins as listed, then the rest by name."""
    present = set(names)
    return [a for a in ALGORITHMS if a in present] + sorted(present - set(ALGORITHMS))
