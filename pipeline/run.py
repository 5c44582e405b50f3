"""``python -m pipeline.run``: run a sweep of trials, storing each once.

    python -m pipeline.run -m algo=proposed,fat,fat_occ,ots M=1,3,5,10
    python -m pipeline.run -m +experiment=paper

Each Hydra job looks up which of its trials are stored (reading the key column of its
folders), runs only the rest on the configured executor, writes arriving results in
batches (a segment file at least every 2 s); a folder is compacted at a job's end when
it has gathered enough loose files, else once at the end of the sweep. A job's trials
are sent to the workers as soon as the job before has sent its last, so no worker
waits while one job ends and the next starts.
"""

from __future__ import annotations

from pipeline import stopping

if __name__ == "__main__":  # before the imports below: a second of Hydra, pandas, pyarrow
    stopping.stop_at_once_while_starting()

import datetime
import functools
import gc
import itertools
import os
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

import hydra
from omegaconf import OmegaConf

import shepherding
from pipeline import compact, composing, console, executors, store
from pipeline.config import CONF_DIR, preflight, robustness_label, skip_note, trial_specs
from pipeline.executors import ExecutorLostError, checked, run_dask, run_local
from pipeline.stopping import (
    Interrupted,
    Tally,
    cannot_write_line,
    interrupted_line,
    signals_raise_interrupted,
    write_error,
)


class CannotWriteError(Exception):
    """The store refuses writes and this job has trials to run (message: the one line)."""


def run_job(cfg, ahead: bool = False) -> dict:
    """Run the missing trials of one job; returns counts {total, ran, stored, damaged}.
    ``ahead``: a job of the sweep Hydra runs (not a stage of one): its trials may have
    been dispatched already, and the next job's are once this job's last are sent."""
    note = skip_note(cfg)
    if note is not None:
        print(note)
        return {"total": 0, "ran": 0, "stored": 0, "damaged": 0}
    sent_ahead = _TrialsAhead.take() if ahead else None
    made = None if sent_ahead is None else sent_ahead[0]
    specs, scans, todo = _plan(cfg, specs=made)  # the store as it is now
    for scan in scans.values():
        _name_once(scan)
    results_dir = Path(cfg.results_dir)
    if sent_ahead is not None:  # the trials the plan made ahead left to run: under way
        _, todo, results, dispatched = sent_ahead
    else:
        if todo:
            _check_writable(results_dir, next(iter(scans)), len(todo))
        dispatched = threading.Event()
        results = checked(_execute(todo, cfg.executor, dispatched))
    label = console.job_label(cfg.algo.name, cfg.M, robustness_label(specs[0].params))
    if todo:
        _ComposedAhead.start_next()  # composed as the workers run this job's trials
    before, writer = Tally.stored, store.SegmentWriter(results_dir)
    try:
        with console.progress_bar(len(todo), label, disable=not todo) as bar, writer:
            for rows in results:
                writer.append({**row, **_provenance()} for row in rows)
                Tally.stored = before + writer.stored
                console.clear_postfix(bar)
                bar.update(len(rows))
                if ahead and dispatched.is_set():
                    _TrialsAhead.start(cfg, todo)
                    ahead = False
    finally:
        Tally.stored = before + writer.stored
    for folder, scan in scans.items():
        written = writer.segments.get(folder, 0)
        if compact.due(scan, written) and (written or os.access(folder, os.W_OK)):
            done = compact.compact_partition(results_dir, folder, scan.damaged)
            for line in done.lines():
                print(line, file=sys.stderr)
        elif written:
            compact.defer(results_dir, folder)
    counts = {
        "total": len(specs),
        "ran": len(todo),
        "stored": len(specs) - len(todo),
        "damaged": sum(len(scan.damaged) for scan in scans.values()),
    }
    print(
        f"{label}: {counts['total']} trials, {counts['ran']} ran, "
        f"{counts['stored']} already stored; results in {store.trials_root(results_dir)}"
    )
    return counts


