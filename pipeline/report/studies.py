"""The robustness studies' figures: success rate and completion time against the number
of failing shepherds (``resilience.png``), the sensing noise (``noise.png``) and the flock
size (``flock_size.png``), each drawn only when the stored trials vary its parameter.

Each figure shows the figure setting (:mod:`pipeline.report.select`) in every parameter
but its own axis (and, for resilience, the fault mode and step), so e.g. the noise figure is at
k = 0 and N = 50 when those are stored. k = 0 is the plain model whatever the mode (its
trials are stored with mode "freeze"), so it starts the line of every mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from pipeline.report import figures
from pipeline.report.select import at_setting, departures


@dataclass(frozen=True)
class Study:
    file: str
    axis: str  # the parameter column on the x axis
    xlabel: str
    title: str
    free: tuple[str, ...] = ()  # further columns not held at the figure setting


STUDIES = (
    Study(
        "resilience.png",
        "fault_count",
        "failing shepherds k",
        "Shepherd failure: k of the M shepherds fail",
        free=("fault_mode", "fault_step"),
    ),
    Study("noise.png", "noise_sigma", "sensing noise sigma", "Noisy sensing"),
    Study("flock_size.png", "N", "flock size N", "Flock size"),
)


def studies(summary: pd.DataFrame, trials: pd.DataFrame, setting: dict, out, progress):
    """Draw every study the trials vary into ``out`` (a :class:`ReportOutput`); returns
    summary.md's note for each."""
    return [_study(s, summary, trials, setting, out, progress) for s in STUDIES]


def _study(study: Study, summary, trials, setting, out, progress) -> str:
    free = (study.axis, *study.free)
    shown = at_setting(trials, setting, free=free)
    if shown[study.axis].nunique() < 2:
        return f"- `{study.file}`: not made: no trials vary {study.axis} at the figure setting.\n"
    progress(f"drawing {study.file}")
    cells = at_setting(summary, setting, free=free)
    title, panels, shared = study.title, {"": cells}, ""
    if study.free:
        step, panels = _fault_panels(cells, shown)
        shown = shown[(shown["fault_count"] == 0) | (shown["fault_step"] == step)]
        title += f" at step {step}"
        shared = " (k = 0, the plain model, starts every mode's line)"
    panels = {label: _varying_lines(part, study.axis) for label, part in panels.items()}
    note = f"model_version {shown['model_version'].max()}; other parameters: " + departures(
        shown, skip=free
    )
    figures.study(panels, study.axis, study.xlabel, out.path(study.file), f"{title}\n{note}")
    return f"- `{study.file}`: {title}; one line per algorithm and M{shared}; {note}.\n"


def _varying_lines(cells: pd.DataFrame, axis: str) -> pd.DataFrame:
    """Only the (algorithm, M) lines that the study varies: e.g. the paper sweep's k = 0
    trials of every other algorithm and M are not a line of the resilience figure."""
    spread = cells.groupby(["algo", "M"])[axis].transform("nunique")
    return cells[spread >= 2]


def _fault_panels(cells: pd.DataFrame, shown: pd.DataFrame) -> tuple[int, dict]:
    """Resilience: (the fault step shown, {" (mode)": its cells}). One step: the paper
    study's 100 if stored, else the most common among failing trials. k = 0 is the plain
    model (stored as "freeze", step 100), so its cells go into every mode's panels."""
    failing = shown[shown["fault_count"] > 0]
    steps = failing["fault_step"].value_counts()
    step = 100 if 100 in steps.index else int(min(steps.index[steps == steps.max()]))
    base = cells["fault_count"] == 0
    if "fault_step" in cells:
        cells = cells[base | (cells["fault_step"] == step)]
        base = cells["fault_count"] == 0
    modes = sorted(failing.loc[failing["fault_step"] == step, "fault_mode"].unique())
    if "fault_mode" not in cells:  # one mode stored
        return step, {f" ({modes[0]})": cells}
    return step, {f" ({m})": cells[base | (cells["fault_mode"] == m)] for m in modes}
