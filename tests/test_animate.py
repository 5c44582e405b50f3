"""Animations and drawings of one trial: what is drawn is what the model did, and
``python -m pipeline.animate`` as a user meets it (real store, real CLI)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from pipeline import store
from pipeline.animate import animate, frame_times
from shepherding import ALGORITHMS, Params, plot_trial, simulate, step
from shepherding.drawing import TrialScene, noise_at, targets_at
from shepherding.faults import fault_masks
from shepherding.operators import phi
from shepherding.shepherds import shepherd_moves
from tests.cli import run_cli
from tests.test_report import synthetic_row


def axes():
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def test_frame_times_fit_the_target_length_and_end_on_the_last_step():
    long = frame_times(3000, fps=20, seconds=10)
    assert long[:3] == [0, 15, 30] and long[-1] == 3000 and len(long) == 201
    assert frame_times(200, fps=20, seconds=10) == list(range(201))
    assert frame_times(100, fps=20, every=7)[-2:] == [98, 100]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("sigma", [0.0, 2.0])
def test_drawn_targets_are_the_ones_the_shepherds_chase(algorithm, sigma):
    """With only d1, a shepherd's move is phi(xi_k - q_k) (v_k1): so the drawn target
    must be the chased one, in each shepherd's own (noisy) view."""
    params = Params(noise_sigma=sigma, max_steps=40)
    res = simulate(algorithm, 4, "surrounding", 2, params, record=True)
    traj, t = res.trajectory, 30
    noise = noise_at(traj, [t]).get(t)
    sheep, shepherds = traj.sheep[t], traj.shepherds[t]
    targets, has = targets_at(algorithm, sheep, shepherds, params, noise)
    only_chase = params.replace(d2=0.0, d3=0.0, d4=0.0, d1=1.0)
    moves = shepherd_moves(algorithm, sheep, shepherds, only_chase, noise=noise)
    own = shepherds if noise is None else shepherds + noise[np.arange(4), len(sheep) + np.arange(4)]
    expected = np.where(has[:, None], phi(targets - own), 0.0)
    np.testing.assert_allclose(moves, expected, rtol=0, atol=1e-12)


def test_noise_drawn_again_from_the_seed_reproduces_the_recorded_step():
    params = Params(noise_sigma=1.5, fault_count=1, fault_step=3, max_steps=12)
    res = simulate("proposed", 3, "bottom_left", 5, params, record=True, backend="reference")
    traj = res.trajectory
    noise = noise_at(traj, range(12))
    moves = np.zeros_like(traj.sheep[0])
    failed = np.array(res.failed)
    for t in range(11):
        present, moving = fault_masks(3, failed, t, params)
        sheep, shepherds, moves, _ = step(
            "proposed", traj.sheep[t], traj.shepherds[t], moves, params, present, moving, noise[t]
        )
        np.testing.assert_array_equal(sheep, traj.sheep[t + 1])
        np.testing.assert_array_equal(shepherds, traj.shepherds[t + 1])


@pytest.mark.parametrize("mode", ["freeze", "remove"])
def test_failed_shepherds_and_noisy_views_are_drawn_as_such(mode):
    params = Params(fault_count=2, fault_step=5, fault_mode=mode, noise_sigma=1.0, max_steps=20)
    res = simulate("proposed", 5, "surrounding", 1, params, record=True)
    scene = TrialScene(res, axes())
    scene.show(3)  # before the failure: all five work
    assert len(scene.working.get_offsets()) == 5 and len(scene.targets.get_offsets()) == 5
    scene.show(10)
    assert len(scene.working.get_offsets()) == 3 and len(scene.targets.get_offsets()) == 3
    frozen, removed = len(scene.frozen.get_offsets()), len(scene.removed.get_offsets())
    assert (frozen, removed) == ((2, 0) if mode == "freeze" else (0, 2))
    assert scene.highlight not in res.failed
    seen = scene.seen.get_offsets()
    assert len(seen) == params.N and not np.allclose(seen, res.trajectory.sheep[10])
    assert "2 of 5 fail at step 5 (" in scene.title() and "sensing noise sigma=1" in scene.title()


def test_trajectory_knows_its_trial_and_results_print_in_one_line():
    res = simulate("fat", 3, "top_right", 4, Params(max_steps=50), record=True)
    traj = res.trajectory
    assert (traj.algorithm, traj.pattern, traj.M, traj.seed) == ("fat", "top_right", 3, 4)
    assert traj.params.max_steps == 50 and traj.goal == (50.0, 50.0)
    text = repr(res)
    assert "\n" not in text and len(text) < 200 and "50 steps of 50 sheep, 3 shepherds" in text
    assert repr(simulate("fat", 3, "top_right", 4, Params(max_steps=50))).startswith(
        "SimulationResult(failure at step 50"
    )


