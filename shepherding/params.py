"""Model parameters: the paper's Section 4.1 defaults, frozen and validated.

The robustness extensions (failing shepherds, noisy sensing; journal version of the
paper) are extra fields whose defaults give the plain model exactly: see
:data:`EXTENSION_DEFAULTS` and :meth:`Params.identity`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

# Bump when a change to the model alters any trial's result: stored trials of an
# older version are never reused or pooled with newer ones. Enforced by
# tests/test_golden.py; after a bump pin the new results: python -m tests.golden --regenerate
MODEL_VERSION = 1

FAULT_MODES = ("freeze", "remove")
UPDATES = ("synchronous", "sequential")
TARGET_SCOPES = ("in_range", "all")
# The text fields and the values they may take.
CHOICES = {"fault_mode": FAULT_MODES, "update": UPDATES, "target_scope": TARGET_SCOPES}
# Every float field must be >= 0 (a few > 0, see Params.__post_init__) but these.
SIGNED: tuple[str, ...] = ("ring_base_x", "ring_base_y")
# The fields every trial key holds: the model's when keys were first defined. Do not add
# to this list. Every field added since is an extension (EXTENSION_DEFAULTS, below).
KEYED_FIELDS = (
    "N",
    "sheep_radius",
    "c1",
    "c2",
    "c3",
    "c4",
    "r",
    "goal",
    "goal_radius",
    "r_floor",
    "d1",
    "d2",
    "d3",
    "d4",
    "r_shepherd",
    "alpha",
    "theta",
    "ots_radius",
    "ots_offset",
    "alignment_sign",
    "max_steps",
    "placement_distance",
    "placement_spread",
    "ring_jitter",
)


@dataclass(frozen=True)
class Params:
    """Every number that shapes a trial (paper, Section 4.1, unless noted).

    Sheep: ``N`` sheep start uniformly over the disc of radius ``sheep_radius`` at the
    origin and move by ``c1 u1 + c2 u2 + c3 u3 + c4 u4`` (Eq. 1) seeing within ``r``.
    Shepherds move by ``d1 v1 + d2 v2 + d3 v3 + d4 v4`` seeing within ``r_shepherd`` (r').
    ``alpha`` weights closeness in the target rule (Eq. 3); ``theta`` is FAT-OCC's
    occlusion angle; ``ots_radius`` / ``ots_offset`` are OTS's R^ots and d^ots.
    ``alignment_sign`` is the sign in front of the alignment mean (the paper prints -1).
    ``r_floor`` is the modified psi's floor radius. Placement geometry (not given by the
    paper; our defaults): clusters of radius ``placement_spread`` centred
    ``placement_distance`` from the origin, or a ring of that radius with each shepherd
    moved within ``ring_jitter``.

    Robustness (ours, the journal version's studies): ``fault_count`` shepherds, drawn
    from the trial's seed, fail at step ``fault_step`` (their moves v(t) for t >=
    fault_step are zero); ``fault_mode`` "freeze" leaves them standing (still repelling
    sheep and seen by the others), "remove" takes them out of the world. With
    fault_count = 0 the step and mode change nothing and are set to their defaults, so
    equal trials have equal Params. ``noise_sigma``: standard deviation, per coordinate,
    of the Gaussian error in every position a shepherd observes (0: exact sensing). A
    fault_count above M is refused where M is known (:func:`shepherding.choices.check_trial`).

    Readings (issue 17: the first author's public harness, github.com/argyili/
    shepherding-public, answers some of the paper's silences differently): ``update``
    "synchronous" (the paper's equations: every agent moves from the state at t) or
    "sequential" (the harness: sheep, then shepherds, move one at a time in index order,
    each from the world as it stands at its turn); FAT and FAT-OCC aim ``target_offset``
    behind the chosen sheep, at p + offset phi(p - x_g) (harness: 2), choosing it among the
    sheep in range (``target_scope`` "in_range", Eq. 3) or among "all" sheep (harness).
    The ring placements (:mod:`shepherding.placement`) start the shepherds on a hollow ring
    of radii ``ring_inner`` .. ``ring_outer`` around (``ring_base_x``, ``ring_base_y``).
    """

    N: int = 50
    sheep_radius: float = 80.0
    c1: float = 100.0
    c2: float = 0.5
    c3: float = 2.0
    c4: float = 400.0
    r: float = 20.0
    goal: tuple[float, float] = (50.0, 50.0)
    goal_radius: float = 20.0
    r_floor: float = 3.0
    d1: float = 2.5
    d2: float = 100.0
    d3: float = 1.0
    d4: float = 2.0
    r_shepherd: float = 100.0
    alpha: float = 1.0
    theta: float = 0.05
    ots_radius: float = 25.0
    ots_offset: float = 4.0
    alignment_sign: int = -1
    max_steps: int = 3000
    placement_distance: float = 100.0
    placement_spread: float = 15.0
    ring_jitter: float = 4.5
    fault_count: int = 0
    fault_step: int = 100
    fault_mode: str = "freeze"
    noise_sigma: float = 0.0
    update: str = "synchronous"
    target_offset: float = 0.0
    target_scope: str = "in_range"
    ring_base_x: float = -50.0
    ring_base_y: float = -50.0
    ring_inner: float = 40.0
    ring_outer: float = 60.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _coerce(f.name, getattr(self, f.name), f.type))
        for name, allowed in CHOICES.items():
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"{name}={getattr(self, name)!r} is not known: use one of {', '.join(allowed)}"
                )
        for name in ("fault_count", "fault_step"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}={getattr(self, name)} is not allowed: must be >= 0")
        if self.fault_count == 0:  # no one fails: when and how mean nothing
            object.__setattr__(self, "fault_step", EXTENSION_DEFAULTS["fault_step"])
            object.__setattr__(self, "fault_mode", EXTENSION_DEFAULTS["fault_mode"])
        if self.noise_sigma == 0:
            object.__setattr__(self, "noise_sigma", 0.0)  # not -0.0
        if self.N < 1:
            raise ValueError(f"N={self.N} is not allowed: need at least 1 sheep")
        if self.max_steps < 1:
            raise ValueError(f"max_steps={self.max_steps} is not allowed: must be >= 1")
        if self.alignment_sign not in (-1, 1):
            raise ValueError(f"alignment_sign={self.alignment_sign} is not allowed: use -1 or +1")
        for name in ("sheep_radius", "r", "goal_radius", "r_floor", "r_shepherd"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name}={getattr(self, name)} is not allowed: must be > 0")
        for name in (f.name for f in dataclasses.fields(self) if f.type == "float"):
            if name not in SIGNED and getattr(self, name) < 0:
                raise ValueError(f"{name}={getattr(self, name)} is not allowed: must be >= 0")
        if self.ring_outer < self.ring_inner:
            raise ValueError(
                f"ring_outer={self.ring_outer} is not allowed: "
                f"must be >= ring_inner={self.ring_inner}"
            )

    def replace(self, **changes) -> Params:
        """A copy with some fields changed (validated like a new one)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Field name -> value, with ``goal`` as a tuple."""
        return {name: getattr(self, name) for name in FIELD_NAMES}

    def identity(self) -> dict:
        """:meth:`as_dict` without the extension fields at their defaults: what names a
        trial, unchanged for every trial of the plain model."""
        return {
            name: value
            for name, value in self.as_dict().items()
            if name not in EXTENSION_DEFAULTS or value != EXTENSION_DEFAULTS[name]
        }

    @property
    def faulty(self) -> bool:
        """Whether some shepherds fail."""
        return self.fault_count > 0

    @property
    def noisy(self) -> bool:
        """Whether the shepherds' observations carry noise."""
        return self.noise_sigma > 0


FIELD_NAMES = tuple(f.name for f in dataclasses.fields(Params))  # in the class's order

# The extension fields (every one not in KEYED_FIELDS) at their defaults, the values at
# which they change nothing (the paper's model): a trial's identity leaves them out at
# these values, so trials stored before a field existed keep their keys, and a stored
# file that lacks its column is read at its default (pipeline.store).
EXTENSION_DEFAULTS = {
    f.name: f.default for f in dataclasses.fields(Params) if f.name not in KEYED_FIELDS
}


def _coerce(name: str, value, kind: str):
    """``value`` as the field's type (int, float, str or a float pair), finite, or ValueError."""
    if kind == "str":
        if not isinstance(value, str):
            raise ValueError(f"{name}={value!r} is not allowed: must be text")
        return value
    if isinstance(value, str | bytes):
        raise ValueError(f"{name}={value!r} is not allowed: must be a number, not text")
    if kind == "tuple[float, float]":
        try:
            pair = tuple(float(v) for v in value)
        except (TypeError, ValueError):
            pair = ()
        if len(pair) != 2 or not all(math.isfinite(v) for v in pair):
            raise ValueError(f"{name}={value!r} is not allowed: give two finite numbers (x, y)")
        return pair
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not math.isfinite(number):
        raise ValueError(f"{name}={value!r} is not allowed: must be a finite number")
    if kind == "int":
        if not number.is_integer():
            raise ValueError(f"{name}={value!r} is not allowed: must be a whole number")
        return int(number)
    return number
