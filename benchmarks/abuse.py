"""Tried as an adversary would: one printed line per case (issue 11's measure-and-report).

    PYTHONPATH=$PWD python benchmarks/abuse.py [--kills 20] [--seeds 300] [--only storm]

- kill -9 storm: a clean sweep is timed, then the same sweep into another store is killed
  (`kill -9` of its process group) --kills times and restarted, then run to completion;
  its trials are compared with the clean run's, trial by trial. A quarter of the kills
  land at a random moment of start-up; the rest at a random moment after the restart's
  first stored trial (so every such kill interrupts computing and writing).
- full disk (a 64 KiB tmpfs, as tests/test_failing.py's), read-only store (a read-only
  bind mount), Ctrl-C (SIGINT to the process group), SIGTERM, a lost dask scheduler,
  every bad input of issue 11.

Needs root for the mounts (the cases say so when they cannot mount). Run from the
repository root with PYTHONPATH=$PWD.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from pipeline import store
from tests.cli import RESULT_COLUMNS, ran_counts
from tests.disks import read_only_view, tmpfs

SMALL = ["-m", "algo=fat,proposed", "M=1,2", "n_seeds=10", "world.max_steps=30"]
# Long enough (about 3 s of trials on 2 cores) for a signal to land mid-sweep, after the
# first segment file (written 2 s after the first trial) is stored.
HEAVY = ["algo=fat", "M=1", "n_seeds=40", "sheep.N=200", "world.max_steps=1500"]
HEAVY_TRIALS = 120
BAD = [
    ["M=null"],
    ["pattern.names=[]"],
    ["results_dir=/proc/x"],
    ["results_dir="],
    ["seed_offset=9223372036854775807", "n_seeds=2"],
    ["sheep.N=1000000000"],
    ["M=100000"],
    ["n_seeds=100000000"],
    ["world.max_steps=1000000000"],
    ["algo=proposed", "M=2", "n_seeds=1", "world.max_steps=50", "shepherd.d4=1e308"],
    ["-m", "--cfg", "job", "algo=fat,proposed"],
]


def sweep(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pipeline.run", *args],
        cwd=cwd,
        env={**os.environ, "XDG_CACHE_HOME": str(cwd / "cache")},
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def done(proc: subprocess.Popen) -> tuple[int, str, str]:
    out, err = proc.communicate(timeout=1800)
    return proc.returncode, out, err


def stored(results: Path) -> int:
    """Trials stored in ``results`` (not files: a segment file holds many)."""
    return store.count_trials(results)


def last_line(err: str) -> str:
    lines = err.strip().splitlines()
    tracebacks = err.count("Traceback")
    return (lines[-1] if lines else "(nothing)") + (
        f" [{tracebacks} tracebacks]" * bool(tracebacks)
    )


def trials(results: Path) -> pd.DataFrame:
    df, damaged = store.read_trials(results)
    assert not damaged, damaged
    return df.sort_values("trial_key").reset_index(drop=True)[RESULT_COLUMNS]


def kill_storm(work: Path, kills: int, seeds: int, rng: random.Random) -> str:
    args = ["-m", "algo=fat,proposed", "M=1,3", f"n_seeds={seeds}", "sheep.N=100"]
    start = time.perf_counter()
    proc = sweep(*args, "results_dir=clean", cwd=work)
    while stored(work / "clean") == 0 and proc.poll() is None:
        time.sleep(0.01)
    first_s = time.perf_counter() - start
    code, _, err = done(proc)
    clean_s = time.perf_counter() - start
    assert code == 0, err
    # Each kill lands within half the restart's share of the clean run's trial-storing
    # time (its start-up, before the first stored trial, left out: every restart pays
    # it), so the sweep is still running at the last kill.
    window_s = (clean_s - first_s) / (2 * kills)
    storm_start, landed = time.perf_counter(), 0
    for _ in range(kills):
        before = stored(work / "storm")
        proc = sweep(*args, "results_dir=storm", cwd=work)
        if rng.random() < 0.25:  # during start-up and the store lookup
            time.sleep(rng.uniform(0.2, 3.0))
        else:  # while trials are being computed and written
            while stored(work / "storm") == before and proc.poll() is None:
                time.sleep(0.01)
            time.sleep(rng.uniform(0.0, window_s))
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            landed += 1
        proc.communicate()
    partial = stored(work / "storm")
    code, out, err = done(sweep(*args, "results_dir=storm", cwd=work))
    assert code == 0, err
    clean, storm = trials(work / "clean"), trials(work / "storm")
    same = clean.equals(storm)
    storm_s = time.perf_counter() - storm_start
    return (
        f"kill -9 storm: {landed} of {kills} kills landed over {storm_s:.0f} s "
        f"(clean sweep {clean_s:.0f} s, {len(clean)} trials); {partial} stored before completion, "
        f"{sum(ran_counts(out))} computed after; {len(storm)} trials, each once, "
        f"{'all equal to' if same else 'DIFFERENT from'} the clean run"
    )


def disk_full(work: Path) -> str:
    with tmpfs(work / "disk", "64k") as disk:
        if disk is None:
            return "disk full: SKIPPED (mount -t tmpfs refused: not root?)"
        start = time.perf_counter()
        code, out, err = done(sweep(*SMALL, f"results_dir={disk}/r", cwd=work))
        took = time.perf_counter() - start
        temps = [p for p in disk.rglob("*") if p.name.startswith(store.TEMP_PREFIX)]
        return (
            f"disk full (64 KiB tmpfs): exit {code} after {took:.1f} s, jobs finished "
            f"{len(ran_counts(out))} of 4, {len(temps)} temporary files left; "
            f"{last_line(err)}"
        )


def read_only(work: Path) -> str:
    base = ["algo=fat", "M=1", "n_seeds=2", "world.max_steps=30"]
    code, _, err = done(sweep(*base, "results_dir=ro-src", cwd=work))
    assert code == 0, err
    with read_only_view(work / "ro-src", work / "ro") as ro:
        if ro is None:
            return "read-only store: SKIPPED (mount --bind refused: not root?)"
        complete, out, _ = done(sweep(*base, f"results_dir={ro}", cwd=work))
        start = time.perf_counter()
        code, _, err = done(sweep(*base, "n_seeds=4", f"results_dir={ro}", cwd=work))
        took = time.perf_counter() - start
        report = subprocess.run(
            [
                sys.executable,
                "-m",
                "pipeline.report",
                f"results_dir={ro}",
                f"out_dir={work / 'ro-report'}",
            ],
            capture_output=True,
            text=True,
            timeout=600,
        )
        return (
            f"read-only store: complete sweep exit {complete} ({ran_counts(out)} ran), report "
            f"exit {report.returncode}; with missing trials exit {code} after {took:.1f} s: "
            f"{last_line(err)}"
        )


def signalled(work: Path, sig: signal.Signals) -> str:
    results = work / f"sig-{sig.name}"
    proc = sweep(*HEAVY, f"results_dir={results}", cwd=work)
    while stored(results) < 2 and proc.poll() is None:
        time.sleep(0.02)
    sent = time.perf_counter()
    os.killpg(proc.pid, sig) if sig == signal.SIGINT else proc.send_signal(sig)
    code, _, err = done(proc)
    took = time.perf_counter() - sent
    temps = [p for p in results.rglob("*") if p.name.startswith(store.TEMP_PREFIX)]
    code2, out, _ = done(sweep(*HEAVY, f"results_dir={results}", cwd=work))
    return (
        f"{sig.name}: exit {code}, stopped {took:.2f} s after the signal, {len(temps)} "
        f"temporary files; {last_line(err)}; rerun exit {code2}, ran {ran_counts(out)}, "
        f"{stored(results)} of {HEAVY_TRIALS} stored"
    )


def dask_loss(work: Path) -> str:
    info = work / "scheduler.json"
    sched = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_scheduler",
            "--host",
            "127.0.0.1",
            "--port",
            "0",
            "--no-dashboard",
            "--scheduler-file",
            str(info),
        ],
        cwd=work,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while not info.exists():
        time.sleep(0.1)
    address = json.loads(info.read_text())["address"]
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            address,
            "--nthreads",
            "1",
            "--no-dashboard",
            "--host",
            "127.0.0.1",
        ],
        cwd=work,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        results = work / "dask"
        args = [*HEAVY, "executor=dask", f"executor.address={address}", "executor.batch_size=1"]
        proc = sweep(*args, "executor.timeout=5", f"results_dir={results}", cwd=work)
        while stored(results) < 2 and proc.poll() is None:
            time.sleep(0.02)
        lost = time.perf_counter()
        os.killpg(sched.pid, signal.SIGKILL)
        code, _, err = done(proc)
        took = time.perf_counter() - lost
    finally:
        for p in (worker, sched):
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    code2, out, _ = done(sweep(*HEAVY, "executor=dask", f"results_dir={results}", cwd=work))
    return (
        f"dask scheduler lost: exit {code}, {took:.1f} s after the loss (executor.timeout=5); "
        f"{last_line(err)}; rerun on a local cluster exit {code2}, "
        f"{stored(results)} of {HEAVY_TRIALS} stored"
    )


def bad_inputs(work: Path) -> str:
    clean = 0
    for args in BAD:
        code, _, err = done(sweep(*args, cwd=work / "bad"))
        lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
        written = [p for p in (work / "bad").iterdir()]
        ok = code == 1 and len(lines) == 1 and "Traceback" not in err
        ok = ok and (written == [] or args[-1] == "shepherd.d4=1e308")
        clean += ok
        if not ok:
            print(f"  bad input {' '.join(args)}: exit {code}: {last_line(err)}", flush=True)
        for p in written:
            subprocess.run(["rm", "-rf", str(p)])
    return f"bad inputs: {clean} of {len(BAD)} give one error line, exit 1, nothing written"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=20)
    parser.add_argument("--seeds", type=int, default=300)
    parser.add_argument("--only", help="run one case: bad, disk, ro, int, term, dask, storm")
    opts = parser.parse_args()
    rng = random.Random(2026)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        (work / "bad").mkdir()
        cases = {
            "bad": lambda: bad_inputs(work),
            "disk": lambda: disk_full(work),
            "ro": lambda: read_only(work),
            "int": lambda: signalled(work, signal.SIGINT),
            "term": lambda: signalled(work, signal.SIGTERM),
            "dask": lambda: dask_loss(work),
            "storm": lambda: kill_storm(work, opts.kills, opts.seeds, rng),
        }
        for name, case in cases.items():
            if opts.only in (None, name):
                print(case(), flush=True)


if __name__ == "__main__":
    main()
