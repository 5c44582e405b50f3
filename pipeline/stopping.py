"""How a sweep stops early, in one line: a signal (Ctrl-C, a batch scheduler's SIGTERM),
a full or read-only disk, or a lost dask scheduler.

Every trial written before the stop is complete and stays stored (the store writes
atomically), so the same command, run again, computes only what is missing.
"""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import sys
import threading
from collections.abc import Iterator

# errno -> how the one line says it
WRITE_ERRORS = {
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
}


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived. A BaseException, like KeyboardInterrupt, so no
    ``except Exception`` (Hydra's, joblib's) swallows it on its way to ``main``."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.exit_code = 128 + signum  # the shell's convention: 130 for SIGINT, 143 for SIGTERM


class Tally:
    """Trials stored by this command so far (the number the one-line stops report)."""

    stored = 0


# Code that must not be cut short by an exception: multiprocessing's and loky's
# book-keeping. Interrupted mid-way, a semaphore can be unlinked but never unregistered
# from loky's resource tracker, which then warns at exit that it "leaked" and fails to
# remove it again (FileNotFoundError): two lines of noise after the one line of a stop.
PROTECTED_CODE = (os.sep + "multiprocessing" + os.sep, os.sep.join(("", "loky", "backend", "")))
RETRY_SECONDS = 0.01


def in_protected_code(frame) -> bool:
    """Is the main thread, at ``frame``, inside code listed in PROTECTED_CODE?"""
    while frame is not None:
        if any(part in frame.f_code.co_filename for part in PROTECTED_CODE):
            return True
        frame = frame.f_back
    return False


@contextlib.contextmanager
def signals_raise_interrupted() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise :class:`Interrupted` in the main thread;
    a second signal while stopping is ignored, so the clean-up is not cut short. A
    signal that finds the main thread in protected code (:func:`in_protected_code`) is
    sent again every RETRY_SECONDS until it does not."""

    def handler(signum, frame):
        if in_protected_code(frame):
            threading.Timer(RETRY_SECONDS, os.kill, (os.getpid(), signum)).start()
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        raise Interrupted(signum)

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def write_error(err: OSError) -> str | None:
    """'no space left on device' etc. for an OSError that says the disk refuses writes,
    else None (pyarrow's OSErrors carry the errno but no file name)."""
    return WRITE_ERRORS.get(err.errno)


def interrupted_line() -> str:
    return f"interrupted: {Tally.stored} trials stored, rerun the same command to continue"


def stop_at_once_while_starting() -> None:
    """Until :func:`python_signals` (then :func:`signals_raise_interrupted`) takes over: a
    SIGINT or SIGTERM during the sweep's imports (most of a second, with nothing started
    or written) ends it at once in the one line and the shell's exit code, not in a
    KeyboardInterrupt traceback."""

    def stop(signum, frame) -> None:
        print(interrupted_line(), file=sys.stderr, flush=True)
        os._exit(128 + signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop)


def cannot_write_line(where, err: OSError, missing: int | None = None) -> str:
    """The one line for a store that refuses a write."""
    reason = write_error(err)
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        stored = f"{Tally.stored} trials stored"
        return f"error: cannot write {where}: {reason}; {stored}, rerun to continue"
    todo = "" if missing is None else f", {missing} still to run"
    return (
        f"error: cannot write {where}: {reason}; {Tally.stored} trials stored{todo}: "
        "make the store writable or choose another results_dir"
    )


def python_signals() -> None:
    """Python's own handling of SIGINT (KeyboardInterrupt) and SIGTERM (the default: the
    process ends) again, so that a signal after the sweep's end, once
    :func:`signals_raise_interrupted` has given back what it found, does not claim to
    have interrupted it."""
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
