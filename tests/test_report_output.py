"""The report's outputs through the real CLI: the default folder, one-unit replacement
(kill -9, Ctrl-C, a full disk), the manifest, and files the report did not write."""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline import store
from pipeline.report.output import MANIFEST, STAGING_PREFIX, report_output
from tests.disks import fill, tmpfs
from tests.test_report import TRIALS, report_cli, synthetic_row


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("store")
    for trial in TRIALS:
        store.write_trial(results, synthetic_row(*trial))
    return results


def manifest(out: Path) -> dict:
    return json.loads((out / MANIFEST).read_text())


def complete(out: Path) -> dict:
    """The manifest, after checking that every file it names is there with its bytes."""
    made = manifest(out)
    for name, digest in made["files"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name
    return made


def test_default_out_dir_is_results_report_and_manifest_covers_the_trials(results, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "pipeline.report", f"results_dir={results}"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = results / "report"
    made = complete(out)
    assert list(tmp_path.iterdir()) == []  # nothing in the working directory (no reports/)
    keys = sorted(synthetic_row(*t)["trial_key"] for t in TRIALS)
    assert made["n_trials"] == 18 and made["filter"] == "no filter"
    assert made["trial_keys_sha256"] == hashlib.sha256("\n".join(keys).encode()).hexdigest()
    assert {"summary.csv", "summary.md", "paired.csv", "fig2_performance.png"} <= set(made["files"])
    assert not list(out.glob(f"{STAGING_PREFIX}*"))


def test_only_files_an_earlier_report_wrote_are_removed(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "ablation.png").write_text("made by hand, not by a report")
    with report_output(out, {"n": 1}) as o:
        o.write_text("summary.md", "one")
        o.write_text("noise.png", "a figure this build makes")
        o.write_text("animations/a.gif", "GIF")
    assert (out / "noise.png").exists() and (out / "animations" / "a.gif").read_text() == "GIF"
    with report_output(out, {"n": 2}) as o:
        o.write_text("summary.md", "two")
    assert (out / "summary.md").read_text() == "two" and manifest(out)["n"] == 2
    assert not (out / "noise.png").exists() and not (out / "animations" / "a.gif").exists()
    assert (out / "notes.txt").read_text() == "mine"  # never written by a report: kept
    assert (out / "ablation.png").exists()


def test_an_exception_leaves_the_previous_report(tmp_path):
    with report_output(tmp_path, {"n": 1}) as o:
        o.write_text("summary.md", "one")
    with pytest.raises(RuntimeError), report_output(tmp_path, {"n": 2}) as o:
        o.write_text("summary.md", "two")
        raise RuntimeError("drawing failed")
    assert (tmp_path / "summary.md").read_text() == "one" and complete(tmp_path)["n"] == 1
    assert not list(tmp_path.glob(f"{STAGING_PREFIX}*"))


def test_a_commit_cut_short_is_finished_by_the_next_report(tmp_path, monkeypatch):
    """Killed between the commit record and the last rename: the next report completes it."""
    from pipeline.report import output

    with report_output(tmp_path, {"n": 1}) as o:
        o.write_text("a.csv", "a1")
        o.write_text("b.csv", "b1")
    real = os.replace

    def dies_after_first(src, dst):
        real(src, dst)
        if str(dst).endswith("a.csv"):
            raise KeyboardInterrupt  # stands in for kill -9 at this instant

    monkeypatch.setattr(output.os, "replace", dies_after_first)
    with pytest.raises(KeyboardInterrupt), report_output(tmp_path, {"n": 2}) as o:
        o.write_text("a.csv", "a2")
        o.write_text("b.csv", "b2")
    monkeypatch.setattr(output.os, "replace", real)
    output.recover(tmp_path)
    assert (tmp_path / "a.csv").read_text() == "a2" and (tmp_path / "b.csv").read_text() == "b2"
    assert complete(tmp_path)["n"] == 2


def test_kill_9_mid_report_leaves_the_previous_complete_report(results, tmp_path):
    out = tmp_path / "out"
    first = report_cli(f"results_dir={results}", f"out_dir={out}", "algo=proposed")
    assert first.returncode == 0, first.stderr
    before = complete(out)
    rng = random.Random(11)
    for _ in range(3):
        proc = subprocess.Popen(
            [sys.executable, "-m", "pipeline.report", f"results_dir={results}", f"out_dir={out}"],
            stderr=subprocess.PIPE,
            text=True,
        )
        while "summarising" not in proc.stderr.readline():  # the build has begun
            assert proc.poll() is None
        time.sleep(rng.uniform(0.0, 2.0))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        after = complete(out)  # never a mix: all of one build or all of the other
        assert after == before or after["n_trials"] == 18
    last = report_cli(f"results_dir={results}", f"out_dir={out}")
    assert last.returncode == 0 and complete(out)["n_trials"] == 18
    assert not list(out.glob(f"{STAGING_PREFIX}*"))  # the abandoned staging folders are gone


def test_ctrl_c_mid_report_is_one_line_and_keeps_the_previous(results, tmp_path):
    out = tmp_path / "out"
    assert report_cli(f"results_dir={results}", f"out_dir={out}", "M=1").returncode == 0
    before = complete(out)
    proc = subprocess.Popen(
        [sys.executable, "-m", "pipeline.report", f"results_dir={results}", f"out_dir={out}"],
        stderr=subprocess.PIPE,
        text=True,
    )
    while "summarising" not in proc.stderr.readline():
        assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    err = proc.stderr.read()
    assert proc.wait() == 130 and "Traceback" not in err
    assert err.strip().splitlines()[-1] == (
        f"interrupted: report not written; {out} holds the previous report"
    )
    assert complete(out) == before and not list(out.glob(f"{STAGING_PREFIX}*"))


def test_report_into_a_full_disk_is_one_line_and_keeps_the_previous(results, tmp_path):
    """A real full disk: a 4 MiB tmpfs holds one report, then is filled to the last byte."""
    with tmpfs(tmp_path / "disk", "4m") as disk:
        if disk is None:
            pytest.skip("mount -t tmpfs refused (not root?)")
        out = disk / "report"
        assert report_cli(f"results_dir={results}", f"out_dir={out}").returncode == 0
        before = complete(out)
        fill(disk)
        proc = report_cli(f"results_dir={results}", f"out_dir={out}")
        assert proc.returncode == 1 and "Traceback" not in proc.stderr
        assert proc.stderr.strip().splitlines()[-1] == (
            f"error: cannot write {out}: no space left on device; the previous report there "
            "is unchanged (give a writable out_dir=)"
        )
        assert complete(out) == before and not list(out.glob(f"{STAGING_PREFIX}*"))
