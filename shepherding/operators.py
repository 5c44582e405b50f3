"""The paper's two vector operators and the neighbourhood mean (Section 2)."""

from __future__ import annotations

import numpy as np


def phi(x: np.ndarray) -> np.ndarray:
    """Normalisation phi(x) = x / |x|, with phi(0) = 0, over the last axis."""
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    return np.divide(x, norm, out=np.zeros_like(x, dtype=float), where=norm > 0)


def psi(x: np.ndarray, r_floor: float) -> np.ndarray:
    """The modified potential psi of Section 4.1 over the last axis.

    x / |x|^3 when |x| >= r_floor, x / (|x| r_floor^2) when 0 < |x| < r_floor, 0 at 0.
    |x|^3 is |x| * |x| * |x|: plain IEEE products, the same on every CPU (``**3`` goes
    through a SIMD power whose last bit varies), so the kernel can match it exactly.
    """
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    scale = np.where(norm >= r_floor, norm * norm * norm, norm * (r_floor * r_floor))
    return np.divide(x, scale, out=np.zeros_like(x, dtype=float), where=norm > 0)


def neighbours(distance: np.ndarray, radius: float) -> np.ndarray:
    """The recognition sets of Section 2: 0 < distance < radius (both strict)."""
    return (distance > 0) & (distance < radius)


def masked_mean(vectors: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Mean of ``vectors[a, b]`` over b where ``mask[a, b]``; the zero vector if none.

    vectors: shape [A, B, 2]; mask: shape [A, B]; returns shape [A, 2].
    """
    count = mask.sum(axis=1, keepdims=True)
    total = np.where(mask[..., None], vectors, 0.0).sum(axis=1)
    return np.divide(total, count, out=np.zeros_like(total), where=count > 0)
