"""The bootstrap's resampled means, computed without building the n_boot x n resample.

``resampled_means(values, rng, n_boot)`` returns, to the bit, what
``values[rng.integers(0, n, size=(n_boot, n))].mean(axis=1)`` returns, and leaves ``rng``
in the same state, about 15x quicker and in O(n) memory: a numba loop draws the same
integers (numpy's PCG64 generator and its Lemire bounded integers, replicated below) and
adds each resample's values in numpy's order. numpy sums ``values[rows]`` [n_boot, n, k]
over axis 1 one row after another when k >= 2, and pairwise when k = 1; for k = 1 the
loop is used only when the values are whole numbers whose sums are exact (any order then
gives the same sum), which is what the report's censored times are. Anything else (another
bit generator, k > 2, n >= 2^32) takes numpy's own path. ``tests/test_stats.py`` checks
the equality against that expression over many sizes, generators and values.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

MULT_HI, MULT_LO = np.uint64(2549297995355413924), np.uint64(4865540595714422341)
LOW32 = np.uint64(0xFFFFFFFF)
ONE, ZERO = np.uint64(1), np.uint64(0)
EXACT = 2.0**53  # below this, sums of whole numbers in float64 are exact in any order


def resampled_means(values: np.ndarray, rng: np.random.Generator, n_boot: int) -> np.ndarray:
    """[n_boot, k] means of ``n_boot`` resamples (with replacement) of the n rows of
    ``values`` [n, k], n >= 2: ``values[rng.integers(0, n, (n_boot, n))].mean(axis=1)``."""
    n, k = values.shape
    fast = type(rng.bit_generator) is np.random.PCG64 and n < 2**32 and k in (1, 2)
    if fast and k == 1:
        fast = bool(np.all(np.floor(values) == values) and np.abs(values).max() * n < EXACT)
    if not fast:
        return values[rng.integers(0, n, size=(n_boot, n))].mean(axis=1)
    state = _state(rng)
    means = np.empty((n_boot, k))
    if k == 1:
        _means_1(np.ascontiguousarray(values[:, 0]), state, means[:, 0])
    else:
        columns = (np.ascontiguousarray(values[:, q]) for q in range(2))
        _means_2(*columns, state, means)
    _set_state(rng, state)
    return means


def _state(rng: np.random.Generator) -> np.ndarray:
    """PCG64's state as uint64 [state high, state low, increment high, increment low,
    has_uint32 << 32 | the buffered upper half]."""
    s = rng.bit_generator.state
    state, inc = s["state"]["state"], s["state"]["inc"]
    buffered = (s["has_uint32"] << 32) | s["uinteger"]
    words = [state >> 64, state & (2**64 - 1), inc >> 64, inc & (2**64 - 1), buffered]
    return np.array(words, dtype=np.uint64)


def _set_state(rng: np.random.Generator, state: np.ndarray) -> None:
    s = rng.bit_generator.state
    hi, lo, _, _, buffered = (int(x) for x in state)
    s["state"]["state"] = (hi << 64) | lo
    s["has_uint32"], s["uinteger"] = buffered >> 32, buffered & 0xFFFFFFFF
    rng.bit_generator.state = s


@intrinsic
def _mulhi(typingctx, a, b):
    """The upper 64 bits of the 128-bit product of two uint64."""
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        wide = ir.IntType(128)
        product = builder.mul(builder.zext(args[0], wide), builder.zext(args[1], wide))
        return builder.trunc(builder.lshr(product, ir.Constant(wide, 64)), ir.IntType(64))

    return sig, codegen


@njit(cache=True, inline="always")
def _next_word(hi, lo, inc_hi, inc_lo, has, buffered):
    """numpy's PCG64 ``next_uint32``: the buffered upper half of the last 64-bit output
    if there is one, else a new output (state = state * MULT + inc mod 2^128, then
    XSL-RR: (high ^ low) rotated right by high >> 58) whose lower half is returned."""
    if has:
        return hi, lo, ZERO, buffered, buffered
    low = lo * MULT_LO
    high = _mulhi(lo, MULT_LO) + hi * MULT_LO + lo * MULT_HI
    lo = low + inc_lo
    hi = high + inc_hi + (ONE if lo < low else ZERO)
    x, r = hi ^ lo, hi >> np.uint64(58)
    out = (x >> r) | (x << ((np.uint64(64) - r) & np.uint64(63)))
    return hi, lo, ONE, out >> np.uint64(32), out & LOW32


@njit(cache=True, inline="always")
def _draw(hi, lo, inc_hi, inc_lo, has, buffered, span, threshold):
    """numpy's ``buffered_bounded_lemire_uint32`` for [0, span): (word x span) >> 32,
    drawing again while its lower 32 bits are below (2^32 - span) mod span."""
    while True:
        hi, lo, has, buffered, word = _next_word(hi, lo, inc_hi, inc_lo, has, buffered)
        m = word * span
        if (m & LOW32) >= threshold:
            return hi, lo, has, buffered, m >> np.uint64(32)


@njit(cache=True, nogil=True)
def _means_2(a, b, state, means):
    """Row by row sums of two columns, as numpy's mean over axis 1 adds them."""
    n, n_boot = a.shape[0], means.shape[0]
    hi, lo, inc_hi, inc_lo = state[0], state[1], state[2], state[3]
    has, buffered = state[4] >> np.uint64(32), state[4] & LOW32
    span = np.uint64(n)
    threshold = (LOW32 - (span - ONE)) % span
    for row in range(n_boot):
        sum_a, sum_b = 0.0, 0.0
        for _ in range(n):
            hi, lo, has, buffered, j = _draw(hi, lo, inc_hi, inc_lo, has, buffered, span, threshold)
            sum_a += a[j]
            sum_b += b[j]
        means[row, 0], means[row, 1] = sum_a / n, sum_b / n
    state[0], state[1], state[4] = hi, lo, (has << np.uint64(32)) | buffered


@njit(cache=True, nogil=True)
def _means_1(a, state, means):
    """Sums of one column of whole numbers (exact, so in any order numpy's pairwise sum)."""
    n, n_boot = a.shape[0], means.shape[0]
    hi, lo, inc_hi, inc_lo = state[0], state[1], state[2], state[3]
    has, buffered = state[4] >> np.uint64(32), state[4] & LOW32
    span = np.uint64(n)
    threshold = (LOW32 - (span - ONE)) % span
    for row in range(n_boot):
        total = 0.0
        for _ in range(n):
            hi, lo, has, buffered, j = _draw(hi, lo, inc_hi, inc_lo, has, buffered, span, threshold)
            total += a[j]
        means[row] = total / n
    state[0], state[1], state[4] = hi, lo, (has << np.uint64(32)) | buffered
