"""The robustness settings from a Hydra config to trials, and the presets' preflight."""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir

from pipeline.config import CONF_DIR, _preset_values, preflight, skip_note, trial_specs
from shepherding import Params


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_defaults_are_the_plain_model():
    specs = trial_specs(cfg("n_seeds=1"))
    assert {s.params for s in specs} == {Params()}
    assert skip_note(cfg()) is None


def test_faults_and_noise_reach_params():
    specs = trial_specs(
        cfg("M=4", "faults.count=2", "faults.step=0", "faults.mode=remove", "noise.sigma=1")
    )
    expected = Params(fault_count=2, fault_step=0, fault_mode="remove", noise_sigma=1.0)
    assert {s.params for s in specs} == {expected}


def test_a_job_with_too_many_failures_is_refused_or_skipped():
    with pytest.raises(ValueError, match="faults.count=6 is not allowed with M=5"):
        trial_specs(cfg("faults.count=6"))
    note = skip_note(cfg("faults.count=5", "faults.only_below_M=true"))
    assert note == "algo=proposed M=5 faults.count=5: skipped (faults.only_below_M keeps k < M)"
    assert skip_note(cfg("faults.count=4", "faults.only_below_M=true")) is None


@pytest.mark.parametrize("preset", ["resilience", "noise", "flock_size"])
def test_presets_pass_preflight(preset):
    preflight(["-m", f"+experiment={preset}"])


def test_preset_sweeps():
    resilience = _preset_values(["resilience"])
    assert resilience["faults.count"] == list(range(10))
    assert resilience["faults.mode"] == ["freeze", "remove"]
    assert resilience["faults.step"] == [100] and resilience["faults.only_below_M"] == [True]
    assert resilience["algo"] == ["proposed", "fat"] and resilience["M"] == [5, 10]
    assert _preset_values(["noise"])["noise.sigma"] == [0, 1, 2, 5, 10]
    flock = _preset_values(["flock_size"])
    assert flock["sheep.N"] == [25, 50, 100, 200, 500, 1000] and flock["M"] == [5, 10]
    assert flock["algo"] == ["proposed", "fat", "fat_occ", "ots_strombom"]


def test_preflight_checks_faults_against_every_m_of_the_sweep():
    preflight(["-m", "M=5,10", "faults.count=0,5"])
    with pytest.raises(ValueError, match="faults.count=5 is not allowed with M=3"):
        preflight(["-m", "M=3,10", "faults.count=0,5"])
    with pytest.raises(ValueError, match="faults.count=6 is not allowed with M=5"):
        preflight(["faults.count=6"])  # the default M
    preflight(["-m", "M=3,10", "faults.count=0,5", "faults.only_below_M=true"])
