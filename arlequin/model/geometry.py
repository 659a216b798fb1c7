"""Regions and selections in the reference configuration (set-up only: numpy, and numba for
locating points in a hexahedral mesh).

A region answers "which of these points lie inside me?"; a selection picks FE nodes or SPH
particles for constraints, loads and probes. Everything here runs once, before the time loop.
Boundaries count as inside, with a relative tolerance of 1e-9 of the region's size, so that a
lattice or mesh laid exactly on a face is selected reproducibly.

Point location (:func:`point_in_hexahedra`, :func:`locate_points`) bins the element bounding
boxes on a uniform grid once per call, then tries each point against the elements of its grid
cell only, in index order: O(points + elements) instead of O(points x elements).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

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


#: Newton on the trilinear map: at most this many iterations, stopped when max |step| < _NEWTON_TOL.
_NEWTON_ITERATIONS = 20
_NEWTON_TOL = 1e-13
#: a point is inside an element when every |xi_k| <= 1 + _XI_TOL (faces and corners count).
_XI_TOL = 1e-7


@njit(cache=True)
def _element_boxes(X, conn, tol, lo, hi):
    """Bounding box of every element, widened by ``tol`` times its largest extent (m)."""
    for e in range(conn.shape[0]):
        for d in range(3):
            a = X[conn[e, 0], d]
            b = a
            for k in range(1, conn.shape[1]):
                v = X[conn[e, k], d]
                a = min(a, v)
                b = max(b, v)
            lo[e, d] = a
            hi[e, d] = b
        size = max(hi[e, 0] - lo[e, 0], max(hi[e, 1] - lo[e, 1], hi[e, 2] - lo[e, 2]))
        for d in range(3):
            lo[e, d] = lo[e, d] - tol * size
            hi[e, d] = hi[e, d] + tol * size


@njit(cache=True)
def _cell_range(lo, hi, g0, inv, dims, d):
    """First and last grid cell along axis d covered by [lo, hi] (clamped to the grid); the map
    x -> floor((x - g0) / width) is monotonic, so a point in the box falls in one of them."""
    a = int(np.floor((lo - g0[d]) * inv[d]))
    b = int(np.floor((hi - g0[d]) * inv[d]))
    return min(max(a, 0), dims[d] - 1), min(max(b, 0), dims[d] - 1)


@njit(cache=True)
def _bin_elements(lo, hi, g0, inv, dims, ptr, items):
    """CSR cell lists of the element boxes on a uniform grid: the elements of cell c are
    ``items[ptr[c]:ptr[c+1]]``, in increasing element order (filled in element order).

    With ``items`` empty it only counts: ptr (n_cells + 1,) gets the offsets (ptr zero on entry).
    Called again with ``items`` of size ptr[-1], it fills the lists.
    """
    count = items.size == 0
    fill = ptr[:-1].copy() if not count else ptr[:1]
    for e in range(lo.shape[0]):
        i0, i1 = _cell_range(lo[e, 0], hi[e, 0], g0, inv, dims, 0)
        j0, j1 = _cell_range(lo[e, 1], hi[e, 1], g0, inv, dims, 1)
        k0, k1 = _cell_range(lo[e, 2], hi[e, 2], g0, inv, dims, 2)
        for k in range(k0, k1 + 1):
            for j in range(j0, j1 + 1):
                for i in range(i0, i1 + 1):
                    c = i + dims[0] * (j + dims[1] * k)
                    if count:
                        ptr[c + 1] += 1
                    else:
                        items[fill[c]] = e
                        fill[c] += 1
    if count:
        for c in range(ptr.size - 1):
            ptr[c + 1] += ptr[c]


@njit(cache=True, inline="always")
def grid_cell(p, g0, inv, dims):
    """The cell of :func:`box_grid`'s grid that holds point p (3,), clipped to the grid within
    one cell of it; -1 farther out (beyond every box; also for NaN)."""
    cell = 0
    stride = 1
    for d in range(3):
        t = np.floor((p[d] - g0[d]) * inv[d])
        if not (t >= -1.0 and t <= dims[d]):
            return -1
        cell += min(max(int(t), 0), dims[d] - 1) * stride
        stride *= dims[d]
    return cell


@njit(cache=True, inline="always")
def in_box(lo, hi, e, p):
    """Whether box e of (k, 3) lo, hi holds point p (3,) (closed)."""
    return lo[e, 0] <= p[0] <= hi[e, 0] and lo[e, 1] <= p[1] <= hi[e, 1] and lo[e, 2] <= p[2] <= hi[e, 2]


@njit(cache=True)
def _invert_trilinear(X, nodes, p, xi, A):
    """Newton on x(xi) = sum_a N_a(xi) x_a = p from xi = 0 (writes xi; A is (3, 4) scratch for
    [J | r]); False when a Jacobian is singular. N_a = (1 + xi_a xi)(1 + eta_a eta)(1 + zeta_a zeta) / 8 (arlequin/fe/hex8.py);
    the 3 x 3 system J step = x(xi) - p is solved by Gaussian elimination with partial pivoting."""
    sgn = ((-1.0, -1.0, -1.0), (1.0, -1.0, -1.0), (1.0, 1.0, -1.0), (-1.0, 1.0, -1.0),
           (-1.0, -1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, 1.0), (-1.0, 1.0, 1.0))
    xi[0] = 0.0
    xi[1] = 0.0
    xi[2] = 0.0
    for _ in range(_NEWTON_ITERATIONS):
        A[:, :] = 0.0
        for a in range(8):
            s0, s1, s2 = sgn[a]
            f0 = 1.0 + xi[0] * s0
            f1 = 1.0 + xi[1] * s1
            f2 = 1.0 + xi[2] * s2
            N = f0 * f1 * f2 / 8.0
            g0 = s0 * f1 * f2 / 8.0
            g1 = f0 * s1 * f2 / 8.0
            g2 = f0 * f1 * s2 / 8.0
            n = nodes[a]
            for i in range(3):
                x = X[n, i]
                A[i, 0] += x * g0
                A[i, 1] += x * g1
                A[i, 2] += x * g2
                A[i, 3] += x * N
        for i in range(3):
            A[i, 3] -= p[i]  # r = x(xi) - p; solve J step = r
        for c in range(3):
            piv = c
            for r in range(c + 1, 3):
                if abs(A[r, c]) > abs(A[piv, c]):
                    piv = r
            if A[piv, c] == 0.0:
                return False
            if piv != c:
                for k in range(4):
                    A[c, k], A[piv, k] = A[piv, k], A[c, k]
            for r in range(c + 1, 3):
                f = A[r, c] / A[c, c]
                for k in range(c, 4):
                    A[r, k] -= f * A[c, k]
        d2 = A[2, 3] / A[2, 2]
        d1 = (A[1, 3] - A[1, 2] * d2) / A[1, 1]
        d0 = (A[0, 3] - A[0, 1] * d1 - A[0, 2] * d2) / A[0, 0]
        xi[0] -= d0
        xi[1] -= d1
        xi[2] -= d2
        if max(abs(d0), max(abs(d1), abs(d2))) < _NEWTON_TOL:
            break
    return True


#: points per parallel block of :func:`_locate` (each block has its own Newton scratch).
_BLOCK = 4096


@njit(cache=True, parallel=True)
def _locate(points, X, conn, lo, hi, g0, inv, dims, ptr, items, element, scratch):
    """For each point, the first element (in index order) whose widened box holds it and whose
    Newton inverse lies in [-1 - _XI_TOL, 1 + _XI_TOL]^3; -1 when none does.

    Parallel over blocks of _BLOCK points, block b using ``scratch[b]`` (n_blocks, 4, 4); each
    point writes only its own entry, so the result does not depend on the thread count.
    """
    m = points.shape[0]
    for b in prange(scratch.shape[0]):
        A = scratch[b, :3, :]
        xi = scratch[b, 3, :3]
        for k in range(b * _BLOCK, min(m, (b + 1) * _BLOCK)):
            p = points[k]
            element[k] = -1
            cell = grid_cell(p, g0, inv, dims)
            if cell < 0:
                continue
            for s in range(ptr[cell], ptr[cell + 1]):
                e = items[s]
                if not in_box(lo, hi, e, p):
                    continue
                if not _invert_trilinear(X, conn[e], p, xi, A):
                    continue
                if abs(xi[0]) <= 1.0 + _XI_TOL and abs(xi[1]) <= 1.0 + _XI_TOL and abs(xi[2]) <= 1.0 + _XI_TOL:
                    element[k] = e
                    break


@njit(cache=True)
def _tet_coordinates(X, nodes, p, xi):
    """Natural coordinates xi (3,) of p in the tetrahedron ``nodes``: the solution of
    [x_1 - x_0, x_2 - x_0, x_3 - x_0] xi = p - x_0 by Cramer's rule; False when it is flat."""
    x0 = X[nodes[0]]
    a0 = X[nodes[1], 0] - x0[0]
    a1 = X[nodes[1], 1] - x0[1]
    a2 = X[nodes[1], 2] - x0[2]
    b0 = X[nodes[2], 0] - x0[0]
    b1 = X[nodes[2], 1] - x0[1]
    b2 = X[nodes[2], 2] - x0[2]
    c0 = X[nodes[3], 0] - x0[0]
    c1 = X[nodes[3], 1] - x0[1]
    c2 = X[nodes[3], 2] - x0[2]
    r0 = p[0] - x0[0]
    r1 = p[1] - x0[1]
    r2 = p[2] - x0[2]
    det = a0 * (b1 * c2 - b2 * c1) - b0 * (a1 * c2 - a2 * c1) + c0 * (a1 * b2 - a2 * b1)
    if det == 0.0:
        return False
    xi[0] = (r0 * (b1 * c2 - b2 * c1) - b0 * (r1 * c2 - r2 * c1) + c0 * (r1 * b2 - r2 * b1)) / det
    xi[1] = (a0 * (r1 * c2 - r2 * c1) - r0 * (a1 * c2 - a2 * c1) + c0 * (a1 * r2 - a2 * r1)) / det
    xi[2] = (a0 * (b1 * r2 - b2 * r1) - b0 * (a1 * r2 - a2 * r1) + r0 * (a1 * b2 - a2 * b1)) / det
    return True


