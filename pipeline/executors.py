"""Where batches of trials run. Each executor yields result rows as batches finish;
the caller alone writes them, so workers need no shared filesystem."""

from __future__ import annotations

import atexit
import functools
import math
import threading
import time
from collections.abc import Iterator

import joblib

from pipeline.trial_rows import TrialSpec, load_kernel, trial_rows
from shepherding.results import METRICS

HEARTBEAT_S = 1.0  # how often a dask sweep checks that its scheduler and workers are there
# The numeric measures of a trial (the metrics table), each checked finite before storing.
NUMERIC_METRICS = tuple(m.name for m in METRICS if m.dtype != "bool")


class ExecutorLostError(Exception):
    """The dask scheduler, or every worker, went away mid-sweep (message names which)."""


def checked(results: Iterator[list[dict]]) -> Iterator[list[dict]]:
    """``results`` with every row checked finite before it can be stored: a NaN or an
    infinity (e.g. from shepherd.d4=1e308 overflowing) is an error naming the trial.
    However it ends, ``results`` is closed then, in this thread: an error's traceback
    would otherwise keep a joblib generator alive past the pool's shutdown, and its
    clean-up then raced the pool's (loky's resource tracker once printed a KeyError
    traceback for joblib's temporary folder)."""
    try:
        for rows in results:
            for row in rows:
                for field in NUMERIC_METRICS:
                    value = row[field]
                    if not math.isfinite(value):
                        raise ValueError(
                            f"trial algo={row['algo']} pattern={row['pattern']} M={row['M']} "
                            f"seed={row['seed']} gave {field}={value}: its parameters "
                            "overflow the model (nothing of it was stored); use smaller values"
                        )
            yield rows
    finally:
        getattr(results, "close", lambda: None)()


def shutdown() -> None:
    """End every worker this process started (joblib's loky pool, dask clients) and wait
    until they and their threads are gone. The pool's workers are killed, mid-trial in
    a failed or interrupted sweep, idle at a sweep's end (0.06 s, where letting them
    exit took 0.38 s). Waiting matters even then: a signal arriving as the sweep exits
    would otherwise leave workers holding its stdout and stderr until loky's idle
    timeout (300 s), and a queue thread still ending as the process exits leaves loky's
    resource tracker warning of a "leaked semlock" (:func:`_join_queue_feeders`)."""
    from joblib.externals.loky import reusable_executor

    executor = reusable_executor._executor  # the pool joblib's loky backend reuses, if any
    if executor is not None:
        executor.shutdown(wait=True, kill_workers=True)
        _join_queue_feeders()
    if dask_client.cache_info().currsize:
        for client in _clients:
            client.close(timeout=2)
        dask_client.cache_clear()


FEEDER_JOIN_S = 2.0  # a closed queue's feeder thread ends within milliseconds


def _join_queue_feeders() -> None:
    """Wait for the feeder threads of the pool's closed task queue. loky never joins the
    feeder of a queue its own process created, and the feeder, ending, may drop the last
    reference to the queue: its semaphores are then unlinked in that daemon thread. If
    the process exits between a semaphore's unlink and the message that unregisters it,
    loky's resource tracker reports it leaked and fails to remove it again."""
    for thread in threading.enumerate():
        if thread.name == "QueueFeederThread":
            thread.join(FEEDER_JOIN_S)


