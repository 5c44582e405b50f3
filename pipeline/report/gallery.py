"""The report page's animations: per algorithm and placement at M = 5, the quickest, median
and slowest successful trial and the first failure (lowest seed), each re-simulated from
its stored seed and parameters and drawn by :func:`pipeline.animate.animate`.

GIFs are cached by trial key in ``<out_dir>/animations/`` (the name also carries the
drawing settings): a rebuild re-draws only trials it has no file for, and files no longer
shown are deleted. A re-run that does not reproduce the stored steps is still drawn, under
a name ending in ``-differs``, and its caption says so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pipeline.animate import animate, default_params
from pipeline.trial_rows import params_from_columns
from shepherding import ALGORITHMS, PATTERNS, simulate

M = 5
FOLDER = "animations"
FPS, SIZE_PX, SECONDS = 10, 360, 10.0
STYLE = f"{SIZE_PX}px{FPS}fps"  # in the file name: other settings are other files
KINDS = ("quickest", "median", "slowest", "failure")


@dataclass(frozen=True)
class Clip:
    """One animation: which trial, why it was chosen, and its file relative to out_dir."""

    algo: str
    pattern: str
    kind: str
    seed: int
    steps: int
    success: bool
    file: str
    reproduced: bool
    command: str


def chosen(trials: pd.DataFrame) -> list[tuple[str, pd.Series]]:
    """(kind, row) per algorithm x placement at M: quickest, median (the lower one for an
    even count) and slowest success by (steps, seed), and the lowest-seed failure; each
    trial once."""
    picks = []
    trials = trials[trials["M"] == M]
    for algo in ALGORITHMS:
        for pattern in PATTERNS:
            rows = trials[(trials["algo"] == algo) & (trials["pattern"] == pattern)]
            won = rows[rows["success"]].sort_values(["steps", "seed"], kind="stable")
            lost = rows[~rows["success"]].sort_values("seed", kind="stable")
            found = {}
            if len(won):
                found |= {"quickest": 0, "median": (len(won) - 1) // 2, "slowest": len(won) - 1}
            seen = set()
            for kind, i in found.items():
                if i not in seen:
                    seen.add(i)
                    picks.append((kind, won.iloc[i]))
            if len(lost):
                picks.append(("failure", lost.iloc[0]))
    return picks


def rerun_command(row: pd.Series) -> str:
    """The ``python -m pipeline.animate`` line that draws this stored trial again."""
    algo = str(row["algo"])
    params = params_from_columns(row)
    plain = default_params(algo, {})
    changed = [
        f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
        for k, v in params.as_dict().items()
        if k != "goal" and v != getattr(plain, k)
    ]
    trial = f"algo={algo} M={int(row['M'])} pattern={row['pattern']} seed={int(row['seed'])}"
    return " ".join(["python -m pipeline.animate", trial, *changed])


def make_clips(trials: pd.DataFrame, cache: Path, out, progress) -> list[Clip]:
    """Draw every chosen trial's GIF into the build ``out`` (:mod:`pipeline.report.output`),
    or copy it from ``cache`` (the report folder of earlier builds) where one was drawn;
    GIFs no longer chosen are dropped with the previous build's files."""
    picks = chosen(trials)
    clips, drawn = [], 0
    for n, (kind, row) in enumerate(picks, 1):
        name = f"{row['trial_key']}-{STYLE}"
        same, differs = f"{FOLDER}/{name}.gif", f"{FOLDER}/{name}-differs.gif"
        found = next((f for f in (same, differs) if (Path(cache) / f).exists()), None)
        if found is not None:
            out.copy(Path(cache) / found, found)
        else:
            progress(
                f"animating {n}/{len(picks)}: {row['algo']} {row['pattern']} M={M} "
                f"seed={int(row['seed'])} ({kind}, {int(row['steps'])} steps)"
            )
            params = params_from_columns(row)
            result = simulate(row["algo"], M, row["pattern"], int(row["seed"]), params, record=True)
            ok = (result.success, result.steps) == (bool(row["success"]), int(row["steps"]))
            found = same if ok else differs
            animate(result, out.path(found), fps=FPS, size_px=SIZE_PX, seconds=SECONDS)
            drawn += 1
        clips.append(
            Clip(
                str(row["algo"]),
                str(row["pattern"]),
                kind,
                int(row["seed"]),
                int(row["steps"]),
                bool(row["success"]),
                found,
                found == same,
                rerun_command(row),
            )
        )
    progress(f"animations: {len(clips)} shown, {drawn} drawn, {len(clips) - drawn} from the cache")
    return clips