@njit(cache=True, parallel=True)
def _locate_tets(points, X, conn, lo, hi, g0, inv, dims, ptr, items, element, scratch):
    """:func:`_locate` for tetrahedra: the first element whose widened box holds the point and
    whose natural coordinates are all >= -_XI_TOL with sum <= 1 + _XI_TOL."""
    m = points.shape[0]
    for b in prange(scratch.shape[0]):
        xi = scratch[b, 3, :3]
        for k in range(b * _BLOCK, min(m, (b + 1) * _BLOCK)):
            p = points[k]
            element[k] = -1
            cell = grid_cell(p, g0, inv, dims)
            if cell < 0:
                continue
            for s in range(ptr[cell], ptr[cell + 1]):
                e = items[s]
                if not in_box(lo, hi, e, p):
                    continue
                if not _tet_coordinates(X, conn[e], p, xi):
                    continue
                if (xi[0] >= -_XI_TOL and xi[1] >= -_XI_TOL and xi[2] >= -_XI_TOL
                        and xi[0] + xi[1] + xi[2] <= 1.0 + _XI_TOL):
                    element[k] = e
                    break


def _newton_xi(points, xe):
    """Natural coordinates of points (k, 3) in the elements of node coordinates xe (k, 8, 3):
    Newton on x(xi) = p from xi = 0, each point stopped after the step whose max |component| is
    below 1e-13 (at most 20 steps).

    The arithmetic is numpy's, point by point as a one-point solve does it (BLAS products,
    LAPACK gesv), batched over the points still iterating, so xi is bit for bit what a
    per-point loop gives and a probe's shape functions do not change with the search.
    """
    from arlequin.fe.hex8 import shape_functions, shape_gradients

    xi = np.zeros(points.shape)
    active = np.arange(points.shape[0])
    for _ in range(_NEWTON_ITERATIONS):
        if active.size == 0:
            break
        x, p, z = xe[active], points[active], xi[active]
        r = (shape_functions(z)[:, None, :] @ x)[:, 0, :] - p
        J = x.transpose(0, 2, 1) @ shape_gradients(z)
        step = np.linalg.solve(J, r[:, :, None])[:, :, 0]
        xi[active] = z - step
        active = active[np.max(np.abs(step), axis=1) >= _NEWTON_TOL]
    return xi