def batches(specs: list[TrialSpec], batch_size: int, workers: int) -> list[list[TrialSpec]]:
    """Consecutive chunks, each at most ``batch_size`` and at most the remainder's share
    of 2 x workers: large while much is left, down to single trials at the end, so few
    tasks are sent and no worker waits long on another's last batch (guided scheduling)."""
    chunks, start = [], 0
    while start < len(specs):
        size = max(1, min(batch_size, (len(specs) - start) // (2 * workers)))
        chunks.append(specs[start : start + size])
        start += size
    return chunks


def start_local_workers(n_jobs: int) -> None:
    """Start the loky pool :func:`run_local` will use, in a daemon thread, each worker
    loading the compiled kernel (:func:`pipeline.trial_rows.load_kernel`), while Hydra
    starts in the main thread: a worker's start and first trial (0.5 s, mostly numba's
    import and cache) then overlap Hydra's start-up instead of following it. Whatever
    stops it (an interrupted or failed sweep shutting the pool down) ends it silently:
    the sweep reports for itself."""

    def start() -> None:
        try:
            with joblib.parallel_config(backend="loky"):
                joblib.Parallel(n_jobs=n_jobs)(joblib.delayed(load_kernel)() for _ in range(n_jobs))
        except BaseException:  # noqa: BLE001 - the sweep, not this thread, says what went wrong
            pass

    threading.Thread(target=start, name="start-workers", daemon=True).start()


def run_local(
    specs: list[TrialSpec], n_jobs: int, batch_size: int, dispatched: threading.Event
) -> Iterator[list[dict]]:
    """joblib worker processes (loky); the pool and each worker's loaded kernel are kept
    across calls, so the numba kernel is loaded once per worker, not per trial. The
    first batches are sent at once, the rest as batches finish; ``dispatched`` is set as
    the last is sent. Several calls may be under way at once: their batches queue for
    the same workers, in the order sent."""
    chunks = batches(specs, batch_size, n_jobs)

    def tasks():
        for sent, chunk in enumerate(chunks, 1):
            if sent == len(chunks):
                dispatched.set()
            yield joblib.delayed(trial_rows)(chunk)

    with joblib.parallel_config(backend="loky"):
        return joblib.Parallel(n_jobs=n_jobs, return_as="generator_unordered")(tasks())


def run_dask(
    specs: list[TrialSpec],
    address: str | None,
    n_workers: int,
    batch_size: int,
    timeout: float,
    dispatched: threading.Event,
) -> Iterator[list[dict]]:
    """A dask.distributed cluster: the scheduler at ``address``, or a LocalCluster of
    ``n_workers`` single-threaded processes on 127.0.0.1 when no address is given.
    Connects before returning (so an unreachable scheduler fails before any trial) and
    sends every batch, then sets ``dispatched``; lost tasks are rescheduled by dask;
    finished batches are yielded as they arrive."""
    client = dask_client(address, n_workers, timeout)
    workers = max(1, len(client.scheduler_info()["workers"]))
    futures = client.map(trial_rows, batches(specs, batch_size, workers), pure=False)
    dispatched.set()
    return _as_completed(client, futures, timeout)


def _as_completed(client, futures, timeout: float) -> Iterator[list[dict]]:
    """Finished batches as they arrive. Every HEARTBEAT_S without one, check that the
    scheduler answers and has a worker; ExecutorLostError once either has been missing for
    ``timeout`` s (dask itself would wait forever for a worker, and hands back a lost
    scheduler's futures as cancelled)."""
    from concurrent.futures import CancelledError

    from distributed import wait

    pending, seen = set(futures), time.monotonic()
    while pending:
        try:
            try:
                done, pending = wait(pending, timeout=HEARTBEAT_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            batches, stuck = [], False
            for future in done:
                # One fetch that times out (its worker died) is enough for this round: the
                # rest wait for the next, so the health check below runs every ~2 s even
                # when many finished batches were held by lost workers.
                rows = None if stuck else _result(future)
                if rows is None:
                    stuck = True
                    pending.add(future)
                else:
                    batches.append(rows)
        except (OSError, CancelledError):  # the connection, or the scheduler's futures, gone
            raise ExecutorLostError(f"dask scheduler {_where(client)} was lost mid-sweep") from None
        yield from batches
        problem = _health(client)
        if problem is None:
            seen = time.monotonic()
        elif time.monotonic() - seen > timeout:
            raise ExecutorLostError(f"dask scheduler {_where(client)} {problem} for {timeout:g} s")


def _result(future) -> list[dict] | None:
    """A finished batch's rows, or None when they cannot be fetched within a heartbeat
    (the worker holding them died: dask reschedules the batch, so it is pending again).
    A failed task raises its own exception; a cancelled one (how dask hands back a lost
    scheduler's work) CancelledError."""
    if future.status == "cancelled":
        from concurrent.futures import CancelledError

        raise CancelledError(future.key)
    try:
        rows = future.result(timeout=HEARTBEAT_S)
    except TimeoutError:
        return None
    future.release()
    return rows


def _health(client) -> str | None:
    """None while the scheduler is connected and has a worker, else what is wrong."""
    if client.status != "running":
        return "is unreachable"
    try:
        workers = client.sync(client._update_scheduler_info, n_workers=-1, callback_timeout=2)
    except (OSError, TimeoutError):
        return "is unreachable"
    return None if workers.get("workers") else "has no workers"


def _where(client) -> str:
    return client.scheduler.address if client.scheduler is not None else "(unknown address)"


@functools.cache
def dask_client(address: str | None, n_workers: int, timeout: float):
    """One client per address for the whole process (a multirun's jobs share it)."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)
    if address is None:
        # The workers' statistical profiler samples every 10 ms: on 2 cores it costs more
        # than it tells. (On a cluster: DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False.)
        dask.config.set({"distributed.worker.profile.enabled": False})
        cluster = LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = Client(cluster, timeout=timeout)
    else:
        try:
            client = Client(address, timeout=timeout)
        except (OSError, TimeoutError) as err:
            raise ValueError(
                f"executor.address={address!r} cannot be reached within "
                f"{timeout:g} s: start a dask scheduler there or fix the address"
            ) from err
    atexit.register(client.close)
    _clients.append(client)
    return client


_clients: list = []
