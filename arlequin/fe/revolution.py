"""Hexahedral meshes of solids of revolution about the z axis: a rod, an ogive-nosed projectile.

Each cross-section is an O-grid of the disk of radius R(z): an inner square of side
``SQUARE`` R (n x n cells) and, around it, a ring of ``n_ring`` cells between each side of the
square and its arc of the circle (a quarter of the disk is one square and two ring blocks). The
sections are stacked along z (``n_z`` cells) and scaled by the profile R(z), so every element is
a valid hexahedron while R > 0. ``quadrants`` 1 gives the quarter x >= 0, y >= 0 (the two planes
of symmetry of a quarter model), 4 the whole section.

Used by the Taylor bar and the deformable projectile decks (decks/meshes/make_meshes.py writes
their mesh files); the volume converges to pi R^2 L (tests/unit/test_fe_revolution.py).
"""

from __future__ import annotations

import math

import numpy as np

#: the inner square's half-side over the radius
SQUARE = 0.55


def _quarter_section(n: int, n_ring: int) -> tuple[np.ndarray, np.ndarray]:
    """(points (k, 2) on the unit quarter disk, quads (m, 4) counter-clockwise) of the O-grid."""
    s = SQUARE
    pts, quads = [], []

    def block(P):  # P (a + 1, b + 1, 2) grid of points -> its quads, counter-clockwise
        a, b = P.shape[0] - 1, P.shape[1] - 1
        base = sum(p.shape[0] for p in pts)
        pts.append(P.reshape(-1, 2))
        idx = base + np.arange((a + 1) * (b + 1)).reshape(a + 1, b + 1)
        q = np.stack([idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]], axis=-1).reshape(-1, 4)
        quads.append(q)

    t = np.linspace(0.0, 1.0, n + 1)
    r = np.linspace(0.0, 1.0, n_ring + 1)
    block(np.stack(np.meshgrid(s * t, s * t, indexing="ij"), axis=-1))  # the square, (i: x, j: y)
    # the ring along x = s: (k: radial outward, j: up), from the square's side to the arc 0..45 deg
    th = 0.25 * math.pi * t
    inner = np.stack([np.full_like(t, s), s * t], axis=-1)
    arc = np.stack([np.cos(th), np.sin(th)], axis=-1)
    block((1 - r)[:, None, None] * inner[None] + r[:, None, None] * arc[None])
    # the ring along y = s: (i: along x, k: radial outward), from the side to the arc 90..45 deg
    th = 0.5 * math.pi - 0.25 * math.pi * t
    inner = np.stack([s * t, np.full_like(t, s)], axis=-1)
    arc = np.stack([np.cos(th), np.sin(th)], axis=-1)
    block((1 - r)[None, :, None] * inner[:, None] + r[None, :, None] * arc[:, None])
    P = np.concatenate(pts)
    Q = np.concatenate(quads)
    key = np.round(P * 1e9).astype(np.int64)  # merge the nodes the blocks share
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return P[first], inverse.reshape(-1)[Q]


def section(n: int, n_ring: int, quadrants: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(points (k, 2), quads (m, 4) counter-clockwise) of the unit disk's O-grid: its quarter
    (``quadrants`` 1) or the whole disk (4, the quarter turned by 90, 180, 270 degrees)."""
    P, Q = _quarter_section(n, n_ring)
    if quadrants == 1:
        return P, Q
    if quadrants != 4:
        raise ValueError(f"quadrants must be 1 or 4, got {quadrants}")
    pts, quads = [], []
    for k in range(4):
        c, s = (round(math.cos(0.5 * math.pi * k)), round(math.sin(0.5 * math.pi * k)))
        pts.append(P @ np.array([[c, s], [-s, c]], dtype=np.float64))
        quads.append(Q + k * P.shape[0])
    P, Q = np.concatenate(pts), np.concatenate(quads)
    key = np.round(P * 1e9).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return P[first], inverse.reshape(-1)[Q]


def revolution_mesh(z: np.ndarray, radius: np.ndarray, n: int, n_ring: int, quadrants: int = 1):
    """Nodes (N, 3) (m) and hexahedra (E, 8) int64 (arlequin/fe/hex8.py order) of the solid whose
    section at height z[k] is the disk of radius radius[k] (both (n_z + 1,), z increasing, every
    radius > 0)."""
    z = np.asarray(z, dtype=np.float64)
    radius = np.asarray(radius, dtype=np.float64)
    if z.ndim != 1 or z.shape != radius.shape or np.any(np.diff(z) <= 0) or np.any(radius <= 0):
        raise ValueError("z must increase and every radius be > 0, one radius per z")
    P, Q = section(n, n_ring, quadrants)
    k = P.shape[0]
    X = np.concatenate([np.column_stack([radius[i] * P, np.full(k, z[i])]) for i in range(z.size)])
    layers = [np.concatenate([Q + i * k, Q + (i + 1) * k], axis=1) for i in range(z.size - 1)]
    return X, np.concatenate(layers).astype(np.int64)


def rod(radius: float, length: float, n: int, n_ring: int, n_z: int, quadrants: int = 1):
    """A cylinder of ``radius`` and ``length`` (m) from z = 0 up."""
    z = np.linspace(0.0, length, n_z + 1)
    return revolution_mesh(z, np.full(z.shape, radius), n, n_ring, quadrants)


def ogive_radius(z: np.ndarray, diameter: float, crh: float, length: float) -> np.ndarray:
    """Radius (m) at height z of a tangent-ogive projectile with its tip at z = 0 and its base at
    z = length: the nose arc of radius crh x diameter (tangent to the shank), then the shank."""
    a = 0.5 * diameter
    rho = crh * diameter
    nose = math.sqrt(max(rho**2 - (rho - a) ** 2, 0.0))  # the nose length
    z = np.asarray(z, dtype=np.float64)
    zz = np.clip(nose - z, 0.0, None)  # distance from the shank along the axis
    return np.where(z < nose, np.sqrt(np.clip(rho**2 - zz**2, 0.0, None)) - (rho - a), a)


def ogive(diameter: float, crh: float, length: float, n: int, n_ring: int, n_z: int, tip: float,
          quadrants: int = 1):
    """A tangent-ogive projectile (tip at z = 0, base at z = ``length``), its tip cut flat where
    the radius is ``tip`` (m, > 0: the meplat a hexahedral mesh needs); the z layers are spaced
    so that each is about as thick as the radius changes across it near the nose."""
    z0 = _height_at_radius(tip, diameter, crh)
    s = np.linspace(0.0, 1.0, n_z + 1)
    z = z0 + (length - z0) * s**1.5  # finer layers at the tip, where the radius changes fastest
    return revolution_mesh(z, ogive_radius(z, diameter, crh, length), n, n_ring, quadrants)


def _height_at_radius(r: float, diameter: float, crh: float) -> float:
    """The z (m) from the tip at which the ogive's radius is r (bisection on the nose arc)."""
    lo, hi = 0.0, math.sqrt(max((crh * diameter) ** 2 - (crh * diameter - 0.5 * diameter) ** 2, 0.0))
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if float(ogive_radius(np.array([mid]), diameter, crh, 1.0)[0]) < r:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)
