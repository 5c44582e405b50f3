"""The sweep CLI end to end: storage schema, cache, resume, determinism, errors."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest

from pipeline import store
from tests.cli import (
    MID_SWEEP,
    MID_SWEEP_TRIALS,
    RESULT_COLUMNS,
    SMALL,
    ran_counts,
    run_cli,
    table,
)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("sweep")
    run_cli(results, "-m", "algo=proposed,fat", "M=1,2", *SMALL)
    return results


def test_multirun_writes_one_compacted_file_per_folder_with_schema(sweep):
    files = sorted(store.trials_root(sweep).rglob("*.parquet"))
    assert len(files) == 2 * 2 * 3  # algos x M x placements, each job's folders compacted
    folders = {f.parent.relative_to(store.trials_root(sweep)).as_posix() for f in files}
    assert "algo=fat/pattern=surrounding/M=2" in folders
    assert pq.read_schema(files[0]).names == store.FILE_SCHEMA.names
    df = table(sweep)
    assert len(df) == 2 * 2 * 3 * 2  # x seeds
    for column in RESULT_COLUMNS + [
        "d4",
        "alpha",
        "goal_x",
        "model_version",
        "package_version",
        "git_commit",
        "created_at",
        "wall_time_s",
    ]:
        assert column in df.columns
    assert set(df["algo"]) == {"proposed", "fat"} and set(df["M"]) == {1, 2}
    assert sorted(set(df["seed"])) == [0, 1]
    assert (df.loc[df.algo == "fat", "alpha"] == 0).all()
    assert df["trial_key"].is_unique


def test_rerun_runs_nothing(sweep):
    before = table(sweep)
    proc = run_cli(sweep, "-m", "algo=proposed,fat", "M=1,2", *SMALL)
    assert ran_counts(proc.stdout) == [0, 0, 0, 0]
    pd.testing.assert_frame_equal(table(sweep), before)


def test_worker_count_does_not_change_results(sweep, tmp_path):
    run_cli(tmp_path, "-m", "algo=proposed,fat", "M=1,2", *SMALL, "executor.n_jobs=1")
    one, two = table(tmp_path), table(sweep)
    pd.testing.assert_frame_equal(one[RESULT_COLUMNS], two[RESULT_COLUMNS])


def test_changed_parameter_gives_new_keys_and_force_recomputes(sweep, tmp_path):
    base = set(table(sweep)["trial_key"])
    run_cli(tmp_path, "algo=fat", "M=1", *SMALL, "shepherd.d4=3")
    changed = table(tmp_path)
    assert base.isdisjoint(changed["trial_key"]) and (changed["d4"] == 3).all()
    proc = run_cli(tmp_path, "algo=fat", "M=1", *SMALL, "shepherd.d4=3", "force=true")
    assert ran_counts(proc.stdout) == [6]
    pd.testing.assert_frame_equal(table(tmp_path)[RESULT_COLUMNS], changed[RESULT_COLUMNS])


def test_damaged_file_is_reported_and_recomputed(sweep):
    victim = sorted(store.trials_root(sweep).rglob("*.parquet"))[3]
    intact = victim.read_bytes()
    victim.write_bytes(intact[: len(intact) // 2])
    proc = run_cli(sweep, "-m", "algo=proposed,fat", "M=1,2", *SMALL)
    assert str(victim) in proc.stderr
    assert sum(ran_counts(proc.stdout)) == 2  # the trials the damaged file held
    assert store.scan_partition(sweep, victim.parent).damaged == []


def test_kill_mid_sweep_then_resume_equals_uninterrupted(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipeline.run", *MID_SWEEP, f"results_dir={killed}"],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while store.count_trials(killed) < 3:
        assert proc.poll() is None, "sweep finished before it could be interrupted"
        assert time.monotonic() < deadline
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = store.count_trials(killed)
    assert 3 <= partial < MID_SWEEP_TRIALS
    resumed = run_cli(killed, *MID_SWEEP)
    assert ran_counts(resumed.stdout) == [MID_SWEEP_TRIALS - partial]
    run_cli(clean, *MID_SWEEP)
    pd.testing.assert_frame_equal(table(killed)[RESULT_COLUMNS], table(clean)[RESULT_COLUMNS])


@pytest.mark.parametrize(
    "args, named",
    [
        (["algo=foo"], "algo='foo'"),
        (["-m", "M=1,0"], "M=0"),
        (["n_seeds=0"], "n_seeds=0"),
        (["pattern=left"], "pattern='left'"),
        (["shepherd.d5=1"], "shepherd.d5"),
        (["sheep.r=-2"], "r=-2"),
        (["world.max_steps=0"], "max_steps=0"),
        (["+experiment=nope"], "experiment='nope'"),
        (["-m", "M=5", "faults.count=0,1,6"], "faults.count=6 is not allowed with M=5"),
        (["M=2", "faults.count=3"], "faults.count=3 is not allowed with M=2"),
        (["-m", "+experiment=resilience", "faults.only_below_M=false"], "with M=5"),
        (["faults.step=-1"], "faults.step=-1"),
        (["faults.mode=melt"], "faults.mode='melt'"),
        (["-m", "noise.sigma=0,-0.5"], "noise.sigma=-0.5"),
        (["faults.steps=3"], "faults.steps"),
    ],
)
def test_bad_input_gives_one_line_error_before_any_trial(tmp_path, args, named):
    proc = run_cli(tmp_path, *args, check=False)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and named in lines[0], proc.stderr
    assert not store.trials_root(tmp_path).exists()


ROBUST = ["algo=fat", "M=2", "pattern=top_right", *SMALL]


def test_robustness_settings_are_stored_and_defaults_find_plain_trials(sweep, tmp_path):
    results = tmp_path / "results"
    shutil.copytree(sweep, results)
    plain = table(results)
    proc = run_cli(results, *ROBUST, "faults.count=0", "faults.mode=remove", "noise.sigma=0")
    assert ran_counts(proc.stdout) == [0]  # the plain model: already stored
    proc = run_cli(
        results, "-m", *ROBUST, "faults.count=1,2", "faults.mode=freeze,remove", "faults.step=20"
    )
    assert ran_counts(proc.stdout) == [2, 2, 2, 2]
    assert "fat M=2 faults.count=1 faults.step=20 faults.mode=remove:" in proc.stdout
    proc = run_cli(results, "-m", *ROBUST, "noise.sigma=0,1.5")
    assert ran_counts(proc.stdout) == [0, 2]
    df = table(results)
    new = df[~df["trial_key"].isin(plain["trial_key"])]
    assert len(new) == 10 and len(df) == len(plain) + 10
    assert sorted(new["fault_count"].tolist()) == [0, 0] + [1] * 4 + [2] * 4
    assert set(new.loc[new.fault_count > 0, "fault_step"]) == {20}
    assert set(new.loc[new.fault_count == 0, "noise_sigma"]) == {1.5}
    assert set(plain["fault_mode"]) == {"freeze"} and set(plain["noise_sigma"]) == {0.0}


def test_only_below_m_skips_jobs_with_a_note(tmp_path):
    proc = run_cli(
        tmp_path,
        "-m",
        "algo=fat",
        "M=1,2",
        "faults.count=1,2",
        "faults.only_below_M=true",
        "pattern=top_right",
        *SMALL,
    )
    assert ran_counts(proc.stdout) == [2]  # only M=2 k=1 runs
    notes = [line for line in proc.stdout.splitlines() if "skipped" in line]
    assert len(notes) == 3 and "algo=fat M=1 faults.count=1: skipped" in notes[0]
    assert "faults.only_below_M keeps k < M" in notes[0]


def test_each_job_runs_the_config_hydra_composes_for_its_overrides(tmp_path, monkeypatch):
    """Each job's config is composed in a background thread while the job before it runs
    (pipeline.run._ComposedAhead), from the defaults list and merge kept for the jobs that
    share them (pipeline.composing): the config every job recorded, and its choices and
    overrides in Hydra's records, must be the ones Hydra composes for that job's own
    overrides, in the order Hydra numbers the jobs."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from pipeline.config import CONF_DIR

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    run_cli(tmp_path / "r", "-m", "algo=fat,proposed", "M=1,2", "pattern=top_right", *SMALL)
    [sweep] = (tmp_path / "cache" / "shepherding-hydra" / "multirun").glob("*")
    jobs = sorted(sweep.glob("*/.hydra"), key=lambda d: int(d.parent.name))
    assert [d.parent.name for d in jobs] == ["0", "1", "2", "3"]
    seen = []
    with initialize_config_dir(str(CONF_DIR), version_base="1.3"):
        for records in jobs:
            overrides = OmegaConf.to_container(OmegaConf.load(records / "overrides.yaml"))
            composed = OmegaConf.to_yaml(compose("config", overrides=overrides))
            assert (records / "config.yaml").read_text() == composed
            recorded = OmegaConf.load(records / "hydra.yaml").hydra
            assert recorded.mode == "MULTIRUN"
            hydra = compose("config", overrides=overrides, return_hydra_config=True).hydra
            for key in ("runtime.choices", "overrides.task", "job.override_dirname"):
                assert OmegaConf.select(recorded, key) == OmegaConf.select(hydra, key), key
            seen.append([o for o in overrides if o.startswith(("algo=", "M="))])
    assert seen == [
        ["algo=fat", "M=1"],
        ["algo=fat", "M=2"],
        ["algo=proposed", "M=1"],
        ["algo=proposed", "M=2"],
    ]