def box_grid(lo: np.ndarray, hi: np.ndarray):
    """A uniform grid over boxes (k, 3) lo, hi (m) and the boxes each cell meets: (g0 (3,) the
    grid's corner, inv (3,) cells per metre, dims (3,) int64, ptr, items: the CSR lists of
    :func:`_bin_elements`). Cells about one mean box wide, at most about 2 cells per box in all."""
    n = lo.shape[0]
    g0, g1 = lo.min(axis=0), hi.max(axis=0)
    extent = np.maximum(g1 - g0, 1e-300)
    width = np.maximum(np.mean(hi - lo, axis=0), extent / 4096.0)
    dims = np.maximum(np.ceil(extent / width), 1.0)
    while np.prod(dims) > 2.0 * n + 64:
        dims = np.maximum(np.ceil(dims / 1.26), 1.0)
    dims = dims.astype(np.int64)
    inv = dims / extent
    ptr = np.zeros(int(np.prod(dims)) + 1, dtype=np.int64)
    _bin_elements(lo, hi, g0, inv, dims, ptr, np.empty(0, dtype=np.int64))  # count
    items = np.empty(int(ptr[-1]), dtype=np.int64)
    _bin_elements(lo, hi, g0, inv, dims, ptr, items)  # fill
    return g0, inv, dims, ptr, items


