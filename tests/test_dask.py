"""The dask executor against real scheduler and worker processes on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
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

pytest.importorskip("distributed")

SWEEP = ["-m", "algo=proposed,fat", "M=1,3", *SMALL]


def spawn(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        args, cwd=cwd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


@pytest.fixture
def cluster(tmp_path):
    """A `dask scheduler` and two `dask worker` processes; every one stopped afterwards."""
    info = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [
        spawn(
            *dask,
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(info),
            cwd=tmp_path,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not info.exists():
            assert time.monotonic() < deadline, "scheduler did not start"
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        worker = [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            address,
            "--nthreads",
            "1",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
            "--local-directory",
            str(tmp_path / "scratch"),
        ]
        procs += [spawn(*worker, cwd=tmp_path) for _ in range(2)]
        yield address, procs
    finally:
        for proc in reversed(procs):
            stop(proc)


@pytest.fixture(scope="module")
def local_table(tmp_path_factory) -> pd.DataFrame:
    results = tmp_path_factory.mktemp("local")
    run_cli(results, *SWEEP)
    return table(results)[RESULT_COLUMNS]


def test_external_scheduler_matches_local_executor(cluster, tmp_path, local_table):
    address, _ = cluster
    run_cli(tmp_path, *SWEEP, "executor=dask", f"executor.address={address}")
    pd.testing.assert_frame_equal(table(tmp_path)[RESULT_COLUMNS], local_table)


def test_local_cluster_matches_local_executor(tmp_path, local_table):
    proc = run_cli(tmp_path, *SWEEP, "executor=dask")
    assert ran_counts(proc.stdout) == [6, 6, 6, 6]
    pd.testing.assert_frame_equal(table(tmp_path)[RESULT_COLUMNS], local_table)


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    start = time.monotonic()
    proc = run_cli(
        tmp_path,
        "n_seeds=1",
        "executor=dask",
        "executor.address=tcp://127.0.0.1:9",
        "executor.timeout=2",
        check=False,
    )
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "tcp://127.0.0.1:9" in lines[0], proc.stderr
    assert time.monotonic() - start < 30
    assert store.count_trials(tmp_path) == 0


def test_worker_killed_mid_sweep_loses_nothing(cluster, tmp_path):
    address, procs = cluster
    args = [*MID_SWEEP, "executor=dask", f"executor.address={address}", "executor.batch_size=1"]
    sweep = subprocess.Popen(
        [sys.executable, "-m", "pipeline.run", *args, f"results_dir={tmp_path}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while store.count_trials(tmp_path) < 2:
        assert sweep.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(procs[1].pid, signal.SIGKILL)
    sweep.communicate(timeout=300)
    finished = store.count_trials(tmp_path)
    resumed = run_cli(tmp_path, *args)
    assert ran_counts(resumed.stdout) == [MID_SWEEP_TRIALS - finished]
    assert len(table(tmp_path)) == MID_SWEEP_TRIALS


def sweep_until_stored(address: str, results: Path, n: int) -> subprocess.Popen:
    args = [*MID_SWEEP, "executor=dask", f"executor.address={address}", "executor.batch_size=1"]
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pipeline.run",
            *args,
            "executor.timeout=5",
            f"results_dir={results}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while store.count_trials(results) < n:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    return proc


@pytest.mark.parametrize("lost", ["scheduler", "every worker"])
def test_lost_scheduler_or_workers_end_in_one_line_and_rerun_completes(cluster, tmp_path, lost):
    address, procs = cluster
    sweep = sweep_until_stored(address, tmp_path, 2)
    start = time.monotonic()
    for proc in procs[:1] if lost == "scheduler" else procs[1:]:
        os.killpg(proc.pid, signal.SIGKILL)
    try:
        _, err = sweep.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(sweep.pid, signal.SIGKILL)
        _, err = sweep.communicate()
        raise AssertionError(f"the sweep hung after losing the {lost}: {err}") from None
    took = time.monotonic() - start
    n = store.count_trials(tmp_path)
    what = "was lost mid-sweep" if lost == "scheduler" else "has no workers for 5 s"
    assert sweep.returncode == 1 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"error: dask scheduler {address} {what}; {n} trials stored, rerun to continue"
    )
    assert took < 5 + 10  # executor.timeout, plus a heartbeat and the exit
    resumed = run_cli(tmp_path, *MID_SWEEP, "executor=dask")  # a fresh local cluster
    assert ran_counts(resumed.stdout) == [MID_SWEEP_TRIALS - n]
    assert len(table(tmp_path)) == MID_SWEEP_TRIALS
