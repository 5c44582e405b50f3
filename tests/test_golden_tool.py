"""The goldens' tool (tests/golden.py): a new case, such as a new built-in algorithm's, is
pinned without a MODEL_VERSION bump; a changed result of a pinned case is not."""

from __future__ import annotations

import json

from tests import golden


def test_a_new_case_is_pinned_without_a_bump_a_changed_result_is_not(monkeypatch, tmp_path):
    stored = golden.load()
    now = stored["trials"]  # what compute() gives (tests/test_golden.py checks it)
    monkeypatch.setattr(golden, "compute", lambda: now)
    fake = tmp_path / "golden.json"
    monkeypatch.setattr(golden, "GOLDEN_FILE", fake)
    fake.write_text(json.dumps({**stored, "trials": now[1:]}))  # now[0]: a new case
    assert golden.main([]) == 1  # not pinned yet
    assert golden.main(["--regenerate"]) == 0
    assert golden.load()["trials"] == now and golden.main([]) == 0
    moved = dict(now[0], steps=now[0]["steps"] + 1)  # as if the model had changed it
    fake.write_text(json.dumps({**stored, "trials": [moved, *now[1:]]}))
    assert golden.main(["--regenerate"]) == 1
    assert json.loads(fake.read_text())["trials"][0] == moved  # nothing pinned over it
