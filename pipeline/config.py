"""From a Hydra config (or the command line, before Hydra starts) to validated trials.

Every error is a one-line ValueError naming the bad value and what is allowed, raised
before any trial runs: :func:`preflight` checks every value a multirun will take.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from pipeline.trial_rows import TrialSpec
from shepherding import Params
from shepherding.choices import check_fault_count, check_trial

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
GROUPS = (
    "algo",
    "pattern",
    "executor",
    "sheep",
    "shepherd",
    "world",
    "experiment",
    "replication",
)
PARAM_GROUPS = ("sheep", "shepherd", "world")
TOP_LEVEL = ("M", "n_seeds", "seed_offset", "results_dir", "force")
PARAM_NAMES = tuple(f.name for f in dataclasses.fields(Params))
# The robustness settings (config key -> Params field) and the sweep switch beside them.
ROBUSTNESS = {
    "faults.count": "fault_count",
    "faults.step": "fault_step",
    "faults.mode": "fault_mode",
    "noise.sigma": "noise_sigma",
}
ONLY_BELOW_M = "faults.only_below_M"


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def params_from_cfg(cfg) -> Params:
    """Params from the model groups (sheep, shepherd, world) and algo.alpha."""
    values = {}
    for group in PARAM_GROUPS:
        for name, value in OmegaConf.to_container(cfg[group]).items():
            _check_param_name(group, name)
            values[name] = tuple(value) if isinstance(value, list) else value
    values["alpha"] = cfg.algo.alpha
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
    """Every trial of one job: its placements x seeds for one algorithm, M and Params."""
    algo, M = cfg.algo.name, cfg.M
    check_trial(algorithm=algo, M=M)
    _check_count("n_seeds", cfg.n_seeds, 1)
    _check_count("seed_offset", cfg.seed_offset, 0)
    params = params_from_cfg(cfg)
    _check_faults(params.fault_count, M)
    patterns = list(cfg.pattern.names)
    for pattern in patterns:
        check_trial(pattern=pattern)
    seeds = range(cfg.seed_offset, cfg.seed_offset + cfg.n_seeds)
    return [TrialSpec(algo, p, M, s, params) for p in patterns for s in seeds]


def preflight(argv: list[str]) -> None:
    """Check every value of the command line's overrides, and of any +experiment preset,
    one by one, so a bad value in a sweep stops the run before its first trial."""
    overrides = {}
    for o in OverridesParser.create().parse_overrides([a for a in argv if "=" in a]):
        values = list(o.sweep_iterator()) if o.is_sweep_override() else [o.value()]
        if o.key_or_group == "experiment":
            overrides = {**_preset_values(values), **overrides}
        overrides[o.key_or_group] = values
    for key, values in overrides.items():
        for value in values:
            _check_value(key, value)
    _check_replication(overrides)
    defaults = OmegaConf.load(CONF_DIR / "config.yaml")
    if not any(overrides.get(ONLY_BELOW_M, [OmegaConf.select(defaults, ONLY_BELOW_M)])):
        for k in overrides.get("faults.count", [defaults.faults.count]):
            for M in overrides.get("M", [defaults.M]):
                _check_faults(k, M)


def _preset_values(names) -> dict:
    presets = {}
    for name in names:
        _check_choice("experiment", name)
        preset = OmegaConf.load(CONF_DIR / "experiment" / f"{name}.yaml")
        sweep = OmegaConf.select(preset, "hydra.sweeper.params", default={}) or {}
        flat = {
            k: [v]
            for k, v in _flatten(OmegaConf.to_container(preset)).items()
            if not k.startswith("hydra.")
        }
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
    if group == "hydra":
        return
    if not name:
        if group in GROUPS:
            _check_choice(group, value)
        elif group == "M":
            check_trial(M=value)
        elif group == "n_seeds":
            _check_count(group, value, 1)
        elif group == "seed_offset":
            _check_count(group, value, 0)
        elif group == "force" and not isinstance(value, bool):
            raise ValueError(f"force={value!r} is not allowed: use true or false")
        elif group not in TOP_LEVEL:
            allowed = ", ".join(TOP_LEVEL + GROUPS)
            raise ValueError(f"{key!r} is not a setting: use one of {allowed}")
    elif group in PARAM_GROUPS or key == "algo.alpha":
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
    allowed = (
        OmegaConf.load(CONF_DIR / group / "paper.yaml").keys()
        if group in PARAM_GROUPS
        else ["alpha"]
    )
    if name not in allowed or name not in PARAM_NAMES:
        raise ValueError(
            f"{group}.{name} is not a model parameter: {group} has {', '.join(allowed)}"
        )


def _check_count(name: str, value, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"{name}={value!r} is not allowed: need a whole number >= {low}")
