"""The readings study (issue 17): do the paper's three claims survive its ambiguities?

A *reading* is one answer to the questions the paper leaves open (the alignment sign,
synchronous or sequential updates, the recognition range r', where FAT aims, where the
shepherds start). A stored trial of algorithm A belongs to reading R when every reading
field A reads (:func:`reads_field`) holds R's value, or its default where R does not set
it, and its placement is one of R's; every other parameter is at the report's figure
setting (the paper's values when stored, :mod:`pipeline.report.select`). So the proposed
rule's default trials serve the FAT-offset reading too: it does not read the FAT fields.
Every reading is judged on seeds 0 .. 99 (the paper's 100 initial configurations), so on
the same flocks and starts, however many seeds a store holds for some cells. The readings
(conf/reading/<name>.yaml), algorithms, M values and seeds are read from the preset that
runs the study, conf/experiment/readings.yaml: a new reading is a yaml and a name there.

For each reading and each of the paper's claims (Section 4.3: (1) the proposed rule
succeeds almost always, (2) it is quicker and travels less than the baselines, (3) its time
and path fall with M), :func:`claims` gives a verdict and the numbers that decide it, by
the criteria in :data:`CRITERIA`. Time is the restricted mean time to success (the mean of
min(T, max_steps), :mod:`pipeline.report.survival`: the paper's completion time when every
trial succeeds); path length is over successful trials (Section 4.3). Baselines are
compared with the proposed rule seed by seed (same seed, same flock and start), as in
the main report's paired table.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from pipeline.config import CONF_DIR
from pipeline.report.stats import bootstrap_mean_ci, rng_for, wilson_interval
from pipeline.report.survival import capped_times
from pipeline.report.tables import canonical
from shepherding import Params
from shepherding.algorithms import BASELINE, UNREAD_VALUES, reads

SUCCESS_FLOOR = 0.95
NO_TRIAL = "no stored trial"
HOLDS, PARTLY, FAILS, INCOMPLETE = "holds", "partly", "does not hold", "incomplete"
PRESET = CONF_DIR / "experiment" / "readings.yaml"
# Config groups whose keys are Params fields (a reading sets e.g. shepherd.r_shepherd).
PARAM_GROUPS = ("sheep", "shepherd", "world", "algo")


@dataclass(frozen=True)
class Reading:
    """One reading, as its config conf/reading/<name>.yaml sets it: the Params fields it
    changes (the rest at their defaults) and its placements."""

    name: str
    values: dict
    patterns: tuple[str, ...]


def _reading(name: str) -> Reading:
    """conf/reading/<name>.yaml as a Reading, the readings in its defaults list first."""
    cfg = OmegaConf.load(CONF_DIR / "reading" / f"{name}.yaml")
    values, patterns = {}, None
    for part in [_reading(str(d)) for d in cfg.get("defaults", [])]:
        values |= part.values
        patterns = part.patterns if part.patterns != PAPER_PATTERNS else patterns
    for group in PARAM_GROUPS:
        values |= OmegaConf.to_container(cfg.get(group, OmegaConf.create()))
    if "pattern" in cfg:
        patterns = tuple(cfg.pattern.names)
    return Reading(name, values, patterns or PAPER_PATTERNS)


# The study's design, read from its preset (python -m pipeline.run -m +experiment=readings):
# its readings, algorithms, M values and seeds 0 .. n_seeds - 1 (the paper's 100 initial
# configurations); the proposed rule is the report's reference algorithm.
PAPER_PATTERNS = tuple(OmegaConf.load(CONF_DIR / "pattern" / "all.yaml").names)
_SWEEP = OmegaConf.load(PRESET).hydra.sweeper.params
READINGS = tuple(_reading(name) for name in str(_SWEEP.reading).split(","))
ALGOS = tuple(str(_SWEEP.algo).split(","))
MS = tuple(int(M) for M in str(_SWEEP.M).split(","))
SEEDS = int(OmegaConf.load(PRESET).n_seeds)
PROPOSED = BASELINE
BASELINES = tuple(a for a in ALGOS if a != PROPOSED)
READING_FIELDS = tuple(
    f.name for f in dataclasses.fields(Params) if any(f.name in r.values for r in READINGS)
)
DEFAULTS = {name: getattr(Params(), name) for name in READING_FIELDS}

CRITERIA = {
    1: (
        f"holds if the proposed rule's success rate is at least {SUCCESS_FLOOR:.0%} in "
        "every cell (placement x M); the worst cell is shown with its 95% Wilson interval."
    ),
    2: (
        "per cell (placement x M x baseline) the proposed rule is *quicker* when the 95% "
        "paired interval of the time difference (baseline minus proposed, over every seed "
        "stored for both) lies above 0, *slower* when it lies below 0, and *shorter* / "
        "*longer* likewise for path length (over the seeds both solved). Holds if it is "
        "quicker and shorter in every cell; partly if not, but slower or longer in none; "
        "does not hold if it is slower or longer in some cell."
    ),
    3: (
        "per placement, the proposed rule's time and path at M = 10 against M = 1. Holds "
        "if in every placement both 95% intervals at M = 10 lie wholly below those at "
        "M = 1; partly if every estimate falls but some intervals overlap; does not hold "
        "if some estimate does not fall (or is blank: no success)."
    ),
}
COLUMNS = [
    "reading",
    "claim",
    "verdict",
    "quantity",
    "algo",
    "baseline",
    "pattern",
    "M",
    "value",
    "lo",
    "hi",
    "n",
    "note",
]


def reads_field(algo: str, name: str) -> bool:
    """Whether ``algo`` reads the parameter ``name``: every algorithm reads the common
    ones; the algorithm-specific ones (:data:`UNREAD_VALUES`) only where ``reads`` says."""
    return name not in UNREAD_VALUES or name in reads(algo)


def wanted(reading: Reading, name: str):
    """The value ``reading`` gives the field ``name`` (its default where it sets none)."""
    return reading.values.get(name, DEFAULTS[name])


def memberships(trials: pd.DataFrame, setting: dict) -> dict[str, pd.DataFrame]:
    """{reading name: its trials} among ``trials``, built from each trial's stored fields:
    the latest model version, seeds below :data:`SEEDS`, every parameter but the reading
    fields at the report's figure ``setting`` (:func:`pipeline.report.select.figure_setting`)."""
    base = trials[_at_setting(trials, setting)]
    algos = base["algo"].unique()
    readers = {n: base["algo"].map({a: reads_field(a, n) for a in algos}) for n in READING_FIELDS}
    found = {}
    for reading in READINGS:
        keep = base["pattern"].isin(reading.patterns)
        for name in READING_FIELDS:
            column = base[name] if name in base else pd.Series(DEFAULTS[name], index=base.index)
            keep &= ~readers[name].astype(bool) | (column == wanted(reading, name))
        found[reading.name] = canonical(base[keep])
    return found


