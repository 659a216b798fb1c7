"""Extrema of a sampled probe signal (DECK.md, Results: ``extrema.csv``).

An extremum is a local maximum or minimum of the signal ``y(t)`` after ``t = 0`` whose magnitude
is at least ``threshold`` (one half) of the largest magnitude the signal reaches after ``t = 0``,
so that numerical wiggles near zero are not counted. Its time and value are refined by the
parabola through the three samples around the sample extremum.

Refinement. With ``s = t - t1`` and ``h0 = t0 - t1 < 0 < h2 = t2 - t1`` (any spacing), the
parabola ``p(s) = y1 + b s + a s^2`` through the three samples has

    a = (d2 - d0) / (h2 - h0),   d0 = (y0 - y1) / h0,   d2 = (y2 - y1) / h2,
    b = d2 - a h2,

and its vertex is ``s* = -b / (2 a)``, ``p(s*) = y1 - b^2 / (4 a)``. A strict sample maximum
(``y1 > y0``, ``y1 > y2``) gives ``d0 > 0 > d2``, hence ``a < 0`` and ``h0/2 < s* < h2/2``: the
vertex lies between the midpoints of the two secants and the division is safe. For a sampled
parabola the result is exact; for a smooth peak sampled with step ``h`` the time error is
``O(h^2 f'''/f'')`` in general and ``O(h^3)`` for a peak that is locally symmetric
(``f''' = 0``, e.g. ``cos``): ``|dt| <= w^2 h^3 / 62`` for ``cos(w t)``; the value error is
``O(h^4)`` there.

Plateaus. Runs of exactly equal consecutive samples are merged first. A run higher (lower) than
both neighbouring runs is a flat-topped maximum (minimum): its time is the mid-time of the run and
its value the plateau value (a parabola through a flat top has no unique vertex). A run between
a lower and a higher neighbour is a step, not an extremum.

Boundaries. The first sample and every sample at ``t <= 0`` are never extrema (the initial state
is not a response extremum), nor is a plateau that starts at ``t <= 0``. The last sample is never
an extremum either: the signal may still be rising there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np


@dataclass(frozen=True)
class Extremum:
    """One extremum: ``n`` counts from 1, ``kind`` max/min, ``time`` (s), ``value`` (SI)."""

    n: int
    kind: Literal["max", "min"]
    time: float
    value: float


def parabola_vertex(
    t0: float, t1: float, t2: float, y0: float, y1: float, y2: float
) -> tuple[float, float]:
    """Vertex ``(time, value)`` of the parabola through three samples (``t0 < t1 < t2``).

    Equations in the module docstring. Falls back to the middle sample when the three points are
    collinear (``a == 0``: no vertex).
    """
    h0 = t0 - t1
    h2 = t2 - t1
    d0 = (y0 - y1) / h0
    d2 = (y2 - y1) / h2
    a = (d2 - d0) / (h2 - h0)
    if a == 0.0:
        return float(t1), float(y1)
    b = d2 - a * h2
    s = -b / (2.0 * a)
    return float(t1 + s), float(y1 - b * b / (4.0 * a))


def find_extrema(
    t: np.ndarray, y: np.ndarray, count: int, *, threshold: float = 0.5
) -> list[Extremum]:
    """The first ``count`` extrema of ``y(t)`` after ``t = 0`` (definition in the module doc).

    Parameters
    ----------
    t : (m,) sample times, strictly increasing (s); sampling may be non-uniform.
    y : (m,) finite signal values.
    count : how many extrema to return at most (fewer if the signal has fewer).
    threshold : fraction of the largest ``|y|`` after ``t = 0`` an extremum must reach.

    Returns
    -------
    list of :class:`Extremum`, in time order, ``n = 1, 2, ...``.
    """
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if t.ndim != 1 or y.shape != t.shape:
        raise ValueError(f"t and y must be 1-D of the same length, got {t.shape} and {y.shape}")
    if count < 0:
        raise ValueError("count must be >= 0")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t and y must be finite")
    if t.size > 1 and not np.all(np.diff(t) > 0.0):
        raise ValueError("t must be strictly increasing")
    if count == 0 or t.size < 3:
        return []
    after = t > 0.0
    if not after.any():
        return []
    peak = float(np.max(np.abs(y[after])))
    if peak == 0.0:
        return []
    limit = threshold * peak

    # Merge runs of exactly equal samples: run j spans samples starts[j] .. ends[j].
    change = np.flatnonzero(np.diff(y) != 0.0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change - 1, [y.size - 1]))
    yr = y[starts]
    if yr.size < 3:
        return []
    d = np.diff(yr)  # never 0 by construction
    j = np.arange(1, yr.size - 1)
    is_max = (d[j - 1] > 0.0) & (d[j] < 0.0)
    is_min = (d[j - 1] < 0.0) & (d[j] > 0.0)
    candidates = j[is_max | is_min]

    out: list[Extremum] = []
    for jj in candidates:
        a, b = int(starts[jj]), int(ends[jj])
        if t[a] <= 0.0:
            continue
        kind: Literal["max", "min"] = "max" if d[jj - 1] > 0.0 else "min"
        if a == b:
            tv, yv = parabola_vertex(t[a - 1], t[a], t[a + 1], y[a - 1], y[a], y[a + 1])
        else:
            tv, yv = 0.5 * (float(t[a]) + float(t[b])), float(y[a])
        if abs(yv) >= limit:
            out.append(Extremum(len(out) + 1, kind, tv, yv))
            if len(out) == count:
                break
    return out