def test_plot_trial_draws_on_the_given_axes_and_says_the_outcome():
    res = simulate("proposed", 5, "bottom_left", 3, record=True)
    ax = axes()
    assert plot_trial(res, ax) is ax
    assert len(ax.collections) >= 2  # sheep paths and shepherd paths
    assert any(t.get_text() == f"solved in {res.steps} steps" for t in ax.texts)
    with pytest.raises(ValueError, match="record=True"):
        plot_trial(simulate("proposed", 5, "bottom_left", 3, Params(max_steps=5)), ax)


def test_animate_from_python_writes_a_gif_of_the_trial(tmp_path):
    res = simulate("proposed", 3, "bottom_left", 0, Params(max_steps=60), record=True)
    path = animate(res, tmp_path / "t.gif", fps=10, seconds=2)
    gif = Image.open(path)
    assert gif.n_frames == len(frame_times(60, 10, None, 2)) == 21
    first, last = np.asarray(gif.convert("RGB")), None
    gif.seek(gif.n_frames - 1)
    last = np.asarray(gif.convert("RGB"))
    assert first.shape == (480, 480, 3) and not np.array_equal(first, last)
    assert (first == 255).all(axis=-1).mean() > 0.5  # white background, not a palette tint
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left


def animate_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pipeline.animate", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


@pytest.fixture(scope="module")
def real_store(tmp_path_factory) -> Path:
    results = tmp_path_factory.mktemp("animate") / "results"
    run_cli(
        results, "algo=proposed", "M=2", "pattern=bottom_left", "n_seeds=1", "world.max_steps=80"
    )
    return results


def test_cli_checks_the_stored_trial_and_writes_the_gif(real_store, tmp_path):
    out = tmp_path / "clip.gif"
    args = ["algo=proposed", "M=2", "pattern=bottom_left", "seed=0", f"results_dir={real_store}"]
    proc = animate_cli(*args, f"out={out}", "check=true", "fps=10", "every=8")
    assert proc.returncode == 0, proc.stderr
    stored = store.read_trials(real_store)[0].iloc[0]
    assert f"{stored['steps']} steps (matches the store)" in proc.stderr
    assert Image.open(out).n_frames == len(frame_times(int(stored["steps"]), 10, every=8))
    assert out.stat().st_size < 5e6
    default = animate_cli(*args, "every=40", cwd=tmp_path)  # default name, working folder
    assert default.returncode == 0, default.stderr
    assert (tmp_path / "proposed-M2-bottom_left-seed0.gif").is_file()


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["algo=nope"], 2, "algo='nope' is not known: use one of proposed"),
        (["seed=-1"], 2, "seed='-1' is not allowed"),
        (["format=mp4"], 2, "format='mp4' is not known: use one of gif"),
        (["out=/no/such/folder/x.gif"], 2, "the folder /no/such/folder does not exist"),
        (["out=x.png"], 2, "must end in .gif"),
        (["d4=much"], 2, "d4='much' is not allowed: must be a number"),
        (["speed=3"], 2, "'speed' is not a setting"),
        (
            ["seed=7", "check=true"],
            1,
            "no stored trial algo=proposed M=2 pattern=bottom_left seed=7",
        ),
    ],
)
def test_cli_bad_input_is_one_line(real_store, tmp_path, args, code, message):
    base = {"algo": "proposed", "M": "2", "pattern": "bottom_left", "seed": "0"}
    given = dict(a.split("=", 1) for a in args)
    argv = [f"{k}={v}" for k, v in (base | given).items()]
    proc = animate_cli(*argv, f"results_dir={real_store}", cwd=tmp_path)
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert not list(tmp_path.glob("*.gif"))


def test_cli_refuses_a_trial_that_does_not_reproduce(tmp_path):
    results = tmp_path / "results"
    store.write_trial(results, synthetic_row("fat", "top_right", 3, 0, True, 7, 1.0))
    proc = animate_cli(
        "algo=fat", "M=3", "pattern=top_right", "seed=0", f"results_dir={results}", cwd=tmp_path
    )
    assert proc.returncode == 1
    assert "but the store says success=True steps=7: not drawn" in proc.stderr
    assert not list(tmp_path.glob("*.gif"))