def _at_setting(trials: pd.DataFrame, setting: dict) -> pd.Series:
    """Which trials are of the study's design (:data:`ALGOS`, :data:`MS`, seeds below
    :data:`SEEDS`, latest model version) at ``setting`` outside the reading fields; a
    field only some algorithms read (key ``(field, algo)``) is held on that algorithm's."""
    keep = (
        (trials["model_version"] == trials["model_version"].max())
        & trials["algo"].isin(ALGOS)
        & trials["M"].isin(MS)
        & (trials["seed"] < SEEDS)
    )
    for column, value in setting.items():
        name, algo = column if isinstance(column, tuple) else (column, None)
        if name in READING_FIELDS:
            continue
        matches = trials[name] == value
        keep &= matches if algo is None else (trials["algo"] != algo) | matches
    return keep


def beyond_default(found: dict[str, pd.DataFrame]) -> bool:
    """Whether some reading holds a trial the paper reading does not."""
    paper = set(found["paper"]["trial_key"])
    return any(not set(t["trial_key"]) <= paper for t in found.values())


@dataclass(frozen=True)
class Cell:
    """One algorithm x placement x M of a reading, its trials in seed order: seed,
    success, time (min(T, max_steps)) and path per trial [n]; with success's Wilson
    interval. Time and path means with their intervals come from :meth:`ends`."""

    name: str
    seed: np.ndarray
    success: np.ndarray
    time: np.ndarray
    path: np.ndarray

    @property
    def n(self) -> int:
        return len(self.seed)

    @property
    def k(self) -> int:
        return int(self.success.sum())

    @property
    def rate(self) -> float:
        return self.k / self.n

    @functools.cached_property
    def wilson(self) -> tuple[float, float]:
        return wilson_interval(self.k, self.n)

    @functools.cached_property
    def ends(self) -> tuple:
        """(time mean, lo, hi, path mean, lo, hi): time over every trial, path over the
        successes, each with a percentile bootstrap of the mean seeded from the name."""
        won = self.path[self.success]
        (t_lo,), (t_hi,) = bootstrap_mean_ci(self.time, rng_for(f"{self.name}|time"))
        (p_lo,), (p_hi,) = bootstrap_mean_ci(won, rng_for(f"{self.name}|path"))
        return self.time.mean(), t_lo, t_hi, won.mean() if len(won) else np.nan, p_lo, p_hi


