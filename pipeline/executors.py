"""Where batches of trials run. Each executor yields result rows as batches finish;
the caller alone writes them, so workers need no shared filesystem."""

from __future__ import annotations

import atexit
import functools
from collections.abc import Iterator

import joblib

from pipeline.trial_rows import TrialSpec, trial_rows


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


def run_local(specs: list[TrialSpec], n_jobs: int, batch_size: int) -> Iterator[list[dict]]:
    """joblib worker processes (loky); the pool and each worker's loaded kernel are kept
    across calls, so the numba kernel is loaded once per worker, not per trial."""
    chunks = batches(specs, batch_size, n_jobs)
    with joblib.parallel_config(backend="loky"):
        yield from joblib.Parallel(n_jobs=n_jobs, return_as="generator_unordered")(
            joblib.delayed(trial_rows)(chunk) for chunk in chunks
        )


def run_dask(
    specs: list[TrialSpec], address: str | None, n_workers: int, batch_size: int, timeout: float
) -> Iterator[list[dict]]:
    """A dask.distributed cluster: the scheduler at ``address``, or a LocalCluster of
    ``n_workers`` single-threaded processes on 127.0.0.1 when no address is given.
    Connects before returning (so an unreachable scheduler fails before any trial);
    lost tasks are rescheduled by dask; finished batches are yielded as they arrive."""
    client = dask_client(address, n_workers, timeout)
    workers = max(1, len(client.scheduler_info()["workers"]))
    futures = client.map(trial_rows, batches(specs, batch_size, workers), pure=False)
    return _as_completed(futures)


def _as_completed(futures) -> Iterator[list[dict]]:
    from distributed import as_completed

    for future, rows in as_completed(futures, with_results=True):
        future.release()
        yield rows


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
    return client
