"""The kernel's buffers kept from trial to trial (shepherding.kernel_work): each trial
starts from a fresh allocation's bytes, whatever ran before it in the thread."""

from __future__ import annotations

import threading
from typing import NamedTuple

import numba
import numpy as np

from shepherding import Params, kernel_work, simulate
from shepherding.kernel import trial_work
from shepherding.kernel_work import LINE, fresh_work


class Pair(NamedTuple):
    first: np.ndarray
    second: tuple


def made(N, M):
    """A deterministic stand-in for trial_work: nested, a named tuple, three dtypes."""
    return (
        Pair(np.arange(N, dtype=np.float64), (np.full((M, 3), 7, np.int64), np.ones(N, bool))),
        np.empty((0, 0, 2)),
        np.linspace(0, 1, N * M).reshape(N, M),
    )


def leaves(work):
    if isinstance(work, tuple):
        for part in work:
            yield from leaves(part)
    else:
        yield work


def test_every_call_restores_what_the_buffers_were_made_with():
    work = fresh_work(made, 5, 3)
    assert isinstance(work[0], Pair) and type(work[0].second) is tuple
    for array in leaves(work):
        array[...] = 99  # a trial's scribbles
    again = fresh_work(made, 5, 3)
    kept, expected = list(leaves(again)), list(leaves(made(5, 3)))
    assert all(a is b for a, b in zip(kept, leaves(work), strict=True))  # the same buffers, reused
    for array, fresh in zip(kept, expected, strict=True):
        assert array.dtype == fresh.dtype and array.shape == fresh.shape
        assert array.flags.c_contiguous and array.flags.writeable
        assert array.ctypes.data % LINE == 0
        np.testing.assert_array_equal(array, fresh)


def test_each_thread_and_each_size_has_its_own_buffers(monkeypatch):
    mine = fresh_work(made, 4, 2)
    theirs = []
    thread = threading.Thread(target=lambda: theirs.append(fresh_work(made, 4, 2)))
    thread.start()
    thread.join()
    assert mine[2] is not theirs[0][2]
    assert fresh_work(made, 4, 3)[2].shape == (4, 3)
    monkeypatch.setattr(kernel_work, "KEPT_BYTES", 2**12)  # room for a few small blocks
    for n in range(12):  # more sizes than the thread keeps: all still fresh
        np.testing.assert_array_equal(fresh_work(made, 6 + n, 1)[2], made(6 + n, 1)[2])
    large = fresh_work(made, 400, 2)  # too large to keep: fresh buffers every time
    assert large[2] is not fresh_work(made, 400, 2)[2]
    np.testing.assert_array_equal(large[2], made(400, 2)[2])


def test_the_kernel_sees_the_types_it_was_compiled_for():
    assert numba.typeof(fresh_work(trial_work, 50, 10)) == numba.typeof(trial_work(50, 10))


def trial(algo, M, N, seed):
    result = simulate(algo, M, "surrounding", seed, Params(N=N, max_steps=400))
    return result.steps, result.path_length.hex()


def test_a_trial_is_the_same_whatever_ran_before_it_in_its_thread():
    first = trial("fat_occ", 5, 60, 3)  # FAT-OCC fills its bearing bins' rows
    trial("proposed", 5, 60, 8)
    trial("fat_occ", 5, 60, 11)
    assert trial("fat_occ", 5, 60, 3) == first
    beside = []
    threads = [
        threading.Thread(target=lambda s=s: beside.append((s, trial("fat_occ", 5, 60, s))))
        for s in (3, 11)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert dict(beside)[3] == first