def _plan(cfg, running: frozenset = frozenset(), specs=None) -> tuple[list, dict, list]:
    """A job's trials: (specs, {folder: its scan}, the specs to run): those not stored
    (all with cfg.force) and not among the keys ``running`` (another job's, under way).
    ``specs``: the job's, if made already (their keys hashed with them)."""
    specs = trial_specs(cfg) if specs is None else specs
    results_dir = Path(cfg.results_dir)
    folders = {
        p: store.partition_dir(results_dir, cfg.algo.name, p, cfg.M)
        for p in dict.fromkeys(s.pattern for s in specs)
    }
    keys = [s.key for s in specs]  # each a hash: computed once
    stored, scans = set(), {}
    for folder in folders.values():
        found, scans[folder] = store.stored_keys(results_dir, folder, keys)
        stored |= found
    force = cfg.force  # a config lookup costs ~50 us: once, not per trial
    todo = [
        s
        for s, key in zip(specs, keys, strict=True)
        if (force or key not in stored) and key not in running
    ]
    return specs, scans, todo


class _TrialsAhead:
    """The next job's trials dispatched as this job's last ones run. A job's end
    (its last results written, Hydra's records of it and of the next job, the next
    job's plan) took ~0.1 s in which no worker had a trial: 1.9 s of each worker's
    35 in the 16-job sweep. Once the last batch of a job is sent, the next job of the
    batch (its config composed ahead by :class:`_ComposedAhead`) is planned and its
    batches sent behind it, leaving out the trials of the job still running; the next
    job takes them when Hydra starts it (a dask job sends all its batches at once, so
    its next job's are sent as its first results arrive). Only for a next job on the
    same executor that is neither skipped nor a precision replication's (whose stages
    are planned one after another); anything that stops the plan or the sending (a
    config that fails to compose, a store refusing writes, a scheduler gone) leaves the
    next job to meet it itself."""

    job = None  # (the job's identity, its specs, those to run, their results, dispatched)

    @classmethod
    def start(cls, cfg, running: list) -> None:
        following = _ComposedAhead.after.get(_ComposedAhead.current)
        composing = _ComposedAhead.ahead.get(following)
        if cls.job is not None or composing is None:
            return
        try:
            upcoming = composing.result()
            if upcoming.replication.name == "precision" or skip_note(upcoming) is not None:
                return
            if upcoming.executor != cfg.executor:  # another pool: not beside this one
                return
            specs, scans, todo = _plan(upcoming, frozenset(s.key for s in running))
            if todo:
                _check_writable(Path(upcoming.results_dir), next(iter(scans)), len(todo))
            dispatched = threading.Event()
            results = _execute(todo, upcoming.executor, dispatched)
        except Exception:  # noqa: BLE001 - the next job meets it again, and reports it
            return
        cls.job = (following, specs, todo, results, dispatched)

    @classmethod
    def take(cls) -> tuple | None:
        """(its specs, those to run, their results, the dispatched event) of the job
        Hydra runs now, if they were sent ahead."""
        if cls.job is None or cls.job[0] != _ComposedAhead.current:
            cls.drop()
            return None
        (_, specs, todo, results, dispatched), cls.job = cls.job, None
        return specs, todo, checked(results), dispatched

    @classmethod
    def drop(cls) -> None:
        """Stop trials sent ahead that no job will take (an interrupted or failed sweep)."""
        if cls.job is not None:
            results, cls.job = cls.job[3], None
            getattr(results, "close", lambda: None)()


def _check_writable(results_dir: Path, folder: Path, missing: int) -> None:
    """Before any trial is computed: can this store take a new file? (A complete store
    on a read-only disk is fine; one with trials still to run fails here, in one line.)"""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder, prefix=store.TEMP_PREFIX):
            pass
    except OSError as err:
        if write_error(err) is None:
            raise
        line = cannot_write_line(store.trials_root(results_dir), err, missing)
        raise CannotWriteError(line) from None


_NAMED: set = set()


def _name_once(scan: store.Scan) -> None:
    """Say once per process which files of a folder are not counted, and why."""
    for path in scan.damaged:
        if path not in _NAMED:
            print(
                f"damaged trial file {path}: not counted; this job recomputes any of its "
                "trials it held, and compaction moves it to damaged/",
                file=sys.stderr,
            )
    for path in scan.misplaced:
        if path not in _NAMED:
            print(f"misplaced trial file {path}: another folder's; not counted", file=sys.stderr)
    for path in scan.foreign:
        if path not in _NAMED:
            print(f"{path}: not a trial file of this store; skipped", file=sys.stderr)
    _NAMED.update(scan.damaged + scan.misplaced + scan.foreign)


