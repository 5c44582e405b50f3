"""A researcher's own target rule (examples/custom_rule.py) through the real sweep CLI."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from pipeline import store
from shepherding import Params, simulate
from tests.cli import SMALL, ran_counts, run_cli, table

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
RULE = "custom_rule:nearer_and_far_from_goal"


@pytest.fixture(autouse=True)
def examples_on_path(monkeypatch):
    """The example module is the user's, outside the package: reachable by PYTHONPATH."""
    path = os.pathsep.join(p for p in (str(EXAMPLES), os.environ.get("PYTHONPATH")) if p)
    monkeypatch.setenv("PYTHONPATH", path)
    monkeypatch.syspath_prepend(str(EXAMPLES))


def test_the_paper_rule_as_a_plugin_equals_proposed_trial_by_trial(tmp_path):
    sweep = ["M=1,3", *SMALL, "executor.n_jobs=2"]
    run_cli(tmp_path, "-m", "algo=proposed", *sweep)
    proc = run_cli(tmp_path, "-m", "algo=custom", f"algo.rule={RULE}", "algo.version=1", *sweep)
    assert ran_counts(proc.stdout) == [6, 6]
    df = table(tmp_path)
    plugin = f"{RULE}@1"
    assert set(df["algo"]) == {"proposed", plugin}
    index = ["pattern", "M", "seed"]
    measures = ["success", "steps", "path_length"]
    mine = df[df["algo"] == plugin].set_index(index)[measures].sort_index()
    paper = df[df["algo"] == "proposed"].set_index(index)[measures].sort_index()
    assert len(mine) == 12 and mine.equals(paper)  # floats compared bit for bit
    again = run_cli(tmp_path, "-m", "algo=custom", f"algo.rule={RULE}", "algo.version=1", *sweep)
    assert ran_counts(again.stdout) == [0, 0]
    bumped = run_cli(tmp_path, "-m", "algo=custom", f"algo.rule={RULE}", "algo.version=2", *sweep)
    assert ran_counts(bumped.stdout) == [6, 6]
    keys = table(tmp_path).groupby("algo")["trial_key"].apply(set)
    assert not keys[plugin] & keys[f"{RULE}@2"]


@pytest.mark.parametrize(
    ("rule", "problem"),
    [
        ("raises", "raised ZeroDivisionError: no luck"),
        ("wrong_shape", "returned an array of shape (3,), need a point [2] or None"),
        ("not_finite", "returned the non-finite point [nan, 0.0]"),
    ],
)
def test_a_failing_rule_stops_the_sweep_with_one_line_and_stores_nothing(tmp_path, rule, problem):
    proc = run_cli(
        tmp_path,
        "algo=custom",
        f"algo.rule=tests.rules:{rule}",
        "algo.version=1",
        "M=2",
        "n_seeds=1",
        "pattern=top_right",
        "world.max_steps=20",
        "executor.n_jobs=1",
        check=False,
    )
    assert proc.returncode != 0
    name = f"tests.rules:{rule}@1"
    line = f"error: rule {name} failed in trial algo={name} pattern=top_right M=2 seed=0 step=0: "
    assert line + f"shepherd 0: {problem}" in proc.stderr.splitlines()
    assert list(store.trials_root(tmp_path).rglob("*.parquet")) == []


def test_the_command_line_needs_the_rule_and_a_loadable_module(tmp_path):
    proc = run_cli(tmp_path, "algo=custom", "algo.version=1", check=False)
    assert proc.returncode != 0 and "error: algo=custom needs algo.rule=..." in proc.stderr
    proc = run_cli(
        tmp_path, "algo=custom", "algo.rule=no_such_module:f", "algo.version=1", check=False
    )
    assert "error: algo.rule=no_such_module:f cannot be loaded" in proc.stderr
    assert not store.trials_root(tmp_path).exists()


def test_a_plugin_runs_on_the_reference_only_and_none_means_no_target():
    params = Params(max_steps=5)
    with pytest.raises(ValueError, match="cannot run algorithm tests.rules:stay_put@1: use "):
        simulate("tests.rules:stay_put@1", 2, "top_right", 0, params)
    idle = simulate("tests.rules:stay_put@1", 2, "top_right", 0, params, backend="reference")
    assert idle.steps == 5 and idle.path_length > 0  # v_k2..v_k4 still move it
