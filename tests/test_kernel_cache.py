"""numba's cache of the kernel follows every file the kernel compiles from
(shepherding.kernel_cache): an edit to kernel_grid.py alone must not leave kernel.py's
compiled code running the old grid."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numba

from shepherding import kernel, kernel_bearing, kernel_cache, kernel_grid

PACKAGE = Path(kernel_cache.__file__).parent

# One sheep_moves call on the grid path (N >= GRID_MIN_N), printed to the last bit.
PROBE = """
import numpy as np
from shepherding import Params
from shepherding.kernel import pack_model, sheep_moves, sheep_work
N, M = 160, 2
rng = np.random.default_rng(0)
sheep, shepherds = rng.uniform(0, 60, (N, 2)), rng.uniform(0, 60, (M, 2))
move = np.empty((N, 2))
work = sheep_work(N, M)
present, model = np.ones(M, np.bool_), pack_model(Params(N=N))
sheep_moves(sheep, shepherds, present, np.zeros((N, 2)), model, move, work)
print(move.sum().hex())
"""
# An edit inside neighbour_sums (kernel_grid.py) that changes every separation term.
GRID_LINE = "sep[i, 0], sep[i, 1], coh[i, 0], coh[i, 1] = acc[a], acc[a + 1]"
GRID_EDIT = "sep[i, 0], sep[i, 1], coh[i, 0], coh[i, 1] = 1.5 * acc[a], acc[a + 1]"


def _imported_modules(name: str, found: set[str]) -> set[str]:
    """Our modules that shepherding/<name>.py imports, directly or not (and itself)."""
    found.add(name)
    for node in ast.walk(ast.parse((PACKAGE / f"{name}.py").read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("shepherding"):
            module = node.module.partition(".")[2]
            names = [module] if module else [alias.name for alias in node.names]
        elif isinstance(node, ast.Import):
            ours = [a.name for a in node.names if a.name.startswith("shepherding.")]
            names = [name.partition(".")[2] for name in ours]
        for module in names:
            if module not in found:
                _imported_modules(module, found)
    return found


def test_the_stamped_sources_are_the_kernel_and_every_module_of_ours_it_imports():
    assert _imported_modules("kernel", set()) == set(kernel_cache.KERNEL_MODULES)


def test_every_cached_kernel_function_is_stamped_with_all_the_kernels_sources():
    dispatchers = [
        value
        for module in (kernel, kernel_grid)
        for value in vars(module).values()
        if isinstance(value, numba.core.registry.CPUDispatcher) and value._cache is not None
    ]
    assert len(dispatchers) > 30
    for dispatcher in dispatchers:
        locator = dispatcher._cache._impl.locator
        assert getattr(locator, "stamps_kernel", False), dispatcher.__name__
        stamp = kernel_cache.source_stamp(Path(dispatcher.py_func.__code__.co_filename))
        assert locator.get_source_stamp() == stamp


def test_every_kernel_function_is_compiled_by_kernel_jit_without_reference_counting():
    options = [
        (value.__name__, value.targetoptions)
        for module in (kernel, kernel_grid, kernel_bearing)
        for value in vars(module).values()
        if isinstance(value, numba.core.registry.CPUDispatcher)
        and value.py_func.__module__ == module.__name__
    ]
    assert len(options) > 40
    for name, targetoptions in options:
        assert targetoptions.get("_nrt") is False, name
        assert targetoptions.get("error_model") == "numpy", name


def test_a_change_to_any_kernel_source_changes_the_stamp(tmp_path, monkeypatch):
    copies = []
    for path in kernel_cache.KERNEL_SOURCES:
        copies.append(tmp_path / path.name)
        shutil.copy(path, copies[-1])
    monkeypatch.setattr(kernel_cache, "KERNEL_SOURCES", tuple(copies))
    before = kernel_cache.source_stamp(copies[0])
    for copy in copies:
        text = copy.read_bytes()
        copy.write_bytes(text + b"\n")
        assert kernel_cache.source_stamp(copies[0]) != before, copy.name
        copy.write_bytes(text)
        assert kernel_cache.source_stamp(copies[0]) == before


def test_an_edit_to_the_grid_alone_recompiles_the_kernel_that_calls_it(tmp_path):
    """The bug this guards against: numba checked kernel.py's own hash only, so the
    cached sheep_moves kept running the grid code it was compiled with."""
    shutil.copytree(PACKAGE, tmp_path / "shepherding", ignore=shutil.ignore_patterns("__pycache__"))
    grid = tmp_path / "shepherding" / "kernel_grid.py"
    original = grid.read_text()
    assert original.count(GRID_LINE) == 1
    env = dict(os.environ, PYTHONPATH=str(tmp_path), NUMBA_CACHE_DIR=str(tmp_path / "cache"))

    def probe() -> str:
        done = subprocess.run(
            [sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.strip()

    first = probe()
    grid.write_text(original.replace(GRID_LINE, GRID_EDIT))
    edited = probe()
    grid.write_text(original)
    assert edited != first
    assert probe() == first
