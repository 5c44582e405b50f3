"""Trial keys: pinned for the paper's configurations, and holding only what a trial reads.

The pinned keys were computed by the code before keys were reduced to the read
parameters (commit c41e0ba); a store written by that code must be found again in full.
"""

from __future__ import annotations

import pytest
from hydra import compose, initialize_config_dir

from pipeline.config import CONF_DIR, trial_specs
from pipeline.trial_rows import TrialSpec
from shepherding import Params

# (algo, pattern, M, seed, Params changes, key): every algorithm and placement, the
# ablation's alpha and d4, the flock-size N, failures (freeze and remove) and noise.
PINNED = [
    ("proposed", "bottom_left", 5, 0, {}, "1e1ec7a3023a64f465a4d4ac"),
    ("proposed", "top_right", 10, 99, {}, "d9d7d0174b80c48fb83b103f"),
    ("proposed", "surrounding", 1, 7, {"alpha": 0.5, "d4": 4.0}, "73af8a9010d5c1438ac70307"),
    ("fat", "bottom_left", 5, 3, {"alpha": 0.0}, "09ca468097e5ae9a914ae7d4"),
    ("fat", "surrounding", 10, 42, {"alpha": 0.0, "N": 200}, "2c7c62ae72184a0679f2109c"),
    ("fat_occ", "top_right", 3, 1, {"alpha": 0.0}, "ba36adb4f631bfd95d01a9e6"),
    ("ots", "surrounding", 7, 11, {"alpha": 0.0}, "f71997e11fb331e045ec2176"),
    ("ots_strombom", "bottom_left", 2, 5, {"alpha": 0.0}, "122173b7154f5eb292a2efb2"),
    (
        "proposed",
        "top_right",
        5,
        8,
        {"fault_count": 2, "fault_mode": "remove"},
        "45cb48dbcf3788816a678ca7",
    ),
    (
        "fat",
        "surrounding",
        10,
        8,
        {"alpha": 0.0, "fault_count": 9, "fault_step": 100},
        "dc900ff3157c362ed260a535",
    ),
    ("proposed", "bottom_left", 10, 4, {"noise_sigma": 5.0}, "19500c4d57b985de15a45d26"),
    ("fat", "top_right", 5, 4, {"alpha": 0.0, "noise_sigma": 1.0}, "c3fa13e252c13b272fd23c09"),
]


def cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


@pytest.mark.parametrize(("algo", "pattern", "M", "seed", "changes", "key"), PINNED)
def test_paper_configurations_keep_their_keys(algo, pattern, M, seed, changes, key):
    assert TrialSpec(algo, pattern, M, seed, Params().replace(**changes)).key == key


@pytest.mark.parametrize(("algo", "pattern", "M", "seed", "changes", "key"), PINNED[:8])
def test_keys_through_the_config_are_pinned(algo, pattern, M, seed, changes, key):
    overrides = [f"algo={algo}", f"M={M}", "n_seeds=1", f"seed_offset={seed}"]
    overrides += [f"pattern={pattern}"]
    overrides += {"d4": ["shepherd.d4=4.0"], "N": ["sheep.N=200"]}.get(
        next((k for k in changes if k in ("d4", "N")), ""), []
    )
    overrides += ["algo.alpha=0.5"] if changes.get("alpha") == 0.5 else []
    (spec,) = trial_specs(cfg(*overrides))
    assert spec.key == key