def cell_name(reading: Reading, algo: str, pattern: str, M: int) -> str:
    """e.g. ``readings|fat|top_right|M=3|alignment_sign=-1|...``: what the cell's trials
    are, not which reading asked, so a cell shared by readings has one name and one
    set of numbers."""
    fields = [f"{n}={wanted(reading, n)}" for n in READING_FIELDS if reads_field(algo, n)]
    return "|".join(["readings", algo, pattern, f"M={M}", *fields])


def cells_of(reading: Reading, trials: pd.DataFrame, known: dict) -> dict:
    """{(algo, pattern, M): Cell or None (no stored trial)} over the reading's design,
    each Cell made once in ``known`` (name -> Cell) however many readings share it."""
    groups = dict(tuple(trials.groupby(["algo", "pattern", "M"], sort=False)))
    cells = {}
    for key in itertools.product(ALGOS, reading.patterns, MS):
        rows = groups.get(key)
        name = cell_name(reading, *key)
        if name not in known and rows is not None:
            if rows["seed"].duplicated().any():
                raise ValueError(f"readings cell {name} holds a seed twice: trials not told apart")
            capped = capped_times(rows["steps"], rows["success"], rows["max_steps"].to_numpy(float))
            known[name] = Cell(
                name,
                rows["seed"].to_numpy(),
                rows["success"].to_numpy(bool),
                capped,
                rows["path_length"].to_numpy(float),
            )
        cells[key] = known.get(name) if rows is not None else None
    return cells


def pair(prop: Cell, base: Cell) -> tuple | None:
    """(time diff, lo, hi, n_paired, path diff, lo, hi, n_both), baseline minus proposed
    seed by seed: time over every seed stored for both, path over the seeds both solved,
    each with a percentile bootstrap over seeds; None when no seed is in both."""
    _, p, b = np.intersect1d(prop.seed, base.seed, assume_unique=True, return_indices=True)
    if not len(p):
        return None
    name = f"readings-pair|{prop.name}|{base.name}"
    time_diff = base.time[b] - prop.time[p]
    (t_lo,), (t_hi,) = bootstrap_mean_ci(time_diff, rng_for(f"{name}|time"))
    solved = base.success[b] & prop.success[p]
    path_diff = base.path[b][solved] - prop.path[p][solved]
    (p_lo,), (p_hi,) = bootstrap_mean_ci(path_diff, rng_for(f"{name}|path"))
    path = path_diff.mean() if len(path_diff) else np.nan
    return time_diff.mean(), t_lo, t_hi, len(p), path, p_lo, p_hi, len(path_diff)


