"""What a sweep shows while it runs: a label per job that names every value in which the
jobs differ, and a progress bar (a live bar on a terminal, a line every so often when
stderr goes to a file)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from tqdm import tqdm

from shepherding.kernel_cache import KERNEL_SOURCES, PACKAGE

SWEPT_ENV = "SHEPHERDING_SWEPT"  # the keys a multirun sweeps, set by pipeline.run.main
LINE_EVERY_S = 30.0  # progress lines into a file: one per this many seconds (and the last)


def swept_keys(values: dict[str, list]) -> list[str]:
    """The override keys that take more than one value across a multirun's jobs."""
    return [key for key, vals in values.items() if len({repr(v) for v in vals}) > 1]


def job_label(algo: str, M: int, robustness: list[str]) -> str:
    """'proposed M=5 algo.alpha=0.5 shepherd.d4=2': the algorithm, M, this job's value of
    every other swept key (from Hydra's overrides of the job), then the robustness settings
    that differ from the plain model (``robustness``, as overrides)."""
    shown = {"algo", "M", *(r.split("=", 1)[0] for r in robustness)}
    swept = [k for k in os.environ.get(SWEPT_ENV, "").split(",") if k and k not in shown]
    mine = _job_overrides()
    extra = [f"{key}={mine[key]}" for key in swept if key in mine]
    return " ".join([f"{algo} M={M}", *extra, *robustness])


def _job_overrides() -> dict[str, str]:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return {}
    pairs = (o.split("=", 1) for o in HydraConfig.get().overrides.task if "=" in o)
    return {key.lstrip("+~"): value for key, value in pairs}


class _Lines:
    """A file for tqdm that turns each '\\r' redraw into a line of its own."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, text: str) -> None:
        text = text.replace("\r", "").strip()
        if text:
            self.stream.write(text + "\n")

    def flush(self) -> None:
        self.stream.flush()


def progress_bar(total: int, desc: str, disable: bool = False) -> tqdm:
    """A tqdm bar on stderr, shown from the start (0/total), saying "compiling" until the
    first trials arrive when numba has no cached kernel yet."""
    live = sys.stderr.isatty()
    bar = tqdm(
        total=total,
        desc=desc,
        unit="trial",
        file=sys.stderr if live else _Lines(sys.stderr),
        mininterval=0.1 if live else LINE_EVERY_S,
        disable=disable,
    )
    if not disable and kernel_cache_cold():
        bar.set_postfix_str("compiling the numba kernel", refresh=True)
    return bar


def kernel_cache_cold() -> bool:
    """True when numba's on-disk cache holds no kernel at least as new as every file it
    is compiled from (shepherding.kernel_cache: an edit to any of them recompiles it), so
    the first trials wait for a compile (tens of seconds) rather than a load."""
    cache_dir = Path(os.environ.get("NUMBA_CACHE_DIR") or PACKAGE / "__pycache__")
    index = list(cache_dir.rglob("kernel.run_steps-*.nbi")) if cache_dir.is_dir() else []
    source = max(path.stat().st_mtime for path in KERNEL_SOURCES)
    return not any(p.stat().st_mtime >= source for p in index)


def clear_postfix(bar: tqdm) -> None:
    if bar.postfix:
        bar.set_postfix_str("", refresh=False)
