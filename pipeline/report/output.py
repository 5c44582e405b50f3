"""A report's files, written as one unit: a report killed part-way leaves the previous
complete report, and a report deletes only files that an earlier report wrote.

    with report_output(out_dir, covers) as out:
        out.write_text("summary.md", text)
        frame.to_csv(out.path("summary.csv"), index=False)   # any writer, into out.path()
        out.save_figure("fig2_performance.png", fig)
        out.copy(gif, "animations/proposed-top_right-3.gif")

Everything goes first into a staging folder ``<out_dir>/.report-staging-<pid>-*`` (same
disk, so moving is a rename). Leaving the block normally commits: a commit record is
written into the staging folder (the commit point), the staged files are renamed into
place, files the previous build wrote and this one did not are removed, and
``report-manifest.json`` is written last: it names the build's files (with SHA-256) and
which trials it covers. An exception, a signal or a kill before the commit point
leaves out_dir as it was (the next report removes the abandoned staging folder); a kill
in the few renames after it is finished by the next report before it starts.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

MANIFEST = "report-manifest.json"
STAGING_PREFIX = ".report-staging-"
COMMIT = ".commit.json"


class ReportOutput:
    """Where one build's files are staged; every name is relative to out_dir."""

    def __init__(self, staging: Path):
        self.staging = staging.resolve()
        self.names: list[str] = []

    def path(self, name: str) -> Path:
        """The staged path to write ``name`` to (its folders made)."""
        target = self.staging / name
        if self.staging not in target.resolve().parents:
            raise ValueError(f"report file {name!r} is not inside the report folder")
        target.parent.mkdir(parents=True, exist_ok=True)
        if name not in self.names:
            self.names.append(name)
        return target

    def write_text(self, name: str, text: str) -> None:
        self.path(name).write_text(text, encoding="utf-8")

    def save_figure(self, name: str, fig, **savefig) -> None:
        fig.savefig(self.path(name), **savefig)

    def copy(self, source, name: str) -> None:
        """``source`` as ``name``: a hard link where it can be (same bytes, same mtime,
        no copy), else a copy keeping its times."""
        target = self.path(name)
        try:
            os.link(source, target)
        except OSError:
            shutil.copy2(source, target)


@contextlib.contextmanager
def report_output(out_dir, covers: dict) -> Iterator[ReportOutput]:
    """Stage a build's files, then commit them into ``out_dir`` as one unit.

    ``covers``: what the build was made from (e.g. results_dir, filter, number of trials
    and a digest of their keys), recorded in the manifest."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    recover(out_dir)
    staging = Path(tempfile.mkdtemp(dir=out_dir, prefix=f"{STAGING_PREFIX}{os.getpid()}-"))
    out = ReportOutput(staging)
    try:
        yield out
        files = {name: _sha256(staging / name) for name in sorted(out.names)}
        _atomic_write(staging / COMMIT, _dumps({**covers, "files": files}))
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _apply(out_dir, staging)


def recover(out_dir: Path) -> None:
    """Finish any build that reached its commit point; remove the staging folders of
    builds whose process is gone (a live one may be a concurrent report: left alone)."""
    for staging in sorted(out_dir.glob(f"{STAGING_PREFIX}*")):
        if (staging / COMMIT).exists():
            _apply(out_dir, staging)
        elif not _alive(staging.name[len(STAGING_PREFIX) :].split("-")[0]):
            shutil.rmtree(staging, ignore_errors=True)


def read_manifest(out_dir) -> dict:
    """The last complete build's manifest ({} when none was made)."""
    try:
        return json.loads((Path(out_dir) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _apply(out_dir: Path, staging: Path) -> None:
    """Move a committed build into place; safe to repeat after a kill part-way."""
    plan = json.loads((staging / COMMIT).read_text(encoding="utf-8"))
    for name in plan["files"]:
        source, target = staging / name, out_dir / name
        if source.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(source, target)
    for name in set(read_manifest(out_dir).get("files", {})) - set(plan["files"]):
        (out_dir / name).unlink(missing_ok=True)  # an earlier build's file this one did not make
    _atomic_write(out_dir / MANIFEST, _dumps(plan))
    shutil.rmtree(staging, ignore_errors=True)


def _atomic_write(target: Path, text: str) -> None:
    temp = target.with_name(f".{target.name}.{os.getpid()}.part")
    try:
        temp.write_text(text, encoding="utf-8")
        os.replace(temp, target)
    except BaseException:
        temp.unlink(missing_ok=True)
        raise


def _dumps(data: dict) -> str:
    return json.dumps(data, indent=1, sort_keys=True, default=str) + "\n"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _alive(pid: str) -> bool:
    try:
        os.kill(int(pid), 0)
    except (ValueError, ProcessLookupError):
        return False
    except PermissionError:
        return True
    return True