def claims(found: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """One row per reading x claim x deciding number (:data:`COLUMNS`), and one row
    (quantity ``missing``) per cell a claim needs that the store lacks."""
    known, pairs, rows = {}, {}, []
    for reading in READINGS:
        cells = cells_of(reading, found[reading.name], known)
        for claim, judge in ((1, _claim1), (2, _claim2), (3, _claim3)):
            verdict, numbers, missing = judge(reading, cells, pairs)
            if missing and verdict != FAILS:
                verdict = INCOMPLETE
            for number in numbers + [_missing(*m) for m in missing]:
                rows.append({"reading": reading.name, "claim": claim, "verdict": verdict} | number)
    return pd.DataFrame(rows, columns=COLUMNS).astype({"M": "Int64", "n": "Int64"})


def _number(quantity, value, lo=np.nan, hi=np.nan, n=np.nan, **where) -> dict:
    return {"quantity": quantity, "value": value, "lo": lo, "hi": hi, "n": n, **where}


def _missing(algo, pattern, M, why=NO_TRIAL) -> dict:
    return _number("missing", np.nan, algo=algo, pattern=pattern, M=M, note=why)


def _claim1(reading, cells, _pairs):
    """Claim 1: the proposed rule's worst cell (lowest rate, then lowest Wilson bound)."""
    mine = {(p, M): cells[(PROPOSED, p, M)] for p in reading.patterns for M in MS}
    missing = [(PROPOSED, p, M) for (p, M), c in mine.items() if c is None]
    present = {key: c for key, c in mine.items() if c is not None}
    if not present:
        return INCOMPLETE, [], missing
    (p, M), worst = min(present.items(), key=lambda kv: (kv[1].rate, kv[1].wilson[0]))
    verdict = HOLDS if all(c.rate >= SUCCESS_FLOOR for c in present.values()) else FAILS
    number = _number(
        "success_worst", worst.rate, *worst.wilson, worst.n, algo=PROPOSED, pattern=p, M=M
    )
    return verdict, [number], missing


def _claim2(reading, cells, pairs):
    """Claim 2: the shares of cells where the proposed rule is quicker / shorter (and
    slower / longer), and the cell where its advantage is smallest."""
    missing = [(a, p, M) for (a, p, M), c in cells.items() if c is None]
    found = {}
    for b, p, M in itertools.product(BASELINES, reading.patterns, MS):
        prop, base = cells[(PROPOSED, p, M)], cells[(b, p, M)]
        if prop is None or base is None:
            continue
        if (prop.name, base.name) not in pairs:
            pairs[(prop.name, base.name)] = pair(prop, base)
        if pairs[(prop.name, base.name)] is None:
            missing.append((b, p, M, "no seed stored for both it and proposed"))
        else:
            found[(b, p, M)] = pairs[(prop.name, base.name)]
    if not found:
        return INCOMPLETE, [], missing
    numbers, behind_any = [], False
    for measure, at, better, poorer in (
        ("time", 0, "quicker", "slower"),
        ("path", 4, "shorter", "longer"),
    ):
        n = len(found)
        ahead = sum(v[at + 1] > 0 for v in found.values())
        behind = sum(v[at + 2] < 0 for v in found.values())
        behind_any |= behind > 0
        (b, p, M), v = min(found.items(), key=lambda kv: _smallest(kv[1][at], kv[1][at + 1]))
        numbers += [
            _number(f"{measure}_share_{better}", ahead / n, n=n),
            _number(f"{measure}_share_{poorer}", behind / n, n=n),
            _number(
                f"{measure}_gap_smallest",
                v[at],
                v[at + 1],
                v[at + 2],
                v[at + 3],
                algo=PROPOSED,
                baseline=b,
                pattern=p,
                M=M,
            ),  # fmt: skip
        ]
    ahead_all = all(v[1] > 0 and v[5] > 0 for v in found.values())
    verdict = FAILS if behind_any else HOLDS if ahead_all else PARTLY
    return verdict, numbers, missing


def _smallest(value: float, lo: float) -> tuple:
    """Order for the least favourable cell: no interval first, then the lowest bound."""
    return (not np.isnan(lo), lo if not np.isnan(lo) else value)


def _claim3(reading, cells, _pairs):
    """Claim 3: time and path at M = 1 and M = 10 per placement; the verdict from the
    proposed rule's, the baselines' shown beside it."""
    numbers, missing, falls, apart = [], [], True, True
    for a, p in itertools.product(ALGOS, reading.patterns):
        ends = {M: cells[(a, p, M)] for M in (MS[0], MS[-1])}
        for M, c in ends.items():
            if c is None:
                if a == PROPOSED:
                    missing.append((a, p, M))
                continue
            time, t_lo, t_hi, path, p_lo, p_hi = c.ends
            numbers += [
                _number("time", time, t_lo, t_hi, c.n, algo=a, pattern=p, M=M),
                _number("path", path, p_lo, p_hi, c.k, algo=a, pattern=p, M=M),
            ]
        if a == PROPOSED and None not in ends.values():
            one, ten = ends[MS[0]].ends, ends[MS[-1]].ends
            falls &= bool(ten[0] < one[0] and ten[3] < one[3])
            apart &= bool(ten[2] < one[1] and ten[5] < one[4])
    if not numbers:
        return INCOMPLETE, [], missing
    verdict = FAILS if not falls else HOLDS if apart else PARTLY
    return verdict, numbers, missing


def section(trials: pd.DataFrame, setting: dict, out, progress) -> list[str]:
    """Write readings.csv, readings.md and readings.png into ``out`` when the trials hold
    more than the default reading; returns summary.md's note (none otherwise)."""
    from pipeline.report import readings_figure, readings_text

    start = time.perf_counter()
    found = memberships(trials, setting)
    if not beyond_default(found):
        return []
    progress("writing the readings study (readings.csv, readings.md, readings.png)")
    table = claims(found)
    table.to_csv(out.path("readings.csv"), index=False)
    out.write_text("readings.md", readings_text.render(table, found))
    readings_figure.draw(table, out.path("readings.png"))
    progress(f"readings study in {time.perf_counter() - start:.1f} s")
    return [readings_text.note(table)]
