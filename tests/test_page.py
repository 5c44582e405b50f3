"""The report page, index.html, from a real store through the real CLIs, opened in
headless Chromium from disk as a reader would."""

from __future__ import annotations

import io
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from pipeline import store
from pipeline.report.gallery import FOLDER
from tests.browser import load
from tests.cli import run_cli, run_report


class Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.images, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        for key in ("src", "href"):
            if key in attrs:
                self.links.append(attrs[key])
        if tag == "img":
            self.images.append(attrs["src"])

    def handle_data(self, data):
        self.text.append(data)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """Two algorithms at M = 5 on one placement, short enough that some trials fail:
    proposed solves seeds 0 and 1 (206, 222 steps) and not 2; FAT solves none."""
    root = tmp_path_factory.mktemp("page")
    results, out = root / "results", root / "out"
    run_cli(
        results, "-m", "algo=proposed,fat", "M=5", "pattern=bottom_left", "n_seeds=3",
        "world.max_steps=240",
    )  # fmt: skip
    return results, out, run_report(results, out)


def parsed(out: Path) -> Links:
    links = Links()
    links.feed((out / "index.html").read_text(encoding="utf-8"))
    return links


def test_page_opens_in_chromium_with_no_failed_load_or_console_error(built):
    _, out, _ = built
    page = load(out / "index.html")
    assert page.problems == []
    requested = {urlparse(u).path for u in page.requests}
    for src in parsed(out).images:  # every picture was fetched, not merely listed
        assert str((out / src).resolve()) in requested, src
    shot = np.asarray(Image.open(io.BytesIO(page.screenshot)).convert("RGB"))
    assert shot.shape[1] == 1300 and shot.shape[0] > 1000  # the viewport
    assert (shot < 128).all(axis=-1).mean() > 0.005  # text and pictures, not a blank page
    assert len(np.unique(shot.reshape(-1, 3), axis=0)) > 50


def test_a_broken_page_is_caught(tmp_path):
    """The check above can fail: a missing picture and a console error are reported."""
    (tmp_path / "index.html").write_text(
        '<!DOCTYPE html><p>x</p><img src="gone.gif"><script>console.error("boom")</script>'
    )
    problems = load(tmp_path / "index.html", 400, 300).problems
    assert any("ERR_FILE_NOT_FOUND" in p for p in problems)
    assert any("console.error: boom" in p for p in problems)


def test_every_link_is_relative_and_exists(built):
    _, out, _ = built
    links = parsed(out).links
    assert links
    for link in links:
        if link.startswith("#"):
            continue
        parts = urlparse(link)
        assert not parts.scheme and not parts.netloc and not link.startswith("/"), link
        assert (out / parts.path).is_file(), link


def test_page_shows_every_figure_and_each_algorithms_trials(built):
    results, out, _ = built
    images = parsed(out).images
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert pngs and sorted(i for i in images if i.endswith(".png")) == pngs
    gifs = sorted(f"{FOLDER}/{p.name}" for p in (out / FOLDER).glob("*.gif"))
    assert sorted(i for i in images if i.endswith(".gif")) == gifs
    trials, _ = store.read_trials(results)
    assert trials["success"].any() and not trials["success"].all()  # both kinds are shown
    text = " ".join("".join(parsed(out).text).split())
    for algo, rows in trials.groupby("algo"):
        won = rows[rows["success"]].sort_values(["steps", "seed"])
        lost = rows[~rows["success"]].sort_values("seed")
        expected = len(won.drop_duplicates("seed").head(3)) + (len(lost) > 0)
        shown = [g for g in gifs if any(k in g for k in rows["trial_key"])]
        assert len(shown) == min(expected, len(won) + (len(lost) > 0)), algo
        if len(won):
            best = won.iloc[0]
            assert f"quickest: seed {best['seed']}, solved in {best['steps']} steps" in text
            assert f"algo={algo} M=5 pattern=bottom_left seed={best['seed']}" in text
        if len(lost):
            assert f"failure: seed {lost.iloc[0]['seed']}, unsolved at 240 steps" in text


def test_summary_tables_on_the_page_hold_every_cell(built):
    _, out, _ = built
    summary = pd.read_csv(out / "summary.csv")
    html = (out / "index.html").read_text(encoding="utf-8")
    body = html.split('id="summary"')[1].split('id="paired"')[0]
    assert body.count("<tr>") - body.count("<thead>") == len(summary)
    same = " ".join(body.split())
    assert "Same in every row: pattern = bottom_left, M = 5, model_version = 1, alpha = 1" in same
    assert "n_trials = 3." in same


def test_rebuild_draws_no_animation_again(built):
    results, out, first = built
    gifs = {p: p.stat().st_mtime_ns for p in (out / FOLDER).glob("*.gif")}
    again = run_report(results, out)
    assert f"animations: {len(gifs)} shown, 0 drawn, {len(gifs)} from the cache" in again.stderr
    assert f"{len(gifs)} drawn, 0 from the cache" in first.stderr
    assert {p: p.stat().st_mtime_ns for p in (out / FOLDER).glob("*.gif")} == gifs
