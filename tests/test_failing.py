"""The sweep CLI failing cleanly: a full disk, a read-only store, Ctrl-C and SIGTERM, bad
inputs, the start-up guards, Hydra's own flags, and what the console shows per job."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from joblib.externals.loky.backend import resource_tracker

from pipeline import budget, console, store
from pipeline.stopping import Interrupted, signals_raise_interrupted
from tests.cli import MID_SWEEP, MID_SWEEP_TRIALS, ran_counts, run_cli, table
from tests.disks import read_only_view, tmpfs

SWEEP = ["-m", "algo=fat,proposed", "M=1,2", "n_seeds=10", "world.max_steps=30"]  # 120 trials


def cli(
    *args: str, cwd: Path, cache: Path | None = None, env: dict | None = None, **popen
) -> subprocess.Popen:
    """The sweep CLI in its own session, with Hydra's records under ``cache``
    (by default ``cwd``/cache) and ``env`` added to the environment."""
    env = {**os.environ, "XDG_CACHE_HOME": str(cache or cwd / "cache"), **(env or {})}
    return subprocess.Popen(
        [sys.executable, "-m", "pipeline.run", *args],
        cwd=cwd,
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **popen,
    )


def finish(proc: subprocess.Popen) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=300)
    return proc.returncode, out, err


def errors(stderr: str) -> list[str]:
    assert "Traceback" not in stderr, stderr
    return [line for line in stderr.splitlines() if line.startswith(("error:", "interrupted:"))]


def stored(results: Path) -> int:
    return store.count_trials(results)


def leftovers(results: Path) -> list[Path]:
    return [p for p in results.rglob("*") if p.name.startswith(store.TEMP_PREFIX)]


def live_members(pgid: int) -> list[str]:
    """Command lines of the processes (zombies aside) still in process group ``pgid``."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[2]) == pgid and fields[0] != "Z":
                members.append((stat.parent / "cmdline").read_text().replace("\0", " "))
        except (OSError, IndexError, ValueError):
            continue
    return members


