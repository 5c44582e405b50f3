"""From a Hydra config (or the command line, before Hydra starts) to validated trials.

Every error is a one-line ValueError naming the bad value and what is allowed, raised
before any trial runs: :func:`preflight` checks every value a multirun will take.
"""

from __future__ import annotations

import functools
import math
import os
import tempfile
from pathlib import Path

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from pipeline import budget, sensitivity
from pipeline.trial_rows import TrialSpec
from shepherding import Params
from shepherding.algorithms import plugin
from shepherding.choices import check_fault_count, check_trial
from shepherding.params import FIELD_NAMES
from shepherding.placement import PLACEMENTS

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
GROUPS = (
    "algo",
    "pattern",
    "executor",
    "sheep",
    "shepherd",
    "world",
    "experiment",
    "sensitivity",
    "study",
    "replication",
    "reading",
)
PARAM_GROUPS = ("sheep", "shepherd", "world")
# The Params fields set in the algo group (config.yaml gives the two FAT options' defaults).
ALGO_PARAMS = ("alpha", "target_offset", "target_scope")
TOP_LEVEL = ("M", "n_seeds", "seed_offset", "results_dir", "force", "confirm")
# The robustness settings (config key -> Params field) and the sweep switch beside them.
ROBUSTNESS = {
    "faults.count": "fault_count",
    "faults.step": "fault_step",
    "faults.mode": "fault_mode",
    "noise.sigma": "noise_sigma",
}
ONLY_BELOW_M = "faults.only_below_M"
LARGEST_SEED = 2**63 - 1  # the store's seed column is int64


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def params_from_cfg(cfg) -> Params:
    """Params from the model groups (sheep, shepherd, world) and ALGO_PARAMS."""
    values = {}
    for group in PARAM_GROUPS:
        for name, value in OmegaConf.to_container(cfg[group]).items():
            _check_param_name(group, name)
            values[name] = tuple(value) if isinstance(value, list) else value
    for name in ALGO_PARAMS:
        values[name] = cfg.algo[name]
    for key, field in ROBUSTNESS.items():
        values[field] = OmegaConf.select(cfg, key)
    return _named(Params, **values)


def skip_note(cfg) -> str | None:
    """Why a job runs no trial, or None: with faults.only_below_M, a job whose
    faults.count is not below M (a sweep over k = 0..M-1 for several M is a cartesian
    product, so its jobs with k >= M are skipped, not refused)."""
    k, M = OmegaConf.select(cfg, "faults.count"), cfg.M
    if OmegaConf.select(cfg, ONLY_BELOW_M) and k >= M:
        return f"algo={cfg.algo.name} M={M} faults.count={k}: skipped ({ONLY_BELOW_M} keeps k < M)"
    return None


def robustness_label(params: Params) -> list[str]:
    """The robustness settings that differ from the plain model, as config overrides."""
    identity = params.identity()
    return [f"{key}={identity[field]}" for key, field in ROBUSTNESS.items() if field in identity]


def trial_specs(cfg) -> list[TrialSpec]:
    """Every trial of one job: its placements x seeds for one algorithm, M and Params, or
    a sensitivity study's design points x placements x seeds (:mod:`pipeline.sensitivity`)."""
    _check_given(cfg.algo, "algo")
    algo, M = str(cfg.algo.name), cfg.M
    check_trial(algorithm=algo)
    _check_m(M)
    _check_count("n_seeds", cfg.n_seeds, 1)
    _check_count("seed_offset", cfg.seed_offset, 0)
    _check_last_seed(cfg.seed_offset, cfg.n_seeds)
    params = params_from_cfg(cfg)
    _check_faults(params.fault_count, M)
    patterns = list(cfg.pattern.names)
    _check_patterns(patterns)
    if sensitivity.is_study(cfg):
        return sensitivity.job_specs(cfg, params, patterns)
    seeds = range(cfg.seed_offset, cfg.seed_offset + cfg.n_seeds)
    return [TrialSpec(algo, p, M, s, params) for p in patterns for s in seeds]


