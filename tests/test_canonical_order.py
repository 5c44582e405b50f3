"""Issue 11, item 10: the report does not depend on the order of the store's rows.

The bootstrap resamples row indices, so the same trials in another order would give other
intervals (and means summed in another order can differ in the last bit). The report sorts
each cell by seed first; here the rows the store returns are shuffled and the tables must
come out the same to the byte.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pandas as pd
import pytest

from pipeline import store
from pipeline.report import cli
from pipeline.report.build import keys_digest
from pipeline.report.tables import canonical
from tests.test_report import synthetic_row

ALGOS = ("proposed", "fat", "ots")


@pytest.fixture(scope="module")
def varied_store(tmp_path_factory):
    """3 algorithms x 2 placements x 12 seeds with mixed successes and spread-out values."""
    results = tmp_path_factory.mktemp("varied")
    rng = np.random.default_rng(7)
    for algo in ALGOS:
        for pattern in ("top_right", "surrounding"):
            for seed in range(12):
                success = bool(rng.random() < 0.7)
                steps = int(rng.integers(80, 2900)) if success else 3000
                path = float(rng.gamma(2.0, 40.0))
                row = synthetic_row(algo, pattern, 3, seed, success, steps, path)
                store.write_trial(results, row)
    return results


def _tables(results, out, monkeypatch, capsys, permutation_seed=None) -> dict:
    read = store.read_trials

    def shuffled(results_dir):
        trials, damaged = read(results_dir)
        order = np.random.default_rng(permutation_seed).permutation(len(trials))
        return trials.iloc[order].reset_index(drop=True), damaged

    if permutation_seed is not None:
        monkeypatch.setattr(cli.store, "read_trials", shuffled)
    code = cli.main([f"results_dir={results}", f"out_dir={out}"])
    assert code == 0, capsys.readouterr().err
    monkeypatch.setattr(cli.store, "read_trials", read)
    return {name: (out / name).read_bytes() for name in ("summary.csv", "paired.csv")}


def test_shuffled_store_rows_give_the_same_tables_byte_for_byte(
    varied_store, tmp_path, monkeypatch, capsys
):
    reference = _tables(varied_store, tmp_path / "ref", monkeypatch, capsys)
    assert reference["paired.csv"].count(b"\n") == 1 + 2 * 2  # header + 2 baselines x 2
    for permutation_seed in (1, 2):
        out = tmp_path / f"shuffled-{permutation_seed}"
        assert _tables(varied_store, out, monkeypatch, capsys, permutation_seed) == reference


@pytest.mark.parametrize(
    "keys",
    [
        ["b2", "a9", "b1", "zz", "é", "ä", "Z0"],  # one UTF-8 length (2): sorted as bytes
        ["b", "ab", "", "é", "e2", "a\0"],  # lengths differ, or a NUL: as strings
    ],
)
def test_canonical_order_and_key_digest_are_their_plain_definitions(keys):
    rng = np.random.default_rng(3)
    n = 200
    trials = pd.DataFrame(
        {
            "seed": rng.integers(0, 4, n),  # many ties, and keys repeat: the sort must be stable
            "trial_key": pd.array(rng.choice(keys, n), dtype="str"),
            "row": np.arange(n),
        }
    )
    plain = trials.sort_values(["seed", "trial_key"], kind="stable")
    assert canonical(trials).equals(plain)
    for part in (trials, trials.iloc[7:150]):  # an array with an offset too
        joined = "\n".join(sorted(part["trial_key"])).encode()
        assert keys_digest(part["trial_key"]) == hashlib.sha256(joined).hexdigest()
