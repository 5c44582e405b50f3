"""``python -m pipeline.animate``: re-simulate one trial and write it as an animated GIF.

    python -m pipeline.animate algo=proposed M=5 pattern=bottom_left seed=3
        [out=proposed-M5-bottom_left-seed3.gif] [format=gif] [fps=20] [every=k]
        [check=auto|true|false] [results_dir=results] [<Params field>=value ...]

The trial is looked up in the store (``results_dir``) by algo, pattern, M, seed and any
parameter given (e.g. ``alpha=0.5 d4=1``, ``fault_count=2``, ``noise_sigma=1``); a stored
trial supplies every parameter, and the re-run's success and steps must equal the stored
ones. ``check``: ``auto`` (default) checks when the trial is stored and otherwise runs it
with the paper's parameters (the algorithm's alpha as in conf/algo, and those given);
``true`` insists on a stored trial; ``false`` never reads the store. Frames: one every
``every`` steps (default: chosen so the GIF lasts about 10 s at ``fps``), the last state
always, held for 2 s.

From Python (e.g. a notebook): ``pipeline.animate.animate(result, path)`` for any
``shepherding.simulate(..., record=True)`` result (``shepherding`` itself writes no files).

GIF only (Pillow, already installed with matplotlib), not MP4: every browser plays a GIF
in an ``<img>`` opened from disk, no extra package (imageio-ffmpeg ships a 60 MB binary)
is needed, and at the default settings a 3,000-step trial stays well under 5 MB.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from shepherding import ALGORITHMS, Params, SimulationResult, simulate
from shepherding.drawing import TrialScene, outcome_text
from shepherding.placement import PLACEMENTS

SECONDS = 10.0
FPS = 20
SIZE_PX = 480
HOLD_MS = 2000  # the last frame's duration
COLOURS = 64  # one palette for all frames: the pictures have few colours
KEYS = ("algo", "M", "pattern", "seed", "out", "format", "fps", "every", "check", "results_dir")
PARAM_NAMES = tuple(f.name for f in dataclasses.fields(Params) if f.name != "goal")
CHECKS = ("auto", "true", "false")
BAD_ARGUMENT, NOT_STORED, MISMATCH = 2, 1, 1


class AnimateError(Exception):
    """A one-line problem to show the user, with the exit code to end with."""

    def __init__(self, message: str, code: int = BAD_ARGUMENT):
        super().__init__(message)
        self.code = code


def frame_times(steps: int, fps: int = FPS, every: int | None = None, seconds=SECONDS):
    """The steps drawn: 0, k, 2k, ... and the last; k = ``every``, else the smallest k
    that keeps the animation within ``seconds`` at ``fps``."""
    k = every or max(1, math.ceil(steps / (fps * seconds)))
    return sorted(set(range(0, steps + 1, k)) | {steps})


def render_frames(result: SimulationResult, times, size_px: int = SIZE_PX) -> list[Image.Image]:
    """One RGB picture, ``size_px`` square, per step in ``times``."""
    dpi = 100
    fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    scene = TrialScene(result, ax, times=times)
    ax.set_title(scene.title(), fontsize=8)
    for artist in scene.moving:
        artist.set_animated(True)
    canvas.draw()  # the still parts once (goal, frame, title); then only what moves
    still = canvas.copy_from_bbox(fig.bbox)
    frames = []
    for t in times:
        scene.show(t)
        if t == times[-1]:
            scene.clock.set_text(f"{scene.clock.get_text()}\n{outcome_text(result)}")
        canvas.restore_region(still)
        for artist in scene.moving:
            ax.draw_artist(artist)
        frames.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3]))
    return frames


def encode_gif(frames: list[Image.Image], fps: int, path: Path) -> None:
    """Write ``frames`` as a looping GIF on one shared palette, atomically (a temporary
    file beside ``path``, then renamed over it)."""
    palette = frames[-1].quantize(COLOURS, method=Image.Quantize.MAXCOVERAGE)
    indexed = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    durations = [round(1000 / fps)] * (len(frames) - 1) + [HOLD_MS]
    temp = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        indexed[0].save(
            temp,
            format="GIF",
            save_all=True,
            append_images=indexed[1:],
            duration=durations,
            loop=0,
        )
        os.replace(temp, path)
    finally:
        temp.unlink(missing_ok=True)


def animate(
    result: SimulationResult,
    path,
    fps: int = FPS,
    every: int | None = None,
    size_px: int = SIZE_PX,
    seconds: float = SECONDS,
) -> Path:
    """Write a recorded trial (``simulate(..., record=True)``) to ``path`` as a GIF of
    about ``seconds`` at ``fps`` (a frame every ``every`` steps if given); returns the path.

    >>> from shepherding import ALGORITHMS, simulate
    >>> animate(simulate(ALGORITHMS[0], 5, "bottom_left", 3, record=True), "trial.gif")
    """
    path = Path(path)
    times = frame_times(result.steps, fps, every, seconds)
    encode_gif(render_frames(result, times, size_px), fps, path)
    return path


# --- the command line -----------------------------------------------------------------


def parse_args(argv: list[str]) -> dict:
    """key=value arguments, checked; a one-line AnimateError naming any bad one."""
    values = {}
    for arg in argv:
        key, sep, text = arg.partition("=")
        if not sep:
            raise AnimateError(f"argument {arg!r} is not key=value")
        if key not in KEYS and key not in PARAM_NAMES:
            raise AnimateError(
                f"{key!r} is not a setting: use {', '.join(KEYS)} or a Params field "
                f"({', '.join(PARAM_NAMES)})"
            )
        if key in values:
            raise AnimateError(f"{key} is given twice")
        values[key] = text
    for key in ("algo", "M", "pattern", "seed"):
        if key not in values:
            raise AnimateError(f"{key}= is missing: name the trial by algo, M, pattern and seed")
    _choice("algo", values["algo"], ALGORITHMS)
    _choice("pattern", values["pattern"], tuple(PLACEMENTS))
    _choice("check", values.setdefault("check", "auto"), CHECKS)
    _choice("format", values.setdefault("format", "gif"), ("gif",), " (MP4: see --help)")
    for key, low in (("M", 1), ("seed", 0), ("fps", 1), ("every", 1)):
        if key in values:
            values[key] = _whole(key, values[key], low)
    values.setdefault("fps", FPS)
    if values["fps"] > 50:
        raise AnimateError(f"fps={values['fps']} is not allowed: GIFs play at most 50 frames/s")
    return values


def _choice(key: str, value: str, allowed, why: str = "") -> None:
    if value not in allowed:
        raise AnimateError(f"{key}={value!r} is not known: use one of {', '.join(allowed)}{why}")


def _whole(key: str, text: str, low: int) -> int:
    if not (text.isdigit() and int(text) >= low):
        raise AnimateError(f"{key}={text!r} is not allowed: need a whole number >= {low}")
    return int(text)


def output_path(values: dict) -> Path:
    """The GIF to write: ``out=`` or a name made from the trial, in a writable folder."""
    name = f"{values['algo']}-M{values['M']}-{values['pattern']}-seed{values['seed']}.gif"
    path = Path(values.get("out", name))
    if path.suffix.lower() != ".gif":
        raise AnimateError(f"out={str(path)!r} is not allowed: the file name must end in .gif")
    folder = path.parent
    if not folder.is_dir():
        raise AnimateError(f"out={str(path)!r}: the folder {folder} does not exist")
    if path.is_dir():
        raise AnimateError(f"out={str(path)!r} is a folder: give a file name ending in .gif")
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise AnimateError(f"out={str(path)!r} is not writable")
    return path


def given_params(values: dict) -> dict:
    """The Params fields given on the command line, typed and validated."""
    defaults = Params()
    typed = {}
    for key, text in values.items():
        if key not in PARAM_NAMES:
            continue
        kind = type(getattr(defaults, key))
        try:
            typed[key] = kind(text)
        except ValueError:
            need = {int: "a whole number", float: "a number", str: "text"}[kind]
            raise AnimateError(f"{key}={text!r} is not allowed: must be {need}") from None
    try:
        Params(**typed)
    except ValueError as err:
        raise AnimateError(str(err)) from None
    return typed


def stored_trial(values: dict, given: dict):
    """The one stored row of this trial, or None; AnimateError when several match."""
    from pipeline import store
    from pipeline.report.tables import varying_params

    trials, _ = store.read_trials(values.get("results_dir", "results"))
    keep = (
        (trials["algo"] == values["algo"])
        & (trials["pattern"] == values["pattern"])
        & (trials["M"] == values["M"])
        & (trials["seed"] == values["seed"])
    )
    for key, value in given.items():
        keep &= trials[key] == value
    rows = trials[keep]
    if len(rows) > 1:
        differ = ", ".join(
            f"{c}={'/'.join(map(str, sorted(rows[c].unique())))}" for c in varying_params(rows)
        )
        raise AnimateError(f"{len(rows)} stored trials match: choose one by {differ}")
    return rows.iloc[0] if len(rows) else None


def default_params(algo: str, given: dict) -> Params:
    """The paper's parameters with the algorithm's alpha (conf/algo), then ``given``."""
    from omegaconf import OmegaConf

    from pipeline.config import CONF_DIR

    alpha = OmegaConf.load(CONF_DIR / "algo" / f"{algo}.yaml").alpha
    return Params(**({"alpha": alpha} | given))


def _trial_text(values: dict, given: dict) -> str:
    named = " ".join(f"{k}={values[k]}" for k in ("algo", "M", "pattern", "seed"))
    return named + "".join(f" {k}={v}" for k, v in given.items())


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return 0
    try:
        values = parse_args(argv)
        path = output_path(values)
        given = given_params(values)
        row = None if values["check"] == "false" else stored_trial(values, given)
        if row is None and values["check"] == "true":
            raise AnimateError(
                f"no stored trial {_trial_text(values, given)} in "
                f"{values.get('results_dir', 'results')} (check=true needs one)",
                NOT_STORED,
            )
        if row is not None:
            from pipeline.trial_rows import params_from_columns

            params = params_from_columns(row)
        else:
            params = default_params(values["algo"], given)
        start = time.perf_counter()
        trial = (values["algo"], values["M"], values["pattern"], values["seed"])
        result = simulate(*trial, params, record=True)
        if row is not None and (result.success, result.steps) != (row["success"], row["steps"]):
            raise AnimateError(
                f"re-running {_trial_text(values, given)} gives success={result.success} "
                f"steps={result.steps}, but the store says success={bool(row['success'])} "
                f"steps={int(row['steps'])}: not drawn",
                MISMATCH,
            )
        times = frame_times(result.steps, values["fps"], values.get("every"))
        encode_gif(render_frames(result, times), values["fps"], path)
    except (AnimateError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return getattr(err, "code", BAD_ARGUMENT)
    checked = "matches the store" if row is not None else "not checked: not stored"
    print(
        f"animate: {result.steps} steps ({checked}), {len(times)} frames at {values['fps']} "
        f"fps, {path.stat().st_size / 1e6:.2f} MB in {time.perf_counter() - start:.1f} s: "
        f"{path}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