def preflight(argv: list[str]) -> dict[str, list]:
    """Check every value of the command line's overrides, and of any +experiment preset,
    one by one, so a bad value in a sweep stops the run before its first trial; returns
    {key: every value it takes}. Hydra's own flags (-m, --cfg job, --info) and its
    hydra/... groups and hydra.* keys are left to Hydra."""
    overrides = {}
    ours = [a for a in argv if "=" in a and not a.startswith("-")]
    for o in OverridesParser.create().parse_overrides(ours):
        values = list(o.sweep_iterator()) if o.is_sweep_override() else [o.value()]
        if o.key_or_group == "experiment":
            overrides = {**_preset_values(values), **overrides}
        overrides[o.key_or_group] = values
    for key, values in overrides.items():
        for value in values:
            _check_value(key, value)
    _check_algo_options(overrides)
    sensitivity.check_overrides(overrides)
    _check_replication(overrides)
    defaults = OmegaConf.load(CONF_DIR / "config.yaml")
    if not any(overrides.get(ONLY_BELOW_M, [OmegaConf.select(defaults, ONLY_BELOW_M)])):
        for k in overrides.get("faults.count", [defaults.faults.count]):
            for M in overrides.get("M", [defaults.M]):
                _check_faults(k, M)
    offsets = overrides.get("seed_offset", [defaults.seed_offset])
    _check_last_seed(max(offsets), max(overrides.get("n_seeds", [defaults.n_seeds])))
    for results_dir in overrides.get("results_dir", [defaults.results_dir]):
        _check_results_dir(results_dir)
    _check_budget(overrides, defaults)
    return overrides


def _check_budget(overrides: dict, defaults) -> None:
    """Refuse what would not fit in memory; ask for confirm=true above budget.trial_steps."""

    def values(key, default):
        return overrides.get(key, [default])

    model = {g: OmegaConf.load(CONF_DIR / g / "paper.yaml") for g in ("sheep", "world")}
    if "pattern.names" in overrides:
        patterns = [len(v) for v in overrides["pattern.names"]]
    else:
        chosen = values("pattern", "all")
        patterns = [len(OmegaConf.load(CONF_DIR / "pattern" / f"{p}.yaml").names) for p in chosen]
    read = {
        "sheep.N": values("sheep.N", model["sheep"].N),
        "M": values("M", defaults.M),
        "world.max_steps": values("world.max_steps", model["world"].max_steps),
        "n_seeds": values("n_seeds", defaults.n_seeds),
        "patterns": patterns,
        "noise.sigma": values("noise.sigma", defaults.noise.sigma),
    }
    ignored = (*budget.READ, "pattern", "pattern.names", "experiment")
    others = math.prod(len(v) for k, v in overrides.items() if k not in ignored)
    executor = values("executor", "local")[0]
    workers_key = "executor.n_workers" if executor == "dask" else "executor.n_jobs"
    exec_defaults = OmegaConf.load(CONF_DIR / "executor" / f"{executor}.yaml")
    workers = max(values(workers_key, exec_defaults.get(workers_key.split(".")[1], 1)))
    if executor == "dask" and OmegaConf.select(exec_defaults, "address") is not None:
        workers = 1
    budget.check(
        budget.jobs_of(read, others),
        workers,
        max(values("budget.trial_steps", defaults.budget.trial_steps)),
        any(values("confirm", defaults.confirm)),
    )


def _check_given(node, group: str) -> None:
    """Every mandatory value (``???``) of a config group is set."""
    missing = [name for name in node if OmegaConf.is_missing(node, name)]
    if missing:
        raise ValueError(f"{group} needs {' '.join(f'{group}.{n}=...' for n in missing)}")


def _check_algo_options(overrides: dict) -> None:
    """Each chosen algo option's mandatory values (``???``, e.g. a plug-in's algo.rule
    and algo.version) are given on the command line; a plug-in rule can be loaded."""
    for option in overrides.get("algo", []):
        _check_choice("algo", option)
        node = OmegaConf.load(CONF_DIR / "algo" / f"{option}.yaml")
        missing = [n for n in node if OmegaConf.is_missing(node, n)]
        missing = [n for n in missing if f"algo.{n}" not in overrides]
        if missing:
            needed = " ".join(f"algo.{n}=..." for n in missing)
            raise ValueError(f"algo={option} needs {needed}")
    for rule in overrides.get("algo.rule", []):
        plugin(f"{rule}@0")


