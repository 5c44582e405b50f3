"""Real full and read-only disks for the failure tests: a small tmpfs, and a read-only bind
mount (the tests and CI run as root; without mount rights these return None)."""

from __future__ import annotations

import contextlib
import subprocess
from collections.abc import Iterator
from pathlib import Path


def _mount(*args: str) -> bool:
    return subprocess.run(["mount", *args], capture_output=True).returncode == 0


def _umount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True)


@contextlib.contextmanager
def tmpfs(path: Path, size: str) -> Iterator[Path | None]:
    """A tmpfs of ``size`` (e.g. "256k") mounted at ``path``, or None if mount is refused."""
    path.mkdir(parents=True, exist_ok=True)
    if not _mount("-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)):
        yield None
        return
    try:
        yield path
    finally:
        _umount(path)


@contextlib.contextmanager
def read_only_view(source: Path, path: Path) -> Iterator[Path | None]:
    """``source`` seen read-only at ``path`` (bind mount, remounted ro), or None."""
    path.mkdir(parents=True, exist_ok=True)
    if not _mount("--bind", str(source), str(path)):
        yield None
        return
    try:
        if not _mount("-o", "remount,ro,bind", str(path)):
            yield None
            return
        yield path
    finally:
        _umount(path)


def fill(folder: Path) -> None:
    """Fill the disk holding ``folder`` to the last byte."""
    with open(folder / "filler", "wb", buffering=0) as f, contextlib.suppress(OSError):
        while True:
            f.write(b"\0" * 4096)
