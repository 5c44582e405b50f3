"""The algorithm table: what each algorithm reads, the configs and back ends that follow
from it, a new built-in assembled from its parts, and the kernel's parameter slots."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from pipeline.config import CONF_DIR
from pipeline.trial_rows import TrialSpec
from shepherding import ALGORITHMS, Params, initial_state, simulate, step
from shepherding.algorithms import BUILT_IN, UNREAD_VALUES, Algorithm, lookup, style
from shepherding.kernel import CODED, MODEL_FIELDS, PYTHON_ONLY, pack_model, step_fast_py
from tests.cli import SMALL, ran_counts, run_cli, table

ROOT = Path(__file__).resolve().parent.parent


def test_each_algorithm_reads_what_the_paper_says():
    paper = {
        "proposed": {"alpha"},
        "fat": {"target_offset", "target_scope"},  # the harness's readings (issue 17)
        "fat_occ": {"theta", "target_offset", "target_scope"},
        "ots": {"ots_radius", "ots_offset"},
        "ots_strombom": {"ots_radius", "ots_offset"},
    }
    assert {name: set(BUILT_IN[name].reads) for name in paper} == paper
    assert set(UNREAD_VALUES) <= {f.name for f in dataclasses.fields(Params)}
    assert [lookup(name).name for name in ALGORITHMS] == list(ALGORITHMS)


def test_the_hydra_algo_configs_follow_the_table():
    options = {p.stem: OmegaConf.load(p) for p in (CONF_DIR / "algo").glob("*.yaml")}
    built_in = {name: cfg for name, cfg in options.items() if "rule" not in cfg.keys()}
    assert sorted(built_in) == sorted(ALGORITHMS)
    for name, cfg in built_in.items():
        assert cfg.name == name
        expected = Params().alpha if "alpha" in BUILT_IN[name].reads else UNREAD_VALUES["alpha"]
        assert cfg.alpha == expected, name
    assert set(options) - set(built_in) == {"custom"}


def test_no_algorithm_name_is_compared_in_the_model_or_the_pipeline():
    files = [ROOT / "shepherding" / "kernel.py", ROOT / "shepherding" / "shepherds.py"]
    files += sorted((ROOT / "pipeline").rglob("*.py"))
    quoted = re.compile("|".join(rf"[\"']{name}[\"']" for name in ALGORITHMS))
    offenders = [
        f"{f.relative_to(ROOT)}: {m.group()}" for f in files for m in quoted.finditer(f.read_text())
    ]
    assert offenders == []


def test_styles_come_from_the_table_and_a_plugin_gets_one_too():
    assert style("ots_strombom") == {
        "label": "OTS-Strömbom (ours)",
        "colour": "#8c564b",
        "marker": "v",
        "dashed": True,
    }
    assert style("gone_module:rule@3")["label"] == "gone_module:rule@3"


# A new built-in from existing parts: the proposed target with FAT-OCC's occluded v_k2.
PROPOSED_OCC = Algorithm(
    "proposed_occ",
    "Proposed-OCC",
    "#17becf",
    "P",
    False,
    "scored",
    True,
    True,
    "Eq. (3) with alpha, and v_k2 over the sheep not occluded",
)


def test_a_new_row_runs_on_both_back_ends_alike():
    assert PROPOSED_OCC.reads == {"alpha", "theta"}
    params = Params(max_steps=120)
    for pattern, M, seed in [("bottom_left", 3, 0), ("surrounding", 5, 1)]:
        fast = simulate(PROPOSED_OCC, M, pattern, seed, params)
        reference = simulate(PROPOSED_OCC, M, pattern, seed, params, backend="reference")
        assert (fast.success, fast.steps, fast.path_length) == (
            reference.success,
            reference.steps,
            reference.path_length,
        )
        others = [
            simulate(a, M, pattern, seed, params).path_length for a in ("proposed", "fat_occ")
        ]
        assert fast.path_length not in others  # really a third algorithm


def test_every_numeric_param_is_packed_or_declared_python_only():
    numeric = [f.name for f in dataclasses.fields(Params)]
    packed = {"goal" if name in ("goal_x", "goal_y") else name for name in MODEL_FIELDS}
    assert not packed & set(PYTHON_ONLY)
    assert sorted(packed | set(PYTHON_ONLY)) == sorted(numeric)
    params = Params(goal=(3.0, -4.0), theta=0.25)
    model = pack_model(params)
    assert model[MODEL_FIELDS.index("goal_y")] == -4.0
    assert model[MODEL_FIELDS.index("theta")] == 0.25


def _nudged(name: str) -> Params:
    if name == "alignment_sign":
        return Params(alignment_sign=1)
    if name in CODED:  # a text field: its other value
        return Params(**{name: CODED[name][1]})
    if name.startswith("goal_"):
        x, y = Params().goal
        return Params(goal=(x + 7.5, y) if name == "goal_x" else (x, y - 6.25))
    return Params().replace(**{name: getattr(Params(), name) * 1.37 + 0.11})


@pytest.mark.parametrize("name", MODEL_FIELDS)
def test_nudging_any_packed_field_keeps_one_step_bit_equal(name):
    """Both back ends read every packed field the same way: one step, bit for bit, with
    the field moved off its default, for every algorithm (sheep and shepherds close
    enough that every term acts)."""
    params = _nudged(name)
    near = Params(sheep_radius=30.0, placement_distance=45.0, N=40)
    sheep, shepherds = initial_state("surrounding", 6, 3, near)
    prev = np.random.default_rng(5).normal(size=sheep.shape)
    for algorithm in (*ALGORITHMS, PROPOSED_OCC):
        expected = step(algorithm, sheep, shepherds, prev, params)
        actual = step_fast_py(algorithm, sheep, shepherds, prev, params)
        for a, e in zip(actual, expected, strict=True):
            np.testing.assert_array_equal(a, e, err_msg=f"{name} {algorithm}")


def test_unread_parameters_do_not_name_a_trial():
    fat = [
        TrialSpec("fat", "top_right", 3, 0, Params(alpha=a, theta=t, ots_radius=9.0))
        for a, t in [(0.0, 0.05), (1.0, 0.3), (2.5, 0.05)]
    ]
    assert len({s.key for s in fat}) == 1 and fat[1].params.alpha == 0.0
    assert fat[1].params.theta == 0.05 and fat[1].params.ots_radius == 25.0
    occ = [TrialSpec("fat_occ", "top_right", 3, 0, Params(theta=t)) for t in (0.05, 0.3)]
    assert occ[0].key != occ[1].key
    prop = [TrialSpec("proposed", "top_right", 3, 0, Params(alpha=a)) for a in (1.0, 0.5)]
    assert prop[0].key != prop[1].key


def test_fat_with_another_alpha_is_found_in_the_store(tmp_path):
    run_cli(tmp_path, "-m", "algo=fat", "M=2", *SMALL)
    proc = run_cli(tmp_path, "-m", "algo=fat", "algo.alpha=1,2.5", "M=2", *SMALL)
    assert ran_counts(proc.stdout) == [0, 0]
    stored = table(tmp_path)
    assert len(stored) == 6 and (stored["alpha"] == 0.0).all()


def test_the_report_pairs_with_the_configured_baseline(tmp_path):
    results, out = tmp_path / "results", tmp_path / "report"
    run_cli(results, "-m", "algo=proposed,fat", "M=2", *SMALL)
    for baseline, other in [("proposed", "fat"), ("fat", "proposed")]:
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "pipeline.report",
                f"results_dir={results}",
                f"out_dir={out}",
                f"baseline={baseline}",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        pairs = pd.read_csv(out / "paired.csv")
        assert set(pairs["baseline"]) == {other} and pairs["n_paired"].sum() == 6
    bad = subprocess.run(
        [sys.executable, "-m", "pipeline.report", f"results_dir={results}", "baseline=nope"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 2 and "baseline='nope' is not known" in bad.stderr