# The sweep with its executor logging when each job's trials are sent and when its last
# result is in (its rows then all taken by the main process).
SENT_LOG = """
import json, runpy, sys
from pipeline import executors
events = []
def logged(real):
    def run(specs, *args):
        events.append(["sent", specs[0].M])
        results = real(specs, *args)
        def rows():
            yield from results
            events.append(["all in", specs[0].M])
        return rows()
    return run
executors.run_local, executors.run_dask = logged(executors.run_local), logged(executors.run_dask)
sys.argv = ["pipeline.run", *sys.argv[1:]]
try:
    runpy.run_module("pipeline.run", run_name="__main__")
finally:
    print("events", json.dumps(events))
"""


@pytest.mark.parametrize("executor", ["local", "dask"])
def test_each_jobs_trials_are_sent_before_the_job_before_ends(tmp_path, executor):
    """Once a job has sent its last trials, the next job's are sent behind them
    (pipeline.run._TrialsAhead), so no worker waits while the job ends and Hydra starts
    the next; each job still stores and counts its own trials."""
    proc = subprocess.run(
        [sys.executable, "-c", SENT_LOG, "-m", "algo=fat", "M=1,2,3", *SMALL]
        + [f"executor={executor}", f"results_dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    [events] = [line.split(" ", 1)[1] for line in proc.stdout.splitlines() if line[:7] == "events "]
    assert json.loads(events) == [
        ["sent", 1],
        ["sent", 2],
        ["all in", 1],
        ["sent", 3],
        ["all in", 2],
        ["all in", 3],
    ]
    assert ran_counts(proc.stdout) == [6, 6, 6]
    df = table(tmp_path)
    assert len(df) == 18 and df["trial_key"].is_unique
    assert df.groupby("M").size().to_dict() == {1: 6, 2: 6, 3: 6}


def test_a_trial_two_jobs_share_runs_once_though_the_second_is_sent_ahead(tmp_path):
    """FAT reads no alpha, so algo.alpha=0,1 names the same trials in two jobs. The
    second is planned while the first's trials still run: it must find them under way
    and run none of them again."""
    proc = run_cli(tmp_path, "-m", "algo=fat", "algo.alpha=0,1", "M=1", *SMALL)
    assert ran_counts(proc.stdout) == [6, 0]
    assert "6 trials, 0 ran, 6 already stored" in proc.stdout.splitlines()[-1]
    assert len(table(tmp_path)) == 6


def test_no_config_file_sets_hydras_mode():
    """pipeline.composing leaves a -m run's mode to Hydra's default instead of composing
    the primary config to read it: true only while no file of conf/ sets hydra.mode."""
    from omegaconf import OmegaConf

    from pipeline.config import CONF_DIR

    files = sorted(CONF_DIR.rglob("*.yaml"))
    assert len(files) > 20
    for path in files:
        assert OmegaConf.select(OmegaConf.load(path), "hydra.mode") is None, path


def test_workers_start_with_hydra_only_for_a_local_sweep_into_an_empty_store(tmp_path):
    """The pool starts beside Hydra's start-up only when every job will have trials to
    run on it: the local executor, one store, no trial stored yet, and a job to run."""
    from pipeline.config import preflight
    from pipeline.run import local_workers_to_start

    def workers(*argv):
        return local_workers_to_start(list(argv), preflight(list(argv)))

    fresh = f"results_dir={tmp_path / 'fresh'}"
    assert workers("-m", "algo=proposed,fat", fresh) == 2  # conf/executor/local.yaml
    assert workers("--multirun", "executor.n_jobs=3", fresh) == 3
    assert workers("-m", "executor.n_jobs=1,2", fresh) == 0
    assert workers("executor=dask", fresh) == 0
    assert workers("--cfg", "job", fresh) == 0 and workers("-c", "job", fresh) == 0
    assert workers("-m", f"results_dir={tmp_path / 'a'},{tmp_path / 'b'}") == 0
    folder = store.partition_dir(tmp_path / "fresh", "proposed", "bottom_left", 1)
    folder.mkdir(parents=True)
    (folder / "part-0.parquet").write_bytes(b"")
    assert workers("-m", "algo=proposed,fat", fresh) == 0


def test_a_worker_loads_the_kernel_without_scipy_linalg():
    """A local worker's start (pipeline.trial_rows.load_kernel) keeps numba from importing
    scipy.linalg for its BLAS check; afterwards scipy.linalg imports, np.dot compiles, and
    the trial is the one the test process computes."""
    probe = (
        "import sys\n"
        "from pipeline.trial_rows import load_kernel\n"
        "load_kernel()\n"
        "print('scipy.linalg' in sys.modules, 'numba.np.arraymath' in sys.modules)\n"
        "import numba, numpy as np, scipy.linalg\n"
        "print(numba.njit(lambda a: np.dot(a, a))(np.ones(3)))\n"
        "from shepherding import simulate\n"
        "print(simulate('fat_occ', 3, 'surrounding', 4).path_length.hex())\n"
    )
    lines = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout.split()
    from shepherding import simulate

    expected = simulate("fat_occ", 3, "surrounding", 4).path_length.hex()
    assert lines == ["False", "True", "3.0", expected]