def _preset_values(names) -> dict:
    presets = {}
    for name in names:
        _check_choice("experiment", name)
        preset = OmegaConf.load(CONF_DIR / "experiment" / f"{name}.yaml")
        sweep = OmegaConf.select(preset, "hydra.sweeper.params", default={}) or {}
        flat = {
            k: [v]
            for k, v in _flatten(OmegaConf.to_container(preset)).items()
            if not k.startswith("hydra.") and k != "defaults"
        }
        for entry in OmegaConf.select(preset, "defaults", default=[]) or []:
            if not isinstance(entry, str):  # group: choice (not _self_)
                flat |= {group.lstrip("/"): [choice] for group, choice in entry.items()}
        parser = OverridesParser.create()
        for key, text in sweep.items():
            o = parser.parse_override(f"{key}={text}")
            flat[key] = list(o.sweep_iterator()) if o.is_sweep_override() else [o.value()]
        presets.update(flat)
    return presets


def _flatten(tree: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _check_value(key: str, value) -> None:
    group, _, name = key.partition(".")
    if group == "hydra" or group.startswith("hydra/"):
        return  # Hydra's own overrides pass through untouched
    if group in ("sensitivity", "study") and name:
        return  # checked by sensitivity.check_overrides
    if not name:
        if group in GROUPS:
            _check_choice(group, value)
        elif group == "M":
            _check_m(value)
        elif group == "n_seeds":
            _check_count(group, value, 1)
        elif group == "seed_offset":
            _check_count(group, value, 0)
        elif group in ("force", "confirm") and not isinstance(value, bool):
            raise ValueError(f"{group}={value!r} is not allowed: use true or false")
        elif group not in TOP_LEVEL:
            allowed = ", ".join(TOP_LEVEL + GROUPS)
            raise ValueError(f"{key!r} is not a setting: use one of {allowed}")
    elif group in PARAM_GROUPS or (group == "algo" and name in ALGO_PARAMS):
        _check_param_name(group, name)
        Params(**{name: tuple(value) if isinstance(value, list) else value})
    elif key in ROBUSTNESS:
        _named(Params, **{ROBUSTNESS[key]: value})
    elif key == ONLY_BELOW_M and not isinstance(value, bool):
        raise ValueError(f"{key}={value!r} is not allowed: use true or false")
    elif group in ("faults", "noise") and key != ONLY_BELOW_M:
        allowed = ", ".join(k for k in (*ROBUSTNESS, ONLY_BELOW_M) if k.startswith(group))
        raise ValueError(f"{key!r} is not a setting: {group} has {allowed}")
    elif group == "replication":
        _check_replication_value(name, value)
    elif key == "algo.name":
        check_trial(algorithm=value)
    elif key == "pattern.names":
        _check_patterns(value)
    elif key == "budget.trial_steps":
        if isinstance(value, bool) or not (isinstance(value, int | float) and value > 0):
            raise ValueError(f"{key}={value!r} is not allowed: need a number > 0")
    elif group == "budget":
        raise ValueError(f"{key!r} is not a setting: budget has budget.trial_steps")
    elif group == "executor" and name in ("n_jobs", "batch_size", "n_workers"):
        _check_count(key, value, 1)
    elif key == "executor.timeout" and not (isinstance(value, int | float) and value > 0):
        raise ValueError(f"executor.timeout={value!r} is not allowed: need seconds > 0")


REPLICATION_KEYS = ("pilot", "halfwidth.success", "halfwidth.time", "max_seeds")


def _check_replication_value(name: str, value) -> None:
    """replication.pilot >= 2 and max_seeds >= 1 (whole numbers), half-widths in (0, 1)."""
    if name in ("pilot", "max_seeds"):
        _check_count(f"replication.{name}", value, 2 if name == "pilot" else 1)
    elif name in ("halfwidth.success", "halfwidth.time"):
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < 1:
            raise ValueError(
                f"replication.{name}={value!r} is not allowed: need a number in (0, 1)"
            )
    else:
        allowed = ", ".join(f"replication.{k}" for k in REPLICATION_KEYS)
        raise ValueError(f"'replication.{name}' is not a setting: use {allowed}")


def _check_replication(overrides: dict) -> None:
    """replication.* keys only with replication=precision, and max_seeds >= pilot."""
    given = [k for k in overrides if k.startswith("replication.")]
    if given and "precision" not in overrides.get("replication", []):
        raise ValueError(f"{given[0]} is read only with replication=precision")
    defaults = OmegaConf.load(CONF_DIR / "replication" / "precision.yaml")
    for pilot in overrides.get("replication.pilot", [defaults.pilot]):
        for cap in overrides.get("replication.max_seeds", [defaults.max_seeds]):
            if cap < pilot:
                raise ValueError(
                    f"replication.max_seeds={cap} is not allowed: need at least "
                    f"replication.pilot={pilot}"
                )


def _named(make, **values):
    """make(**values), with a ValueError naming a robustness field by its config key
    (fault_count=6 -> faults.count=6)."""
    try:
        return make(**values)
    except ValueError as err:
        raise ValueError(_config_names(str(err))) from None


def _config_names(message: str) -> str:
    for key, field in ROBUSTNESS.items():
        if message.startswith(f"{field}="):
            return key + message[len(field) :]
    return message


def _check_patterns(names) -> None:
    """A non-empty list of known placements, each at most once (a trial is stored once
    under its key)."""
    if not isinstance(names, list | tuple) or not names:
        raise ValueError(
            f"pattern.names={names!r} is not allowed: need a list of one or more of "
            + ", ".join(PLACEMENTS)
        )
    names = list(names)
    for pattern in names:
        check_trial(pattern=pattern)
    twice = sorted({p for p in names if names.count(p) > 1})
    if twice:
        raise ValueError(
            f"pattern.names={names} names {', '.join(twice)} more than once: give each once"
        )


def _check_faults(k, M) -> None:
    """faults.count at most M (k = M: every shepherd fails)."""
    try:
        check_fault_count(k, M)
    except ValueError as err:
        raise ValueError(_config_names(str(err))) from None


def _check_choice(group: str, value) -> None:
    options = group_options(group)
    if value not in options:
        raise ValueError(f"{group}={value!r} is not known: use one of {', '.join(options)}")


def _check_param_name(group: str, name: str) -> None:
    allowed = _group_keys(group)
    if name not in allowed or name not in FIELD_NAMES:
        raise ValueError(
            f"{group}.{name} is not a model parameter: {group} has {', '.join(allowed)}"
        )


def _check_m(M) -> None:
    if M is None:
        raise ValueError("M=null is not allowed: need a whole number of shepherds >= 1")
    check_trial(M=M)


def _check_last_seed(seed_offset, n_seeds) -> None:
    """Seeds are stored as int64: the last one, seed_offset + n_seeds - 1, must fit."""
    if isinstance(seed_offset, int) and isinstance(n_seeds, int):
        last = seed_offset + n_seeds - 1
        if last > LARGEST_SEED:
            raise ValueError(
                f"seed_offset={seed_offset} n_seeds={n_seeds} is not allowed: the last seed "
                f"{last} exceeds {LARGEST_SEED}, the largest the store holds"
            )


def _check_results_dir(value) -> None:
    """A folder name that is, or can become, a folder (whether it takes writes is only
    asked when a job has trials to run: a complete read-only store is fine)."""
    if not isinstance(value, str) or not value.strip():
        raise ValueError(f"results_dir={value!r} is not allowed: give a folder")
    path = Path(value).absolute()
    existing = next(p for p in (path, *path.parents) if p.exists())
    if existing == path and path.is_dir():
        return
    if not existing.is_dir():
        raise ValueError(f"results_dir={value!r} is not allowed: {existing} is not a folder")
    try:  # can a folder be made here? (made and removed at once: nothing is left)
        os.rmdir(tempfile.mkdtemp(dir=existing, prefix=".shepherding-probe-"))
    except OSError as err:
        raise ValueError(
            f"results_dir={value!r} is not allowed: no folder can be made in {existing} "
            f"({err.strerror.lower()})"
        ) from None


@functools.cache
def _group_keys(group: str) -> tuple[str, ...]:
    """The parameter names a model group has (read once per process, not per value)."""
    if group not in PARAM_GROUPS:
        return ALGO_PARAMS
    return tuple(OmegaConf.load(CONF_DIR / group / "paper.yaml").keys())


def _check_count(name: str, value, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name}={value!r} is not allowed: need a whole number >= {low}")
