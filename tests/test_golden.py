"""Code that changes results cannot silently reuse old trials: see tests/golden.py."""

from __future__ import annotations

from shepherding import MODEL_VERSION
from tests import golden

REGENERATE = "python -m tests.golden --regenerate"


def test_goldens_are_for_the_current_model_version():
    pinned = golden.load()["model_version"]
    assert pinned == MODEL_VERSION, (
        f"MODEL_VERSION is {MODEL_VERSION} but the goldens are for {pinned}: run {REGENERATE}"
    )


def test_every_pinned_trial_gives_its_result_to_the_last_bit():
    stored = golden.load()
    assert len(stored["trials"]) >= 30
    assert {t["algo"] for t in stored["trials"]} >= set(golden.ALGORITHMS)
    changed = golden.differences(stored["trials"], golden.compute())
    assert changed == [], (
        "results changed: bump MODEL_VERSION in shepherding/params.py (stored trials of "
        f"the old model must not be reused), then run {REGENERATE}\n" + "\n".join(changed)
    )


def test_regenerating_without_a_bump_is_refused(monkeypatch, tmp_path):
    stored = golden.load()
    stored["trials"][0]["steps"] += 1  # as if the model had changed that trial
    fake = tmp_path / "golden.json"
    fake.write_text(golden.json.dumps(stored))
    monkeypatch.setattr(golden, "GOLDEN_FILE", fake)
    assert golden.main(["--regenerate"]) == 1
    assert golden.main([]) == 1
