"""The readings section of the report (issue 17), through the real CLIs on a small real store.

The store: 4 algorithms x 3 placements x M = 1, 10 x 2 seeds under our reading, under
r' = 60, and FAT / FAT-OCC aiming 2 behind with global choice (the proposed rule and
OTS-Stromboem do not read those, so their trials of our reading serve). With
2 seeds a percentile bootstrap interval of a mean is [min, max] of the two values (each
of the 4000 resamples is one of the two values with probability 1/4), so every interval
below is worked out by hand from the stored rows.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pandas as pd
import pytest

from pipeline.report import readings
from pipeline.report.cli import main
from pipeline.report.output import read_manifest
from tests.cli import run_cli, table
from tests.test_report import report_cli

SMALL = ["n_seeds=2", "M=1,10", "world.max_steps=700"]
ALGOS = ("proposed", "fat", "fat_occ", "ots_strombom")
BASELINES = ALGOS[1:]
PATTERNS = ("bottom_left", "top_right", "surrounding")
Z = 1.959963984540054  # the 97.5% normal quantile


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    """(a store of our reading only, the same plus the FAT-offset and r' = 60 readings)."""
    default = tmp_path_factory.mktemp("default-only")
    run_cli(default, "-m", f"algo={','.join(ALGOS)}", *SMALL)
    mixed = tmp_path_factory.mktemp("readings") / "results"
    shutil.copytree(default, mixed)
    run_cli(mixed, "-m", f"algo={','.join(ALGOS)}", "reading=fat_offset,r60", *SMALL)
    return default, mixed


@pytest.fixture(scope="module")
def built(stores, tmp_path_factory):
    _, mixed = stores
    out = tmp_path_factory.mktemp("report")
    proc = report_cli(f"results_dir={mixed}", f"out_dir={out}")
    assert proc.returncode == 0, proc.stderr
    return out, pd.read_csv(out / "readings.csv"), table(mixed), proc


def rows(csv, reading, claim, quantity, **where):
    found = csv[(csv["reading"] == reading) & (csv["claim"] == claim)]
    found = found[found["quantity"] == quantity]
    for key, value in where.items():
        found = found[found[key] == value]
    return found


def one(csv, *args, **where) -> pd.Series:
    found = rows(csv, *args, **where)
    assert len(found) == 1, found
    return found.iloc[0]


def ours(trials, algo, pattern, M) -> pd.DataFrame:
    """Our reading's trials of one cell, by their stored fields, in seed order."""
    keep = (trials["algo"] == algo) & (trials["pattern"] == pattern) & (trials["M"] == M)
    keep &= (trials["r_shepherd"] == 100) & (trials["target_offset"] == 0)
    return trials[keep].sort_values("seed")


def capped(cell) -> np.ndarray:
    return np.where(cell["success"], cell["steps"], cell["max_steps"]).astype(float)


def wilson(k, n):
    p = k / n
    centre, half = p + Z**2 / (2 * n), Z * math.sqrt(p * (1 - p) / n + Z**2 / (4 * n**2))
    return (centre - half) / (1 + Z**2 / n), (centre + half) / (1 + Z**2 / n)


def test_files_are_written_linked_and_listed(built):
    out, _, _, proc = built
    for name in ("readings.csv", "readings.md", "readings.png"):
        assert (out / name).stat().st_size > 0, name
        assert name in read_manifest(out)["files"], name
    assert "`readings.png`: the readings study" in (out / "summary.md").read_text()
    page = (out / "index.html").read_text()
    assert '<img src="readings.png"' in page and 'href="readings.md"' in page
    assert "readings study in" in proc.stderr


def test_claim1_worst_cell_with_its_wilson_bound(built):
    _, csv, trials, _ = built
    cells = {(p, M): ours(trials, "proposed", p, M) for p in PATTERNS for M in (1, 10)}
    rates = {key: c["success"].mean() for key, c in cells.items()}
    worst = min(rates.values())
    row = one(csv, "paper", 1, "success_worst")
    assert row.value == worst and rates[(row.pattern, row.M)] == worst
    k = int(cells[(row.pattern, row.M)]["success"].sum())
    assert (row.lo, row.hi) == pytest.approx(wilson(k, 2)) and row.n == 2
    # M = 3, 5 are not stored: a claim that the cells present do not refute is incomplete
    assert row.verdict == ("incomplete" if worst >= 0.95 else "does not hold")


def test_claim2_shares_and_smallest_gap_from_paired_seeds(built):
    _, csv, trials, _ = built
    quicker, gaps = 0, {}
    for b in BASELINES:
        for p in PATTERNS:
            for M in (1, 10):
                prop, base = ours(trials, "proposed", p, M), ours(trials, b, p, M)
                assert list(prop["seed"]) == list(base["seed"]) == [0, 1]
                diff = capped(base) - capped(prop)  # baseline minus proposed, seed by seed
                quicker += diff.min() > 0  # the interval [min, max] lies above 0
                gaps[(b, p, M)] = (diff.mean(), diff.min(), diff.max())
    share = one(csv, "paper", 2, "time_share_quicker")
    assert share.n == 18 and share.value == pytest.approx(quicker / 18)
    gap = one(csv, "paper", 2, "time_gap_smallest")
    assert min(lo for _, lo, _ in gaps.values()) == gap.lo
    assert (gap.value, gap.lo, gap.hi) == pytest.approx(gaps[(gap.baseline, gap.pattern, gap.M)])
    assert gap.n == 2


def test_claim3_time_and_path_at_m1_and_m10(built):
    _, csv, trials, _ = built
    for p in PATTERNS:
        for M in (1, 10):
            cell = ours(trials, "proposed", p, M)
            time = one(csv, "paper", 3, "time", algo="proposed", pattern=p, M=M)
            t = capped(cell)
            assert (time.value, time.lo, time.hi) == pytest.approx((t.mean(), t.min(), t.max()))
            won = cell.loc[cell["success"], "path_length"]
            path = one(csv, "paper", 3, "path", algo="proposed", pattern=p, M=M)
            assert path.n == len(won)
            if len(won):
                assert path.value == pytest.approx(won.mean())
            else:
                assert math.isnan(path.value)


def test_membership_reuses_proposed_trials_in_the_fat_reading(built):
    out, csv, trials, _ = built
    paper = rows(csv, "paper", 3, "time", algo="proposed")
    fat_reading = rows(csv, "fat_offset", 3, "time", algo="proposed")
    numbers = ["value", "lo", "hi"]
    assert len(paper) == 6
    assert np.array_equal(
        paper[numbers].to_numpy(), fat_reading[numbers].to_numpy(), equal_nan=True
    )
    aimed = trials[(trials["algo"] == "fat") & (trials["target_offset"] == 2)]
    cell = aimed[(aimed["pattern"] == "top_right") & (aimed["M"] == 1)]
    fat = one(csv, "fat_offset", 3, "time", algo="fat", pattern="top_right", M=1)
    assert fat.value == pytest.approx(capped(cell).mean())
    # 12 proposed + 12 ots_strombom of our reading, 24 aimed FAT / FAT-OCC trials
    assert "| fat_offset | 48 | 24 | 2–2 |" in (out / "readings.md").read_text()


def test_missing_cells_are_named(built):
    out, csv, _, _ = built
    gone = rows(csv, "r60", 2, "missing")  # every algorithm's M = 3, 5 cells
    assert len(gone) == 4 * 3 * 2 and set(gone["M"]) == {3, 5} and set(gone["algo"]) == set(ALGOS)
    assert rows(csv, "r60", 1, "missing", M=3)["pattern"].tolist() == list(PATTERNS)
    assert set(rows(csv, "r60", 2, "time_share_quicker")["verdict"]) <= {
        "incomplete",
        "does not hold",
    }
    text = (out / "readings.md").read_text()
    assert "fat top_right M=3, 5" in text.split("- r60 (24 cells)")[1].splitlines()[0]
    assert "- sequential: every cell (48): no trial stored" in text
    assert "- rings: every cell (48): no trial stored" not in text  # surrounding
    assert "proposed ring_top_right M=1, 3, 5, 10" in text.split("- rings")[1]


def test_default_only_store_has_no_section_and_the_same_bytes(stores, tmp_path, monkeypatch):
    default, _ = stores
    built = {}
    for name, section in (("with", readings.section), ("without", lambda *args: [])):
        monkeypatch.setattr(readings, "section", section)
        out = tmp_path / name
        assert main([f"results_dir={default}", f"out_dir={out}"]) == 0
        built[name] = read_manifest(out)["files"]
    assert built["with"] == built["without"]
    assert not any(name.startswith("readings") for name in built["with"])
    assert "readings" not in (tmp_path / "with" / "index.html").read_text()
