"""Time ``pipeline.animate.animate`` at its defaults on a 3,000-step and a 206-step trial.

    python benchmarks/animate.py

Prints frames, seconds (simulation excluded) and file size of each. Targets: about 10 s of
animation and under 5 MB for a 3,000-step trial.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from PIL import Image

from pipeline.animate import animate
from shepherding import simulate

TRIALS = {  # (algo, M, pattern, seed): a 3,000-step failure and a short success
    "3,000-step": ("fat", 5, "bottom_left", 16),
    "206-step": ("proposed", 5, "bottom_left", 0),
}
LIMIT_MB = 5.0


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for label, (algo, M, pattern, seed) in TRIALS.items():
            result = simulate(algo, M, pattern, seed, record=True)  # FAT ignores alpha
            path = Path(tmp) / f"{label}.gif"
            start = time.perf_counter()
            animate(result, path)
            took = time.perf_counter() - start
            gif = Image.open(path)
            length = sum((gif.seek(i), gif.info["duration"])[1] for i in range(gif.n_frames)) / 1000
            size = path.stat().st_size / 1e6
            verdict = (
                ""
                if label != "3,000-step"
                else f" (target < {LIMIT_MB:g} MB: {'met' if size < LIMIT_MB else 'NOT met'})"
            )
            print(
                f"{label} trial {algo} M={M} {pattern} seed={seed}: {result.steps} steps, "
                f"{gif.n_frames} frames, {length:.1f} s long, drawn in {took:.1f} s, "
                f"{size:.2f} MB{verdict}"
            )


if __name__ == "__main__":
    main()