def _execute(todo, executor, dispatched: threading.Event):
    if not todo:
        return iter(())
    if executor.name == "dask":
        return run_dask(
            todo,
            executor.address,
            executor.n_workers,
            executor.batch_size,
            executor.timeout,
            dispatched,
        )
    return run_local(todo, executor.n_jobs, executor.batch_size, dispatched)


def _provenance() -> dict:
    return {
        "package_version": shepherding.__version__,
        "git_commit": _git_commit(),
        "created_at": datetime.datetime.now(datetime.UTC),
    }


@functools.cache
def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


RECORDS = "shepherding-hydra"  # Hydra's records folder in the cache dir


def hydra_records() -> str:
    """Where Hydra keeps its records (conf/config.yaml's ${hydra_records:}): the user's
    cache dir, or the temp dir when that cannot be made. The folder's name is no Python
    name: a folder ``shepherding`` in a sweep's working directory would shadow the package
    in its workers (an editable install's finder comes after the working directory)."""
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    for root in (cache, Path(tempfile.gettempdir())):
        try:
            (root / RECORDS).mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        return str(root / RECORDS)
    return str(Path(tempfile.gettempdir()) / RECORDS)


OmegaConf.register_new_resolver("hydra_records", hydra_records, replace=True)
_jobs_run = 0  # Hydra jobs started; 0 after --cfg, --info, --help (then no "done in" line)


@hydra.main(config_path="../conf", config_name="config", version_base="1.3")
def _hydra_job(cfg) -> None:
    """One Hydra job; every way it can fail becomes one line and a non-zero exit (a
    SystemExit passes through Hydra untouched, so the remaining jobs never start)."""
    global _jobs_run
    _jobs_run += 1
    try:
        if cfg.replication.name == "precision" and skip_note(cfg) is None:
            from pipeline import replication  # scipy.stats: only for this (1 s of CPU)

            run_job(replication.pilot_cfg(cfg))
            for job in replication.second_stage(cfg):
                run_job(job)
        else:
            run_job(cfg, ahead=True)
    except ValueError as err:
        sys.exit(f"error: {err}")
    except CannotWriteError as err:
        sys.exit(str(err))
    except ExecutorLostError as err:
        sys.exit(f"error: {err}; {Tally.stored} trials stored, rerun to continue")
    except OSError as err:
        if write_error(err) is None:
            raise
        sys.exit(cannot_write_line(store.trials_root(cfg.results_dir), err))


def _compose_each_job_once() -> None:
    """Hydra's BasicSweeper composes every job's config twice: once to check that the
    whole batch composes (``validate_batch_is_legal``), then again to launch each job.
    :func:`pipeline.config.preflight` has checked every value of every job before Hydra
    starts, so the first pass is dropped: it was over a third of a warm sweep's time
    (issue 15). Any other sweeper (a plug-in's) keeps its check. The batch is handed to
    :class:`_ComposedAhead` instead. (Patched on the base class: Hydra re-executes its
    core plug-in modules when it scans for plug-ins, so a patch on BasicSweeper itself
    would be lost.)"""
    from hydra.plugins.sweeper import Sweeper

    check = getattr(Sweeper.validate_batch_is_legal, "__wrapped__", Sweeper.validate_batch_is_legal)

    @functools.wraps(check)
    def checked_by_preflight(self, batch) -> None:
        if type(self).__name__ != "BasicSweeper":
            check(self, batch)
        else:
            _ComposedAhead.plan(self.hydra_context.config_loader, self.config, batch)

    Sweeper.validate_batch_is_legal = checked_by_preflight
    _ComposedAhead.install()


