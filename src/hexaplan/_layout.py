"""Array layout helpers of the hot path.

The hot path keeps the batch as the LAST axis (``M`` samples) and components first, so that
every array operation runs over long contiguous rows; public functions keep the documented
``(..., 6)`` shapes and convert with :func:`to_last` and :func:`from_last`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["to_last", "from_last"]


def to_last(a: np.ndarray, core: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """``(..., *core_shape)`` -> ``(*core_shape, M)`` with the leading dims flattened."""
    lead = a.shape[: a.ndim - core]
    flat = a.reshape((-1,) + a.shape[a.ndim - core:])
    return np.ascontiguousarray(np.moveaxis(flat, 0, -1)), lead


def from_last(a: np.ndarray, lead: tuple[int, ...]) -> np.ndarray:
    """Inverse of :func:`to_last`."""
    return np.moveaxis(a, -1, 0).reshape(lead + a.shape[:-1])
