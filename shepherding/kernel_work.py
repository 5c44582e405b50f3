"""A trial's kernel buffers, kept from trial to trial instead of allocated for each.

Allocating the 35 arrays of :func:`shepherding.kernel.trial_work` took 67 us a trial
in a scratch timing (128 us just after a trial had run, with the caches cold): about a
fifth of a sweep worker's time outside the kernel. Here they are made once, laid out in
one block, and before every trial the block is restored to the bytes they were made
with (one copy: 7 us at N = 50, M = 10), so a trial starts from exactly what a fresh
allocation gives it (``benchmarks/sweep.py --inside 25``: 327-432 us a trial outside
the kernel, against 400 and 518 before; issue 16, session 16). Each thread keeps its
own blocks (a cluster's worker may run trials in threads), one per (N, M), up to
KEPT_BYTES in all; a trial whose buffers would not fit gets fresh ones.
"""

from __future__ import annotations

import threading

import numpy as np

KEPT_BYTES = 64 * 2**20  # a thread's kept blocks and their copies, in all (N = 2,000: 3.4 MB)
LINE = 64  # every array starts on a cache line, as kernel_grid's aligned rows must

_threads = threading.local()


def fresh_work(make, N: int, M: int):
    """``make(N, M)``'s buffers (a nested tuple of arrays, named tuples kept), their
    contents those ``make`` gave, in this thread's kept block for (make, N, M). Each
    array keeps its shape and dtype and is C-contiguous, so the kernel's compiled
    signature is the same. The buffers are the thread's until its next call."""
    blocks = _threads.__dict__.setdefault("blocks", {})
    key = (make, N, M)
    if key not in blocks:
        work = make(N, M)
        size = 2 * sum(array.nbytes + LINE for array in _leaves(work))
        if size > KEPT_BYTES:
            return work
        if size + sum(kept[1].nbytes * 2 for kept in blocks.values()) > KEPT_BYTES:
            blocks.clear()
        blocks[key] = _laid_out(work)
    work, block, made = blocks[key]
    np.copyto(block, made)
    return work


def _laid_out(work) -> tuple:
    """(work's arrays as views into one block of bytes, the block, a copy of it)."""
    arrays = list(_leaves(work))
    starts, size = [], 0
    for array in arrays:
        starts.append(size)
        size += -(-array.nbytes // LINE) * LINE
    raw = np.empty(size + LINE, np.uint8)
    skip = -raw.ctypes.data % LINE
    block = raw[skip : skip + size]
    views = []
    for array, start in zip(arrays, starts, strict=True):
        view = block[start : start + array.nbytes].view(array.dtype).reshape(array.shape)
        view[...] = array
        views.append(view)
    return _rebuilt(work, iter(views)), block, block.copy()


def _leaves(work):
    if isinstance(work, tuple):
        for part in work:
            yield from _leaves(part)
    else:
        yield work


def _rebuilt(work, views):
    """``work``'s structure with its arrays taken in order from ``views``."""
    if not isinstance(work, tuple):
        return next(views)
    parts = [_rebuilt(part, views) for part in work]
    return type(work)(*parts) if hasattr(work, "_fields") else tuple(parts)