class _ComposedAhead:
    """Each job's config composed while the job before it runs its trials. Hydra's
    BasicLauncher composes a job's config (~0.1 s of Hydra's defaults tree and merges)
    only once the job before it has ended, while every worker waits: a 16-job sweep's
    workers idled for 2 s of its 23. Here, once a job's trials are dispatched
    (:meth:`start_next`), the next job's config is composed in a background thread by
    the same call with the same arguments, and the launcher takes it when it asks for it
    (an error in composing it is raised then). A job with nothing to run composes
    nothing ahead: its main thread reads the store, and a thread composing beside it
    would only make each read wait for the GIL."""

    loader = master = load = pool = None  # the batch's loader and master config; Hydra's call
    after: dict = {}  # each job of the batch, (id(master config), overrides) -> the next one
    ahead: dict = {}  # job -> Future of its config
    current = None  # the job whose config the launcher took last

    @classmethod
    def plan(cls, loader, master, batch) -> None:
        jobs = [(id(master), tuple(overrides)) for overrides in batch]
        cls.loader, cls.master, cls.after = loader, master, dict(itertools.pairwise(jobs))
        cls.ahead, cls.current = {}, None

    @classmethod
    def install(cls) -> None:
        from hydra._internal.config_loader_impl import ConfigLoaderImpl

        cls.load = load = getattr(
            ConfigLoaderImpl.load_sweep_config, "__wrapped__", ConfigLoaderImpl.load_sweep_config
        )

        @functools.wraps(load)
        def load_ahead(self, master_config, sweep_overrides):
            cls.current = (id(master_config), tuple(sweep_overrides))
            future = cls.ahead.pop(cls.current, None)
            return load(self, master_config, sweep_overrides) if future is None else future.result()

        ConfigLoaderImpl.load_sweep_config = load_ahead

    @classmethod
    def start_next(cls) -> None:
        """Start composing the config of the job after the current one, if any."""
        from concurrent.futures import ThreadPoolExecutor

        following = cls.after.get(cls.current)
        if following is not None and following not in cls.ahead:
            if cls.pool is None:
                cls.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="compose")
            overrides = list(following[1])
            cls.ahead[following] = cls.pool.submit(cls.load, cls.loader, cls.master, overrides)


# Hydra's flags with which it runs no job.
NO_JOB_FLAGS = ("-c", "--cfg", "-h", "--help", "--hydra-help", "-i", "--info", "--version")
NO_JOB_FLAGS += ("-sc", "--shell-completion")


def local_workers_to_start(argv: list[str], overrides: dict) -> int:
    """How many local workers to start before Hydra does: the sweep's n_jobs when every
    job runs on the local executor into one store that holds no trial yet (so every
    job has trials to run), else 0 (a store with trials may need no worker at all; a
    --cfg, --info or --help run, no job)."""
    if any(a.split("=")[0] in NO_JOB_FLAGS for a in argv):
        return 0
    defaults = OmegaConf.load(CONF_DIR / "config.yaml")
    (results_dir, *more) = overrides.get("results_dir", [defaults.results_dir])
    if more or overrides.get("executor", ["local"]) != ["local"]:
        return 0
    if next(store.trials_root(results_dir).rglob("*.parquet"), None) is not None:
        return 0
    n_jobs = overrides.get(
        "executor.n_jobs", [OmegaConf.load(CONF_DIR / "executor/local.yaml").n_jobs]
    )
    return n_jobs[0] if len(n_jobs) == 1 else 0


def main() -> None:
    start = time.perf_counter()
    # A sweep that stops early cancels joblib's queued batches on purpose: no warning.
    warnings.filterwarnings("ignore", "[0-9]+ tasks (have been|which were)")
    stopping.python_signals()  # the early handler's work is done: the imports are in
    with signals_raise_interrupted():
        try:
            overrides = preflight(sys.argv[1:])
            os.environ[console.SWEPT_ENV] = ",".join(console.swept_keys(overrides))
            n_jobs = local_workers_to_start(sys.argv[1:], overrides)
            if n_jobs:
                executors.start_local_workers(n_jobs)
            _compose_each_job_once()
            composing.install()
            _hydra_job()
            for line in compact.compact_deferred().lines():  # the folders the jobs left loose
                print(line, file=sys.stderr)
        except ValueError as err:  # preflight's, or Hydra's own refusal of its arguments
            sys.exit(f"error: {err}")
        except Interrupted as stop:
            _TrialsAhead.drop()
            executors.shutdown()
            print(interrupted_line(), file=sys.stderr, flush=True)
            sys.exit(stop.exit_code)
        finally:
            _TrialsAhead.drop()
            executors.shutdown()
    if _jobs_run:
        print(f"done in {time.perf_counter() - start:.1f} s", file=sys.stderr)
    # Everything is written and every worker gone: the interpreter's last collection at
    # exit, over Hydra's, pandas' and pyarrow's objects, took 0.2-0.3 s of a sweep's wall
    # time with both cores idle. Frozen objects are left for the exit to drop unvisited.
    gc.freeze()


if __name__ == "__main__":
    main()
