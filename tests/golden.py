"""Golden results: a few dozen trials pinned to the last bit for the current MODEL_VERSION.

    python -m tests.golden              # check: every pinned trial still gives its result
    python -m tests.golden --regenerate # after bumping MODEL_VERSION: pin the new results

A change to the model that alters any pinned trial fails tests/test_golden.py until
``shepherding.params.MODEL_VERSION`` is bumped (so stored trials of the old model are
never reused) and the goldens are regenerated; regenerating refuses to pin different
results under an unchanged MODEL_VERSION (new cases, such as a new built-in algorithm's,
are pinned without a bump). Trials run as the sweep runs them
(:func:`pipeline.trial_rows.trial_row`): every algorithm, placement and robustness
option; the trial key is pinned too.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pipeline.trial_rows import TrialSpec, trial_row
from shepherding import ALGORITHMS, MODEL_VERSION, PATTERNS, Params

GOLDEN_FILE = Path(__file__).with_name("golden.json")


def cases() -> list[tuple[str, str, int, int, dict]]:
    """(algo, pattern, M, seed, Params changes) of every pinned trial."""
    plain = [
        (algo, pattern, (1, 3, 5, 10)[(i + j) % 4], 10 * i + j, {})
        for i, algo in enumerate(ALGORITHMS)
        for j, pattern in enumerate(PATTERNS)
    ]
    robust = [
        (algo, PATTERNS[i % 3], M, 7 + i, changes)
        for i, algo in enumerate(ALGORITHMS)
        for M, changes in [
            (5, {"fault_count": 2, "fault_step": 50}),
            (3, {"fault_count": 1, "fault_step": 0, "fault_mode": "remove"}),
            (4, {"noise_sigma": 2.0}),
        ]
    ]
    variants = [
        ("proposed", "surrounding", 5, 3, {"alpha": 0.5, "d4": 4.0}),
        ("fat", "top_right", 5, 3, {"N": 25}),
        ("fat_occ", "bottom_left", 5, 3, {"theta": 0.2}),
        ("ots", "surrounding", 5, 3, {"ots_radius": 15.0}),
        ("proposed", "bottom_left", 10, 3, {"fault_count": 10, "noise_sigma": 1.0}),
    ]
    return plain + robust + variants


def compute() -> list[dict]:
    """Each case's key and (success, steps, path length as exact hex)."""
    pinned = []
    for algo, pattern, M, seed, changes in cases():
        spec = TrialSpec(algo, pattern, M, seed, Params().replace(**changes))
        row = trial_row(spec)
        pinned.append(
            {
                "algo": algo,
                "pattern": pattern,
                "M": M,
                "seed": seed,
                "params": changes,
                "trial_key": spec.key,
                "success": bool(row["success"]),
                "steps": int(row["steps"]),
                "path_length": float(row["path_length"]).hex(),
            }
        )
    return pinned


def load() -> dict:
    return json.loads(GOLDEN_FILE.read_text())


def _case(trial: dict) -> tuple:
    params = json.dumps(trial["params"], sort_keys=True)
    return (trial["algo"], trial["pattern"], trial["M"], trial["seed"], params)


def changed(stored: list[dict], now: list[dict]) -> list[str]:
    """One line per pinned trial whose result (or key) is no longer what was pinned."""
    computed = {_case(t): t for t in now}
    lines = []
    for old in stored:
        new = computed.get(_case(old))
        if new is not None and old != new:
            keys = [k for k in old if old[k] != new[k]]
            lines.append(
                f"{old['algo']} {old['pattern']} M={old['M']} seed={old['seed']} "
                f"{old['params']}: {', '.join(f'{k} {old[k]} -> {new[k]}' for k in keys)}"
            )
    return lines


def differences(stored: list[dict], now: list[dict]) -> list[str]:
    """:func:`changed`, and one line per case pinned or computed on one side only (e.g.
    a new built-in algorithm's: pinning those needs no bump)."""
    pinned, computed = {_case(t) for t in stored}, {_case(t) for t in now}
    new = [f"{' '.join(map(str, c))}: not pinned yet (--regenerate)" for c in computed - pinned]
    gone = [f"{' '.join(map(str, c))}: pinned but no longer a case" for c in pinned - computed]
    return changed(stored, now) + sorted(new) + sorted(gone)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--regenerate", action="store_true", help="pin the current results")
    args = parser.parse_args(argv)
    now = compute()
    stored = load() if GOLDEN_FILE.exists() else None
    if args.regenerate:
        if stored and stored["model_version"] == MODEL_VERSION and changed(stored["trials"], now):
            print(
                f"refusing: results differ under the same MODEL_VERSION {MODEL_VERSION}; "
                "bump MODEL_VERSION in shepherding/params.py first",
                file=sys.stderr,
            )
            return 1
        text = json.dumps({"model_version": MODEL_VERSION, "trials": now}, indent=1)
        GOLDEN_FILE.write_text(text + "\n")
        print(f"pinned {len(now)} trials for MODEL_VERSION {MODEL_VERSION} in {GOLDEN_FILE}")
        return 0
    problems = differences(stored["trials"], now) if stored else ["no goldens"]
    for line in problems:
        print(line)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
