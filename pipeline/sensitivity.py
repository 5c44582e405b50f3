"""Global sensitivity analysis: a design of parameter points, stored with its study, run as
ordinary trials, and the sensitivity indices computed back from the stored trials.

A *study* is one algorithm at one M over its placements: a design of points in the box of
its factors (SALib: Saltelli's sampling of a scrambled Sobol' sequence for Sobol' indices,
Saltelli 2002; Morris's one-at-a-time trajectories for elementary effects, Morris 1991 and
Campolongo et al. 2007), each point run on every placement for the seeds seed_offset ..
seed_offset + seeds_per_point - 1 (the same flocks at every point: common random numbers).
Every point x placement x seed is an ordinary trial, keyed, cached and stored like any
other, so a study resumes and a rerun runs only what is missing. The design is stored
under ``<results_dir>/sensitivity/<study>/`` as ``design.parquet`` (page checksums) and
``study.json`` (the study's settings), each written atomically, so the report rebuilds the
same indices from the store alone. Each placement is analysed on its own.

The output measures of a design point (:func:`point_outputs`) are its success rate, its
restricted mean time to success and its mean path length over its trials.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import warnings
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from omegaconf import OmegaConf

from pipeline.trial_rows import TrialSpec
from shepherding import Params

METHODS = ("sobol", "morris")
# Model parameters a study can vary: the real-valued fields of Params.
FACTOR_FIELDS = tuple(f.name for f in dataclasses.fields(Params) if f.type == "float")
SETTINGS = (
    "factors",
    "method",
    "base_samples",
    "seeds_per_point",
    "design_seed",
    "second_order",
    "num_levels",
)
LOWEST = {"base_samples": 2, "num_levels": 2, "seeds_per_point": 1}  # design_seed: 0
MEASURES = ("success_rate", "completion_time", "path_length")
STUDIES_DIR, DESIGN_FILE, RECORD_FILE = "sensitivity", "design.parquet", "study.json"
# SALib's intervals are index -/+ z x (bootstrap standard error); 200 resamples estimate
# a standard error well (Efron & Tibshirani 1993, sec. 6.4: 50-200 suffice).
N_RESAMPLES, LEVEL = 200, 0.95
CONF_DIR = Path(__file__).resolve().parent.parent / "conf"


@dataclass(frozen=True)
class Study:
    """Everything that determines a study's design and trials (checked on creation).

    ``factors``: (parameter, low, high) per factor, each varied uniformly over [low, high];
    ``params``: the model's values at every point but for the factors. Sobol' designs have
    base_samples x (2 x factors + 2) points with ``second_order`` (else x (factors + 2));
    Morris designs base_samples trajectories of factors + 1 points on ``num_levels`` levels.
    """

    method: str
    factors: tuple[tuple[str, float, float], ...]
    base_samples: int
    seeds_per_point: int
    seed_offset: int
    design_seed: int
    second_order: bool
    num_levels: int
    algo: str
    M: int
    patterns: tuple[str, ...]
    params: Params

    def __post_init__(self) -> None:
        _check_method(self.method)
        _check_factors({name: [lo, hi] for name, lo, hi in self.factors})
        _check_whole("base_samples", self.base_samples, LOWEST["base_samples"])
        if self.method == "sobol":
            _check_sobol_base(self.base_samples)
        _check_whole("seeds_per_point", self.seeds_per_point, LOWEST["seeds_per_point"])
        _check_whole("design_seed", self.design_seed, 0)
        _check_whole("num_levels", self.num_levels, LOWEST["num_levels"])
        _check_bool("second_order", self.second_order)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _, _ in self.factors)

    @property
    def seeds(self) -> range:
        return range(self.seed_offset, self.seed_offset + self.seeds_per_point)

    @property
    def n_points(self) -> int:
        d = len(self.factors)
        if self.method == "morris":
            return self.base_samples * (d + 1)
        return self.base_samples * (2 * d + 2 if self.second_order else d + 2)

    @property
    def n_trials(self) -> int:
        return self.n_points * len(self.patterns) * self.seeds_per_point

    def problem(self) -> dict:
        """SALib's problem definition."""
        return {
            "num_vars": len(self.factors),
            "names": list(self.names),
            "bounds": [[lo, hi] for _, lo, hi in self.factors],
        }

    def record(self) -> dict:
        """The settings as JSON values; a method's own settings only (Sobol':
        second_order, Morris: num_levels), and the model's values but for the factors."""
        params = {k: v for k, v in self.params.as_dict().items() if k not in self.names}
        params["goal"] = list(params["goal"])
        own = {"second_order": self.second_order} if self.method == "sobol" else {}
        own = own or {"num_levels": self.num_levels}
        return {
            "method": self.method,
            "factors": [[name, lo, hi] for name, lo, hi in self.factors],  # in design order
            "base_samples": self.base_samples,
            **own,
            "seeds_per_point": self.seeds_per_point,
            "seed_offset": self.seed_offset,
            "design_seed": self.design_seed,
            "algo": self.algo,
            "M": self.M,
            "patterns": list(self.patterns),
            "params": params,
        }

    @property
    def id(self) -> str:
        """Stable hash of :meth:`record`."""
        text = json.dumps(self.record(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    @property
    def folder_name(self) -> str:
        return f"{self.method}-{self.algo}-M={self.M}-{self.id}"

    @classmethod
    def from_record(cls, record: dict) -> Study:
        factors = tuple((name, float(lo), float(hi)) for name, lo, hi in record["factors"])
        params = dict(record["params"], goal=tuple(record["params"]["goal"]))
        params.update({name: lo for name, lo, _ in factors})
        return cls(
            method=record["method"],
            factors=factors,
            base_samples=record["base_samples"],
            seeds_per_point=record["seeds_per_point"],
            seed_offset=record["seed_offset"],
            design_seed=record["design_seed"],
            second_order=record.get("second_order", True),
            num_levels=record.get("num_levels", 4),
            algo=record["algo"],
            M=record["M"],
            patterns=tuple(record["patterns"]),
            params=Params(**params),
        )


def is_study(cfg) -> bool:
    """Whether a Hydra job is a sensitivity study (``+experiment=sensitivity``)."""
    return OmegaConf.select(cfg, "sensitivity") is not None


def study_from_cfg(cfg, params: Params, patterns: list[str]) -> Study:
    """The study of one Hydra job (one algorithm and M), from its ``sensitivity`` settings."""
    settings = OmegaConf.to_container(cfg.sensitivity)
    unknown = sorted(set(settings) - set(SETTINGS))
    if unknown:
        raise ValueError(
            f"sensitivity.{unknown[0]} is not a setting: sensitivity has {', '.join(SETTINGS)}"
        )
    factors = settings["factors"]
    _check_factors(factors)
    return Study(
        method=settings["method"],
        factors=tuple((name, float(lo), float(hi)) for name, (lo, hi) in factors.items()),
        base_samples=settings["base_samples"],
        seeds_per_point=settings["seeds_per_point"],
        seed_offset=cfg.seed_offset,
        design_seed=settings["design_seed"],
        second_order=settings["second_order"],
        num_levels=settings["num_levels"],
        algo=cfg.algo.name,
        M=cfg.M,
        patterns=tuple(patterns),
        params=params,
    )


def job_specs(cfg, params: Params, patterns: list[str]) -> list[TrialSpec]:
    """Every trial of a sensitivity job, from its design (stored first, so the report finds
    it; a stored design is reused, so a resumed study runs the same points), each once."""
    study = study_from_cfg(cfg, params, patterns)
    design = stored_design(cfg.results_dir, study)
    print(
        f"sensitivity study {study.folder_name}: {study.n_points} points x "
        f"{len(study.patterns)} placements x {study.seeds_per_point} seeds = "
        f"{study.n_trials} trials; design in {study_dir(cfg.results_dir, study)}"
    )
    return list({spec.key: spec for spec in trial_specs(study, design)}.values())


# -- the design ------------------------------------------------------------------------


def make_design(study: Study) -> np.ndarray:
    """The design matrix [n_points, factors], from SALib with the study's design_seed."""
    if study.method == "sobol":
        from SALib.sample import sobol

        design = sobol.sample(
            study.problem(),
            study.base_samples,
            calc_second_order=study.second_order,
            seed=study.design_seed,
        )
    else:
        from SALib.sample import morris

        design = morris.sample(
            study.problem(), study.base_samples, num_levels=study.num_levels, seed=study.design_seed
        )
    return np.asarray(design, dtype=float)


def point_params(study: Study, design: np.ndarray) -> list[Params]:
    """The model's values at each design point."""
    return [
        dataclasses.replace(study.params, **dict(zip(study.names, map(float, row), strict=True)))
        for row in design
    ]


def trial_specs(study: Study, design: np.ndarray) -> list[TrialSpec]:
    """Every trial of the study: design point x placement x seed, in that order."""
    return [
        TrialSpec(study.algo, pattern, study.M, seed, params)
        for params in point_params(study, design)
        for pattern in study.patterns
        for seed in study.seeds
    ]


def trial_index(study: Study, design: np.ndarray) -> pd.DataFrame:
    """The study's trials as rows (trial_key, point, pattern, seed)."""
    specs = trial_specs(study, design)
    per_point = len(study.patterns) * study.seeds_per_point
    return pd.DataFrame(
        {
            "trial_key": [s.key for s in specs],
            "point": np.repeat(np.arange(len(design)), per_point),
            "pattern": [s.pattern for s in specs],
            "seed": [s.seed for s in specs],
        }
    )


# -- storing the design ----------------------------------------------------------------


def studies_root(results_dir) -> Path:
    return Path(results_dir) / STUDIES_DIR


def study_dir(results_dir, study: Study) -> Path:
    return studies_root(results_dir) / study.folder_name


def stored_design(results_dir, study: Study) -> np.ndarray:
    """The study's design as stored under ``results_dir``; made and stored if it is not
    (or if the stored copy is damaged: the same seed gives the same design again)."""
    folder = study_dir(results_dir, study)
    if (folder / RECORD_FILE).exists():
        try:
            stored, design = read_study(folder)
            if stored.record() == study.record():
                return design
            problem = "holds another study"
        except ValueError as err:
            problem = str(err)
        print(f"warning: stored design {folder}: {problem}; making it again", file=sys.stderr)
    design = make_design(study)
    write_study(folder, study, design)
    return design


def write_study(folder: Path, study: Study, design: np.ndarray) -> None:
    """design.parquet, then study.json (a folder without study.json holds no study), each
    written to a temporary file in ``folder`` and renamed over the old one."""
    folder.mkdir(parents=True, exist_ok=True)
    columns = {"point": pa.array(np.arange(len(design)), pa.int64())}
    columns |= {name: pa.array(design[:, i], pa.float64()) for i, name in enumerate(study.names)}
    _atomic(
        folder / DESIGN_FILE,
        lambda temp: pq.write_table(pa.table(columns), temp, write_page_checksum=True),
    )
    record = {"study": study.record(), "id": study.id, "salib_version": version("SALib")}
    text = json.dumps(record, indent=2, sort_keys=True) + "\n"
    _atomic(folder / RECORD_FILE, lambda temp: temp.write_text(text, encoding="utf-8"))


def read_study(folder: Path) -> tuple[Study, np.ndarray]:
    """(the study, its design) stored in ``folder``; ValueError naming what is wrong."""
    try:
        record = json.loads((folder / RECORD_FILE).read_text(encoding="utf-8"))
        study = Study.from_record(record["study"])
        table = pq.read_table(folder / DESIGN_FILE, page_checksum_verification=True)
    except (OSError, KeyError, TypeError, ValueError, pa.ArrowException) as err:
        raise ValueError(f"unreadable ({type(err).__name__}: {err})") from None
    if study.id != record.get("id") or folder.name != study.folder_name:
        raise ValueError(f"its study.json does not match its name {folder.name}")
    if table.column_names != ["point", *study.names] or table.num_rows != study.n_points:
        raise ValueError(f"design.parquet is not the {study.n_points}-point design of study.json")
    if table["point"].to_pylist() != list(range(study.n_points)):
        raise ValueError("design.parquet's points are not 0 .. n - 1 in order")
    design = np.column_stack([table[name].to_numpy() for name in study.names])
    lows, highs = (np.array([f[i] for f in study.factors]) for i in (1, 2))
    if not ((design >= lows) & (design <= highs)).all():
        raise ValueError("design.parquet has values outside the factors' ranges")
    return study, design


def stored_studies(results_dir) -> tuple[list[tuple[Study, np.ndarray]], list[str]]:
    """Every intact study stored under ``results_dir``, and a line for each damaged one."""
    found, problems = [], []
    for record in sorted(studies_root(results_dir).glob(f"*/{RECORD_FILE}")):
        try:
            found.append(read_study(record.parent))
        except ValueError as err:
            problems.append(f"sensitivity study {record.parent}: {err}; skipped")
    return found, problems


def _atomic(target: Path, write) -> None:
    temp = target.with_name(f".tmp-{os.getpid()}-{target.name}.part")
    write(temp)
    os.replace(temp, target)


# -- output measures and indices -------------------------------------------------------


def time_to_success(trials: pd.DataFrame) -> np.ndarray:
    """Each trial's completion time censored at max_steps: its steps if it succeeded, else
    max_steps (where the run stopped)."""
    steps = np.minimum(trials["steps"].to_numpy(float), trials["max_steps"].to_numpy(float))
    return np.where(trials["success"].to_numpy(bool), steps, trials["max_steps"].to_numpy(float))


def point_outputs(trials: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """The output measures of each group ``by`` (a design point on one placement):

    - ``success_rate``: successes / trials;
    - ``completion_time``: the restricted mean time to success up to max_steps (RMST), the
      mean of :func:`time_to_success`. Every unsuccessful trial is censored at max_steps,
      so this mean is exactly the area under the Kaplan-Meier curve of "not yet done" up
      to max_steps; unlike the mean over successes it exists at every point, as Sobol'
      indices need. (Once the report's RMST lands, it is the one to call here.)
    - ``path_length``: mean distance travelled per shepherd over all trials (to success or
      to max_steps).
    """
    values = trials[by].assign(
        success_rate=trials["success"].to_numpy(float),
        completion_time=time_to_success(trials),
        path_length=trials["path_length"].to_numpy(float),
    )
    return values.groupby(by, sort=True)[list(MEASURES)].mean()


def study_trials(study: Study, design: np.ndarray, trials: pd.DataFrame) -> pd.DataFrame:
    """The stored trials of ``study`` with their design point (a trial at a point that the
    design repeats, as Morris trajectories may, appears once per repeat)."""
    index = trial_index(study, design)
    rows = trials.drop_duplicates("trial_key").drop(columns=["pattern", "seed"])
    return index.merge(rows, on="trial_key", how="inner", validate="many_to_one")


def seed_share(matched: pd.DataFrame) -> pd.Series:
    """Per measure, the share of its trial-to-trial variance that is within design points
    (the flock's randomness, over seeds) rather than between them: mean within-point
    variance / total variance (both with n - 1). NaN with one seed a point."""
    values = pd.DataFrame(
        {
            "point": matched["point"].to_numpy(),
            "success_rate": matched["success"].to_numpy(float),
            "completion_time": time_to_success(matched),
            "path_length": matched["path_length"].to_numpy(float),
        }
    )
    within = values.groupby("point")[list(MEASURES)].var(ddof=1).mean()
    total = values[list(MEASURES)].var(ddof=1)
    return (within / total.where(total > 0)).reindex(list(MEASURES))


def indices(
    study: Study, design: np.ndarray, Y: np.ndarray, seed: int
) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    """SALib's indices of output Y [n_points]: (one row per factor, one row per factor pair
    or None). Sobol': S1, ST with their 95% bootstrap half-widths S1_conf, ST_conf, and with
    a second-order design S2, S2_conf per pair; Morris: mu*, its half-width, mu, sigma.
    Sobol' indices are NaN when Y is constant (no variance to apportion)."""
    factors = pd.DataFrame({"factor": list(study.names)})
    pairs = [(i, j) for i in range(len(study.names)) for j in range(i + 1, len(study.names))]
    pair_rows = pd.DataFrame(
        {
            "factor_1": [study.names[i] for i, _ in pairs],
            "factor_2": [study.names[j] for _, j in pairs],
        }
    )
    if study.method == "morris":
        from SALib.analyze import morris

        res = morris.analyze(
            study.problem(),
            design,
            Y,
            num_resamples=N_RESAMPLES,
            conf_level=LEVEL,
            num_levels=study.num_levels,
            seed=seed,
        )
        names = ["mu_star", "mu_star_conf", "mu", "sigma"]
        return factors.assign(**{n: np.asarray(res[n], dtype=float) for n in names}), None
    names = ["S1", "S1_conf", "ST", "ST_conf"]
    if np.ptp(Y) == 0:
        factors = factors.assign(**dict.fromkeys(names, np.nan))
        return factors, pair_rows.assign(S2=np.nan, S2_conf=np.nan) if study.second_order else None
    from SALib.analyze import sobol

    with warnings.catch_warnings():
        # Constant model outputs within a bootstrap resample or one of Saltelli's subsets
        # (a factor with no effect where it is varied) are expected, not a fault.
        warnings.filterwarnings("ignore", "Constant values encountered", UserWarning)
        res = sobol.analyze(
            study.problem(),
            Y,
            calc_second_order=study.second_order,
            num_resamples=N_RESAMPLES,
            conf_level=LEVEL,
            seed=seed,
        )
    factors = factors.assign(**{n: np.asarray(res[n], dtype=float) for n in names})
    if not study.second_order:
        return factors, None
    return factors, pair_rows.assign(
        S2=[res["S2"][i, j] for i, j in pairs], S2_conf=[res["S2_conf"][i, j] for i, j in pairs]
    )


def analysis_seed(study: Study, pattern: str, measure: str) -> int:
    """The bootstrap seed of one analysis, from the study's id: reproducible to the digit."""
    text = f"{study.id}|{pattern}|{measure}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


# -- checks of single values (preflight) -----------------------------------------------


def check_setting(name: str, value) -> None:
    """One ``sensitivity.<name>`` value from the command line or a preset."""
    top, _, factor = name.partition(".")
    if top not in SETTINGS:
        raise ValueError(
            f"sensitivity.{name} is not a setting: sensitivity has {', '.join(SETTINGS)}"
        )
    if top == "factors":
        _check_factors({factor: value} if factor else value)
    elif top == "method":
        _check_method(value)
    elif top == "second_order":
        _check_bool(top, value)
    else:
        _check_whole(top, value, LOWEST.get(top, 0))


def _check_method(value) -> None:
    if value not in METHODS:
        raise ValueError(
            f"sensitivity.method={value!r} is not known: use one of {', '.join(METHODS)}"
        )


def _check_factors(factors) -> None:
    if not isinstance(factors, dict) or not factors:
        raise ValueError(
            f"sensitivity.factors={factors!r} is not allowed: need parameter: [low, high] pairs"
        )
    for name, bounds in factors.items():
        key = f"sensitivity.factors.{name}"
        if name not in FACTOR_FIELDS:
            raise ValueError(
                f"{key} is not a real-valued model parameter: use one of {', '.join(FACTOR_FIELDS)}"
            )
        ok = isinstance(bounds, list | tuple) and len(bounds) == 2
        ok = ok and all(isinstance(b, int | float) and not isinstance(b, bool) for b in bounds)
        if not ok or not (math.isfinite(bounds[0]) and math.isfinite(bounds[1])):
            raise ValueError(f"{key}={bounds!r} is not allowed: need [low, high], two numbers")
        if not bounds[0] < bounds[1]:
            raise ValueError(f"{key}={list(bounds)} is not allowed: need low < high")
        for end in bounds:
            try:
                Params(**{name: end})
            except ValueError as err:
                raise ValueError(f"{key}={list(bounds)} is not allowed: {err}") from None


def _check_whole(name: str, value, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(
            f"sensitivity.{name}={value!r} is not allowed: need a whole number >= {low}"
        )


def _check_sobol_base(n: int) -> None:
    if n & (n - 1):
        raise ValueError(
            f"sensitivity.base_samples={n} is not allowed for sobol: need a power of 2 "
            "(e.g. 64, 256): Saltelli's estimators assume a balanced Sobol' sequence"
        )


def _check_bool(name: str, value) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"sensitivity.{name}={value!r} is not allowed: use true or false")


def check_overrides(overrides: dict) -> None:
    """The sensitivity settings of a command line (``overrides``: key -> values, with the
    +experiment preset's defaults as ``sensitivity`` / ``study`` choices): each value, that
    they come with a study, and Sobol's power-of-2 base_samples for every method chosen."""
    keys = [k for k in overrides if k == "study" or k.startswith("sensitivity.")]
    if keys and "sensitivity" not in overrides:
        raise ValueError(f"{keys[0]} is a setting of +experiment=sensitivity: add it")
    if "sensitivity" not in overrides:
        return
    for key in keys:
        for value in overrides[key]:
            if key != "study" and value is not None:
                check_setting(key.removeprefix("sensitivity."), value)
    for choice in overrides["sensitivity"]:
        for method_file in overrides.get("study", ["sobol"]):
            preset = OmegaConf.merge(
                OmegaConf.load(CONF_DIR / "sensitivity" / f"{choice}.yaml"),
                OmegaConf.load(CONF_DIR / "study" / f"{method_file}.yaml"),
            )
            for method in overrides.get("sensitivity.method", [preset.method]):
                for n in overrides.get("sensitivity.base_samples", [preset.base_samples]):
                    if method == "sobol":
                        _check_sobol_base(n)