def _search(points, X, conn, tol):
    """(points, X, conn as contiguous arrays, element (m,) int64) from the binned numba search."""
    points = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=np.float64)))
    X = np.ascontiguousarray(X, dtype=np.float64)
    conn = np.ascontiguousarray(conn, dtype=np.int64)
    m, ne = points.shape[0], conn.shape[0]
    element = np.full(m, -1, dtype=np.int64)
    if m == 0 or ne == 0:
        return points, X, conn, element
    lo = np.empty((ne, 3))
    hi = np.empty((ne, 3))
    _element_boxes(X, conn, float(tol), lo, hi)
    g0, inv, dims, ptr, items = box_grid(lo, hi)
    scratch = np.empty(((m + _BLOCK - 1) // _BLOCK, 4, 4))
    locate = _locate if conn.shape[1] == 8 else _locate_tets
    locate(points, X, conn, lo, hi, g0, inv, dims, ptr, items, element, scratch)
    return points, X, conn, element


def locate_points(points: np.ndarray, X: np.ndarray, conn: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """The element of a hexahedral (conn (ne, 8)) or tetrahedral (conn (ne, 4)) mesh holding
    each point (m,) int64, -1 outside: the ``element`` of :func:`point_in_elements` without
    its ``xi``."""
    return _search(points, X, conn, tol)[3]


def point_in_elements(points: np.ndarray, X: np.ndarray, conn: np.ndarray, tol: float = 1e-9):
    """:func:`point_in_hexahedra` for conn (ne, 8), :func:`point_in_tetrahedra` for (ne, 4)."""
    return (point_in_hexahedra if conn.shape[1] == 8 else point_in_tetrahedra)(points, X, conn, tol)


def point_in_tetrahedra(
    points: np.ndarray, X: np.ndarray, conn: np.ndarray, tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """Locate points in a tetrahedral mesh (reference configuration): ``element`` (m,) int64
    (-1 outside) and ``xi`` (m, 3), the natural coordinates of :mod:`arlequin.fe.tet4` in it
    (the linear map inverted exactly, numpy); the rules of :func:`point_in_hexahedra` (widened
    boxes, faces count within 1e-7, the first element in index order wins)."""
    points, X, conn, element = _search(points, X, conn, tol)
    xi = np.zeros((points.shape[0], 3))
    found = np.nonzero(element >= 0)[0]
    if found.size:
        x = X[conn[element[found]]]
        J = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)
        xi[found] = np.linalg.solve(J, (points[found] - x[:, 0])[:, :, None])[:, :, 0]
    return element, xi


def point_in_hexahedra(
    points: np.ndarray, X: np.ndarray, conn: np.ndarray, tol: float = 1e-9
) -> tuple[np.ndarray, np.ndarray]:
    """Locate points in a hexahedral mesh (reference configuration).

    Returns ``element`` (m,) int64, the index of an element containing each point or -1, and
    ``xi`` (m, 3), the natural coordinates in that element (Newton on x(xi) = p from xi = 0,
    at most 20 iterations, stopped when the step is below 1e-13; zeros for a point in no
    element). A point is in an element when its bounding box, widened by ``tol`` of its largest
    extent, holds the point and every |xi_k| <= 1 + 1e-7, so faces and corners count. Where
    several elements hold a point (a shared face, edge or corner), the first in index order wins,
    so the answer is reproducible.

    Candidates come from a uniform grid of cells about one mean element box wide: each element
    box is listed in every cell it overlaps (CSR lists, built once per call), and a point tries
    only the elements of its own cell, in index order, with a numba Newton. The returned xi is
    then recomputed in the chosen element by :func:`_newton_xi` (numpy, as a per-point solve),
    which agrees with the kernel's to rounding (about 1e-14).
    """
    points, X, conn, element = _search(points, X, conn, tol)
    xi = np.zeros((points.shape[0], 3))
    found = np.nonzero(element >= 0)[0]
    if found.size:
        xi[found] = _newton_xi(points[found], X[conn[element[found]]])
    return element, xi
