"""Regions and selections in the reference configuration (set-up only, numpy).

A region answers "which of these points lie inside me?"; a selection picks FE nodes or SPH
particles for constraints, loads and probes. Everything here runs once, before the time loop.
Boundaries count as inside, with a relative tolerance of 1e-9 of the region's size, so that a
lattice or mesh laid exactly on a face is selected reproducibly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Box:
    """Axis-aligned box [lo, hi] (m)."""

    lo: np.ndarray
    hi: np.ndarray

    def contains(self, p: np.ndarray) -> np.ndarray:
        tol = 1e-9 * float(np.max(self.hi - self.lo))
        return np.all((p >= self.lo - tol) & (p <= self.hi + tol), axis=1)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lo, self.hi


@dataclass(frozen=True)
class Sphere:
    """Ball of centre c (m) and radius r (m)."""

    centre: np.ndarray
    radius: float

    def contains(self, p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p - self.centre, axis=1) <= self.radius * (1 + 1e-9)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.centre - self.radius, self.centre + self.radius


@dataclass(frozen=True)
class Cylinder:
    """Right circular cylinder: base centre c (m), unit axis a, radius r and length L (m)."""

    centre: np.ndarray
    axis: np.ndarray
    radius: float
    length: float

    def contains(self, p: np.ndarray) -> np.ndarray:
        a = self.axis / np.linalg.norm(self.axis)
        d = p - self.centre
        s = d @ a
        radial = np.linalg.norm(d - s[:, None] * a, axis=1)
        tol = 1e-9 * max(self.radius, self.length)
        return (s >= -tol) & (s <= self.length + tol) & (radial <= self.radius + tol)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.axis / np.linalg.norm(self.axis)
        ends = np.stack([self.centre, self.centre + self.length * a])
        # a disc of radius r normal to a extends r*sqrt(1 - a_k^2) along axis k
        ext = self.radius * np.sqrt(np.clip(1.0 - a * a, 0.0, 1.0))
        return ends.min(axis=0) - ext, ends.max(axis=0) + ext


@dataclass(frozen=True)
class Plane:
    """Points with coordinate ``axis`` equal to ``value`` within ``tolerance`` (m)."""

    axis: int
    value: float
    tolerance: float

    def contains(self, p: np.ndarray) -> np.ndarray:
        return np.abs(p[:, self.axis] - self.value) <= self.tolerance


def axis_index(name: str) -> int:
    """'x' | 'y' | 'z' -> 0 | 1 | 2."""
    return _AXES[name]


def point_in_hexahedra(
    points: np.ndarray, X: np.ndarray, conn: np.ndarray, tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """Locate points in a hexahedral mesh (reference configuration).

    Returns ``element`` (m,) int64, the index of an element containing each point or -1, and
    ``xi`` (m, 3), the natural coordinates in that element (Newton on x(xi) = p). Candidate
    elements come from their bounding boxes; the first containing element in index order wins,
    so the answer is reproducible.
    """
    from arlequin.fe.hex8 import shape_functions, shape_gradients

    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    m = points.shape[0]
    element = np.full(m, -1, dtype=np.int64)
    xi_out = np.zeros((m, 3))
    xe = X[conn]  # (ne, 8, 3)
    lo, hi = xe.min(axis=1), xe.max(axis=1)
    size = np.max(hi - lo, axis=1)
    for k in range(m):  # set-up only: one Newton solve per probe / point
        p = points[k]
        cand = np.nonzero(np.all((p >= lo - tol * size[:, None]) & (p <= hi + tol * size[:, None]), axis=1))[0]
        for e in cand:
            xi = np.zeros(3)
            for _ in range(20):
                N = shape_functions(xi)[0]
                dN = shape_gradients(xi)[0]
                r = N @ xe[e] - p
                J = xe[e].T @ dN
                step = np.linalg.solve(J, r)
                xi -= step
                if np.max(np.abs(step)) < 1e-13:
                    break
            if np.all(np.abs(xi) <= 1.0 + 1e-7):
                element[k] = e
                xi_out[k] = xi
                break
    return element, xi_out