def wait_gone(pgid: int, timeout: float = 5.0) -> list[str]:
    """[] once every process of the group has ended (resource trackers take a moment)."""
    deadline = time.monotonic() + timeout
    while (left := live_members(pgid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


# --------------------------------------------------------------------------- disk full


def test_disk_full_stops_at_the_first_failed_write_in_one_line(tmp_path):
    """A real full disk: a 64 KiB tmpfs holds a few of the store's segment files, not all."""
    with tmpfs(tmp_path / "disk", "64k") as disk:
        if disk is None:
            pytest.skip("mount -t tmpfs refused (not root?): see the injected test below")
        results = disk / "results"
        code, out, err = finish(cli(*SWEEP, f"results_dir={results}", cwd=tmp_path))
        assert code == 1
        [line] = errors(err)
        n = stored(results)
        assert 0 < n < 120
        assert line == (
            f"error: cannot write {store.trials_root(results)}: no space left on device; "
            f"{n} trials stored, rerun to continue"
        )
        # the job that met the full disk stopped, the ones after it never ran; the ones
        # before it (their segments fit, their compaction deferred to the sweep's end) are whole
        done = ran_counts(out)
        assert len(done) < 4 and all(r == 30 for r in done) and n >= 30 * len(done)
        assert leftovers(results) == []
        assert store.read_trials(results)[1] == []  # every stored file is intact
        moved = tmp_path / "moved"
        subprocess.run(["cp", "-a", str(results), str(moved)], check=True)
    proc = run_cli(moved, *SWEEP)
    assert sum(ran_counts(proc.stdout)) == 120 - n
    assert len(table(moved)) == 120


INJECT = """
import errno, runpy, sys
from pipeline import store
real, calls = store.write_rows, []
def failing(results_dir, rows, *args):
    calls.append(rows)
    if len(calls) == 3:
        raise OSError(errno.ENOSPC, "No space left on device")
    return real(results_dir, rows, *args)
store.write_rows = failing
sys.argv = ["pipeline.run", *sys.argv[1:]]
runpy.run_module("pipeline.run", run_name="__main__")
"""


def test_injected_write_failure_gives_the_same_line(tmp_path):
    """The same path without a mount: the store's third segment write fails with ENOSPC."""
    args = ["algo=fat", "M=1", "n_seeds=2", "world.max_steps=20", "executor.n_jobs=1"]
    proc = subprocess.run(
        [sys.executable, "-c", INJECT, *args, f"results_dir={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "XDG_CACHE_HOME": str(tmp_path / "c")},
    )
    assert proc.returncode == 1
    n = stored(tmp_path)  # the two segments written before (how many rows each: timing)
    assert 0 < n < 6 and leftovers(tmp_path) == []
    assert errors(proc.stderr) == [
        f"error: cannot write {store.trials_root(tmp_path)}: no space left on device; "
        f"{n} trials stored, rerun to continue"
    ]


# --------------------------------------------------------------------------- read-only


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("small")
    run_cli(results, "algo=fat", "M=1", "n_seeds=2", "world.max_steps=30")
    return results


def test_read_only_store(small, tmp_path):
    with read_only_view(small, tmp_path / "ro") as ro:
        if ro is None:
            pytest.skip("mount --bind / remount,ro refused (not root?)")
        code, out, err = finish(
            cli(
                "algo=fat",
                "M=1",
                "n_seeds=2",
                "world.max_steps=30",
                f"results_dir={ro}",
                cwd=tmp_path,
            )
        )
        assert code == 0 and ran_counts(out) == [0], err  # complete: nothing to write
        start = time.monotonic()
        code, out, err = finish(
            cli(
                "algo=fat",
                "M=1",
                "n_seeds=5",
                "world.max_steps=30",
                f"results_dir={ro}",
                cwd=tmp_path,
            )
        )
        assert code == 1 and time.monotonic() - start < 30
        assert err.strip().splitlines() == [
            f"error: cannot write {store.trials_root(ro)}: read-only file system; 0 trials "
            "stored, 9 still to run: make the store writable or choose another results_dir"
        ]  # before any computation: not even a progress bar
        report = subprocess.run(
            [
                sys.executable,
                "-m",
                "pipeline.report",
                f"results_dir={ro}",
                f"out_dir={tmp_path / 'report'}",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert report.returncode == 0, report.stderr
        assert (tmp_path / "report" / "summary.md").exists()


# --------------------------------------------------------------------------- signals


def interrupted_mid_sweep(tmp_path: Path, sig: signal.Signals, **cli_args):
    """MID_SWEEP into tmp_path/results, sent ``sig`` once 2 trials are stored: SIGINT to
    the whole process group (as Ctrl-C sends it), SIGTERM to the sweep alone (as a batch
    scheduler does). Checks that it ends in the one line with nothing after it; returns
    (process, exit code, seconds from the signal to the exit, trials stored)."""
    results = tmp_path / "results"
    proc = cli(*MID_SWEEP, f"results_dir={results}", cwd=tmp_path, **cli_args)
    deadline = time.monotonic() + 120
    while stored(results) < 2:
        assert proc.poll() is None, "the sweep finished before it could be interrupted"
        assert time.monotonic() < deadline
        time.sleep(0.02)
    sent = time.monotonic()
    os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig)
    returncode, out, err = finish(proc)
    took = time.monotonic() - sent
    n = stored(results)
    assert errors(err) == [f"interrupted: {n} trials stored, rerun the same command to continue"]
    assert "warn" not in err.lower(), err
    return proc, returncode, took, n


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_in_one_line_and_rerun_completes(tmp_path, sig, code):
    proc, returncode, took, n = interrupted_mid_sweep(tmp_path, sig)
    assert returncode == code and took < 5, took
    results = tmp_path / "results"
    assert leftovers(results) == []
    assert wait_gone(proc.pid) == [], "a worker outlived the sweep"
    if sig == signal.SIGINT:
        resumed = run_cli(results, *MID_SWEEP)
        assert ran_counts(resumed.stdout) == [MID_SWEEP_TRIALS - n]
        assert len(table(results)) == MID_SWEEP_TRIALS


def _catches(pid: int, sig: signal.Signals) -> bool:
    """Whether process pid has a handler of its own for ``sig`` (/proc's SigCgt mask)."""
    status = Path(f"/proc/{pid}/status").read_text()
    caught = int(
        next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16
    )
    return bool(caught >> (sig - 1) & 1)


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_sweep_imports_stops_it_in_one_line(tmp_path, sig, code):
    """A signal in the sweep's first second, while it imports Hydra, pandas and pyarrow
    (Python catches SIGTERM only once the sweep's own handler is in, so that is the
    moment to send it, and pyarrow's library not yet loaded shows it is still
    importing): the one line and the shell's exit code, no traceback."""
    proc = cli("-m", "algo=proposed,fat", f"results_dir={tmp_path / 'results'}", cwd=tmp_path)
    deadline = time.monotonic() + 30
    while not _catches(proc.pid, signal.SIGTERM):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.001)
    importing = "libarrow" not in Path(f"/proc/{proc.pid}/maps").read_text()
    os.kill(proc.pid, sig)
    assert importing, "the sweep caught signals only once its imports were done"
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == code
    assert err.splitlines() == [
        "interrupted: 0 trials stored, rerun the same command to continue"
    ], err
    assert not (tmp_path / "results").exists()


def test_an_interrupted_sweep_waits_for_lokys_queue_threads(tmp_path):
    """loky never joins its task queue's feeder thread, which may drop the last reference
    to the queue and unlink its semaphores as the process exits: the sweep must wait for
    it, or the resource tracker warns of a leaked semaphore. tests/slow_queue_feeder
    widens that race so that it happens every time."""
    widened = [str(Path(__file__).parent / "slow_queue_feeder"), os.environ.get("PYTHONPATH")]
    env = {"PYTHONPATH": os.pathsep.join(p for p in widened if p)}
    _, returncode, _, _ = interrupted_mid_sweep(tmp_path, signal.SIGTERM, env=env)
    assert returncode == 143


def test_a_signal_inside_the_resource_trackers_protocol_waits_for_its_end():
    """A signal that lands while the main thread talks to loky's resource tracker is
    raised once that call has returned: cut short, the tracker would keep a semaphore
    registered that was already unlinked and warn about it at exit."""
    tracker = resource_tracker._resource_tracker
    write, sent = tracker._write, []

    def signalled_write(message):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)  # the handler runs here, inside the tracker's protocol
        write(message)
        sent.append(message)

    with signals_raise_interrupted(), pytest.raises(Interrupted):
        tracker._write = signalled_write
        try:
            resource_tracker.register("/shepherding-test", "dummy")  # loky's test kind
        finally:
            tracker._write = write
        time.sleep(1)  # the retried signal arrives here
        pytest.fail("the signal was lost")
    assert len(sent) == 1
    resource_tracker.unregister("/shepherding-test", "dummy")


def test_signal_as_the_sweep_exits_leaves_no_worker_behind(tmp_path):
    """A SIGTERM just after 'done in': the sweep's loky workers must already be gone, not
    left holding its stdout and stderr until their idle timeout (300 s)."""
    proc = cli("algo=fat", "M=1", "n_seeds=2", "world.max_steps=100", "results_dir=r", cwd=tmp_path)
    for line in proc.stderr:
        if line.startswith("done in"):
            proc.send_signal(signal.SIGTERM)
            break
    out, err = proc.communicate(timeout=10)  # EOF once no process holds the pipes
    assert proc.returncode in (0, -signal.SIGTERM)
    assert wait_gone(proc.pid) == [], "a worker outlived the sweep"


# --------------------------------------------------------------------------- bad inputs


@pytest.mark.parametrize(
    "args, named",
    [
        (["M=null"], "M=null is not allowed"),
        (["pattern.names=[]"], "pattern.names=[] is not allowed"),
        (["results_dir=/proc/x"], "results_dir='/proc/x' is not allowed"),
        (["results_dir="], "results_dir='' is not allowed"),
        (["seed_offset=9223372036854775807", "n_seeds=2"], "the last seed 9223372036854775808"),
        (["sheep.N=1000000000"], "sheep.N=1000000000 M=5 needs about"),
        (["M=100000"], "above budget.trial_steps=1e+09: add confirm=true"),
        (["n_seeds=100000000"], "300000000 trials"),
        (["world.max_steps=1000000000"], "of up to 1000000000 steps"),
        (["confirm=yes"], "confirm='yes' is not allowed"),
        (["-m", "--cfg", "job", "algo=fat,proposed"], "Only one of --run, --multirun, --cfg"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing_anywhere(tmp_path, args, named):
    code, out, err = finish(cli(*args, cwd=tmp_path))
    assert code == 1
    assert err.strip().splitlines() == errors(err) and len(errors(err)) == 1, err
    assert named in err
    assert list(tmp_path.iterdir()) == []  # no store, no Hydra records, nothing


def test_non_finite_result_is_an_error_naming_the_trial(tmp_path):
    args = ["algo=proposed", "M=2", "pattern=top_right", "n_seeds=1", "world.max_steps=50"]
    code, out, err = finish(cli(*args, "shepherd.d4=1e308", "results_dir=r", cwd=tmp_path))
    assert code == 1
    [line] = errors(err)
    assert "trial algo=proposed pattern=top_right M=2 seed=0 gave path_length=nan" in line
    assert stored(tmp_path / "r") == 0


def test_confirm_lets_a_sweep_over_budget_run(tmp_path):
    args = ["algo=fat", "M=1", "pattern=top_right", "n_seeds=1", "world.max_steps=20"]
    code, _, err = finish(cli(*args, "budget.trial_steps=10", "results_dir=r", cwd=tmp_path))
    # 1 trial x 20 steps x ((50 sheep + 1 shepherd) / 55)^2 = 17.19 paper-size trial-steps
    assert code == 1 and "up to 17 trial-steps" in err and "confirm=true" in err
    code, out, err = finish(
        cli(*args, "budget.trial_steps=10", "confirm=true", "results_dir=r", cwd=tmp_path)
    )
    assert code == 0 and ran_counts(out) == [1], err


def test_estimates_by_hand():
    assert budget.trial_bytes(50, 5, 3000) == 320 * 50 + 128 * 5
    assert budget.trial_bytes(50, 5, 3000, record=True) == 16640 + 8 * 3001 * 55 * 2
    job = budget.Job(N=105, M=5, max_steps=3000, trials=10, noisy=False)
    assert budget.trial_steps(job) == pytest.approx(10 * 3000 * 4)  # (110 / 55)^2 = 4


# --------------------------------------------------------------------------- Hydra's own


def test_hydra_flags_and_groups_pass_through(tmp_path):
    code, out, err = finish(cli("--cfg", "job", cwd=tmp_path))
    assert code == 0 and "results_dir: results" in out and "done in" not in err + out
    code, out, err = finish(cli("--info", cwd=tmp_path))
    assert code == 0 and "Config search path" in out and "done in" not in err + out
    args = ["algo=fat", "M=1", "pattern=top_right", "n_seeds=1", "world.max_steps=20"]
    code, out, err = finish(
        cli(
            *args,
            "hydra/job_logging=disabled",
            "hydra/hydra_logging=disabled",
            "results_dir=r",
            cwd=tmp_path,
        )
    )
    assert code == 0 and ran_counts(out) == [1], err
    code, out, err = finish(cli("hydra/launcher=joblib", "n_seeds=1", cwd=tmp_path))
    assert "is not a setting" not in err  # Hydra's to judge (the plugin may be missing)


def test_hydra_records_stay_out_of_the_store(tmp_path):
    args = ["algo=fat", "M=1", "pattern=top_right", "n_seeds=1", "world.max_steps=20"]
    code, _, err = finish(cli(*args, "results_dir=r", cwd=tmp_path))
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == ["trials"]
    assert list((tmp_path / "cache" / "shepherding-hydra" / "run").iterdir())


def test_sweep_run_from_the_cache_dir_does_not_import_its_records(tmp_path):
    """Hydra's records folder is no importable name: a folder ``shepherding`` in the
    working directory is what the workers of an editable install would import instead."""
    args = ["algo=fat", "M=1", "pattern=top_right", "n_seeds=4", "world.max_steps=20"]
    code, out, err = finish(cli(*args, "results_dir=r", cwd=tmp_path, cache=tmp_path))
    assert code == 0, err
    assert ran_counts(out) == [4]


# --------------------------------------------------------------------------- console


def test_each_job_line_names_the_swept_values_and_progress_is_lines(tmp_path):
    args = ["-m", "algo=proposed", "M=1", "algo.alpha=0,1", "shepherd.d4=0,2"]
    small = ["pattern=top_right", "n_seeds=1", "world.max_steps=20", "results_dir=r"]
    code, out, err = finish(cli(*args, *small, cwd=tmp_path))
    assert code == 0, err
    jobs = [line.split(":")[0] for line in out.splitlines() if " ran, " in line]
    assert jobs == [f"proposed M=1 algo.alpha={a} shepherd.d4={d}" for a in (0, 1) for d in (0, 2)]
    assert "\r" not in err  # stderr is a pipe here: whole lines, no redraws
    bars = [line for line in err.splitlines() if "trial" in line]
    assert bars and all(line.startswith("proposed M=1 algo.alpha=") for line in bars)


def test_an_edit_to_any_kernel_source_makes_the_cache_cold(tmp_path, monkeypatch):
    """The "compiling" notice follows what numba recompiles: every file the kernel is
    compiled from (shepherding.kernel_cache), not kernel.py alone."""
    sources = []
    for name in ("kernel.py", "kernel_grid.py", "params.py"):
        sources.append(tmp_path / name)
        sources[-1].write_text("")
    index = tmp_path / "cache" / "kernel.run_steps-960.py311.nbi"
    index.parent.mkdir()
    index.write_bytes(b"")
    monkeypatch.setattr(console, "KERNEL_SOURCES", tuple(sources))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(index.parent))
    now = time.time()
    os.utime(index, (now, now))
    for path in sources:
        os.utime(path, (now - 10, now - 10))
    assert not console.kernel_cache_cold()
    os.utime(sources[1], (now + 10, now + 10))  # kernel_grid.py edited after the compile
    assert console.kernel_cache_cold()


def test_swept_keys_and_cold_kernel_cache(tmp_path, monkeypatch):
    assert console.swept_keys({"M": [5], "algo.alpha": [0, 1], "n": [2, 2]}) == ["algo.alpha"]
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert console.kernel_cache_cold()
    bar = console.progress_bar(3, "x")
    assert bar.postfix == "compiling the numba kernel"
    console.clear_postfix(bar)
    assert not bar.postfix
    bar.close()
