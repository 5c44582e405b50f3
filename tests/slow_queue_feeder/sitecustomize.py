"""Loaded (as ``sitecustomize``) by a sweep under test: widens a race at exit so that it
happens every time instead of once in a few dozen interrupted sweeps.

loky's task-queue feeder thread is made to end 0.05 s late, after the pool's shutdown
has dropped the main thread's references to the queue, and to take 1 s between unlinking
a semaphore and unregistering it from loky's resource tracker. Each pool shutdown then
waits 0.15 s, so the process is still running when the feeder starts that clean-up. A
sweep that exits without waiting for the feeder leaves the tracker warning of a leaked
semaphore."""

import importlib
import threading
import time

queues = importlib.import_module("joblib.externals.loky.backend.queues")
synchronize = importlib.import_module("joblib.externals.loky.backend.synchronize")
tracker = importlib.import_module("joblib.externals.loky.backend.resource_tracker")
executor = importlib.import_module("joblib.externals.loky.process_executor")

feed, shutdown = queues.Queue._feed, executor.ProcessPoolExecutor.shutdown


def late_feed(*args):
    try:
        return feed(*args)
    finally:
        time.sleep(0.05)


def slow_cleanup(name):
    synchronize.sem_unlink(name)
    if threading.current_thread().name == "QueueFeederThread":
        time.sleep(1.0)
    tracker.unregister(name, "semlock")


def lingering_shutdown(self, *args, **kwargs):
    shutdown(self, *args, **kwargs)
    time.sleep(0.15)


queues.Queue._feed = staticmethod(late_feed)
synchronize.SemLock._cleanup = staticmethod(slow_cleanup)
executor.ProcessPoolExecutor.shutdown = lingering_shutdown
