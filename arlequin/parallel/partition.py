"""Recursive coordinate bisection of reference points (Berger & Bokhari 1987).

A pure function of the points and N: every rank computes the same partition alone, and a
restart at the same N finds it again. Each cut is across the longest side of the points' box,
at the weighted quantile that gives the two sides parts in proportion to the ranks they will
hold (any N, not only powers of two); ties in the coordinate are broken by point index, so the
cut is deterministic.
"""

from __future__ import annotations

import numpy as np


def rcb(X: np.ndarray, n_parts: int, weight: np.ndarray | None = None) -> np.ndarray:
    """The part (0 .. n_parts-1) of each point.

    Parameters
    ----------
    X : (n, 3) float64
        Reference positions (m).
    n_parts : int
        Number of parts, >= 1; parts are empty only when n < n_parts.
    weight : (n,) float64, optional
        Cost of each point (default 1).

    Returns
    -------
    (n,) int32 part of each point.
    """
    X = np.asarray(X, dtype=np.float64)
    n = X.shape[0]
    w = np.ones(n) if weight is None else np.asarray(weight, dtype=np.float64)
    part = np.zeros(n, dtype=np.int32)
    stack = [(np.arange(n, dtype=np.int64), 0, int(n_parts))]
    while stack:
        idx, first, k = stack.pop()
        if k == 1 or idx.size == 0:
            part[idx] = first
            continue
        k_low = k // 2
        pts = X[idx]
        axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0))) if idx.size else 0
        order = np.lexsort((idx, pts[:, axis]))  # by coordinate, then by index
        cum = np.cumsum(w[idx[order]])
        cut = int(np.searchsorted(cum, cum[-1] * k_low / k, side="left")) + 1
        cut = min(max(cut, 1), idx.size - 1) if idx.size > 1 else idx.size
        stack.append((idx[order[cut:]], first + k_low, k - k_low))
        stack.append((idx[order[:cut]], first, k_low))
    return part


def local_index(n: int, keep: np.ndarray) -> np.ndarray:
    """(n,) int64: the local row of each of n whole-zone points in a piece that keeps ``keep``
    (in that order), -1 for the points it does not hold."""
    local = np.full(n, -1, dtype=np.int64)
    local[keep] = np.arange(keep.shape[0])
    return local
