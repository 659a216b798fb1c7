"""A plane section of the parts: hexahedra cut, particles near the plane, a surface's outline.

Pure geometry on arrays, no I/O and no drawing (the picture is :mod:`arlequin.app.picture`).
The plane is ``x[axis] = position``; for a point p its signed distance is

    d(p) = p[axis] - position   (m).

The two in-plane coordinates of a point are its other two components in increasing axis order
(:func:`in_plane`: x, z for a plane y = c), so a picture's horizontal axis is the first of them.

* **Hexahedron cut** (:func:`hexahedron_section`). A cell is cut when its nodes lie on both sides
  of the plane (min d < 0 < max d). Its section polygon is the convex hull of the points where its
  12 edges cross the plane, p = a + t (b - a) with t = d_a / (d_a - d_b) for an edge whose ends
  have strictly opposite signs, and of its nodes on the plane (|d| <= eps). For an undistorted
  (convex, planar-faced) hexahedron that hull is the exact section: the intersection of a plane
  and a convex polyhedron is the convex polygon of its edge crossings; a distorted cell gets the
  hull of its edges' crossings. A node value (a field interpolated on the cell) is linear along
  each edge of the trilinear hexahedron, so the same t gives it exactly at each polygon vertex.
  A cell with a face on the plane and the rest on one side is drawn with that face when the plane
  is a boundary of the mesh there; where a node plane separates two layers of cells, the face is
  kept once, from the cell on the + side.
* **Particles near the plane** (:func:`particles_near`): those with -s/2 < d <= s/2, s the
  lattice spacing: on a cubic lattice whose layers are parallel to the plane this half-open slab
  of width s holds exactly one layer whatever the plane's position; where it holds none (a plane
  on the lattice's far face, its last layer at d = -s/2), -s/2 <= d < s/2.
* **Outline of a closed triangulated surface** (:func:`surface_section`): each triangle whose
  vertices are on both sides gives one segment between the points where two of its edges cross
  the plane; together the segments are the surface's section polygon (a rigid body's outline).
"""

from __future__ import annotations

import numpy as np

#: the 12 edges of a hexahedron in VTK node order (0-3 one face counter-clockwise, 4-7 the other)
HEX_EDGES = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4],
                      [0, 4], [1, 5], [2, 6], [3, 7]], dtype=np.intp)
#: the most vertices a hexahedron's section polygon is built from (12 edge crossings + 8 nodes)
MAX_POLYGON = 20


def in_plane(axis: int) -> tuple[int, int]:
    """The two axes spanning the plane normal to ``axis`` (0, 1, 2), in increasing order."""
    a, b = (k for k in range(3) if k != axis)
    return a, b


def hexahedron_section(points: np.ndarray, cells: np.ndarray, axis: int, position: float,
                       node_values: np.ndarray | None = None, eps: float | None = None):
    """The polygons where the plane ``x[axis] = position`` cuts the hexahedra (module docstring).

    Parameters
    ----------
    points : (n, 3) float64, m
        Node positions (the configuration the section is taken in).
    cells : (ne, 8) int
        Connectivity in VTK hexahedron order.
    axis, position : int, float (m)
        The plane.
    node_values : (n,) or (n, c) float64, or None
        Node fields to interpolate onto the polygon vertices (a displacement and a value, say).
    eps : float or None, m
        Distance within which a node counts as on the plane (default 1e-9 of the mesh's extent).

    Returns
    -------
    cut : (nc,) intp
        The cells drawn, in increasing order.
    polygons : (nc, MAX_POLYGON, 2) float64, m
        Each polygon's vertices in the in-plane coordinates (:func:`in_plane`), counter-clockwise,
        the rows past its count repeating its last vertex (so every row is a closed polygon).
    counts : (nc,) intp
        Vertices of each polygon (>= 3).
    values : (nc, MAX_POLYGON) or (nc, MAX_POLYGON, c) float64, or None
        ``node_values`` at the vertices (padded alike).
    """
    x = np.asarray(points, dtype=np.float64)
    conn = np.asarray(cells, dtype=np.intp)
    if eps is None:
        eps = 1e-9 * max(float(np.ptp(x, axis=0).max()), 1e-300) if x.size else 0.0
    d = x[conn, axis] - position  # (ne, 8)
    near = np.abs(d) <= eps
    d = np.where(near, 0.0, d)
    below, above = (d < 0).any(axis=1), (d > 0).any(axis=1)
    crossed = below & above
    touching = (near.sum(axis=1) >= 3) & ~crossed  # a face (or more) on the plane, the rest on one side
    keep = crossed | _one_face_each(conn, near, touching, above)
    cut = np.flatnonzero(keep)
    if cut.size == 0:
        empty = np.zeros((0, MAX_POLYGON, 2))
        none = None if node_values is None else np.zeros((0, MAX_POLYGON, *np.shape(node_values)[1:]))
        return cut, empty, np.zeros(0, dtype=np.intp), none
    c, dc = conn[cut], d[cut]
    a_, b_ = HEX_EDGES[:, 0], HEX_EDGES[:, 1]
    da, db = dc[:, a_], dc[:, b_]  # (nc, 12)
    edge_cut = da * db < 0.0
    t = np.where(edge_cut, da / np.where(edge_cut, da - db, 1.0), 0.0)
    u, v = in_plane(axis)
    xy = x[:, [u, v]]
    pa, pb = xy[c[:, a_]], xy[c[:, b_]]  # (nc, 12, 2)
    cand = np.concatenate([pa + t[..., None] * (pb - pa), xy[c]], axis=1)  # (nc, 20, 2)
    valid = np.concatenate([edge_cut, dc == 0.0], axis=1)  # (nc, 20)
    vals = None
    if node_values is not None:
        f = np.asarray(node_values, dtype=np.float64)
        fa, fb = f[c[:, a_]], f[c[:, b_]]
        tt = t.reshape(t.shape + (1,) * (f.ndim - 1))
        vals = np.concatenate([fa + tt * (fb - fa), f[c]], axis=1)
    counts = valid.sum(axis=1)
    centre = (cand * valid[..., None]).sum(axis=1) / np.maximum(counts, 1)[:, None]
    angle = np.arctan2(cand[..., 1] - centre[:, None, 1], cand[..., 0] - centre[:, None, 0])
    order = np.argsort(np.where(valid, angle, np.inf), axis=1, kind="stable")  # valid first, by angle
    j = np.minimum(np.arange(MAX_POLYGON)[None, :], np.maximum(counts, 1)[:, None] - 1)
    order = np.take_along_axis(order, j, axis=1)  # the rows past the count repeat the last vertex
    polygons = np.take_along_axis(cand, order[..., None], axis=1)
    if vals is not None:
        vals = np.take_along_axis(vals, order.reshape(order.shape + (1,) * (vals.ndim - 2)), axis=1)
    ok = counts >= 3  # a cell touching the plane along an edge or at a node has no area there
    return (cut[ok], polygons[ok], counts[ok].astype(np.intp), None if vals is None else vals[ok])


def _one_face_each(conn, near, touching, above) -> np.ndarray:
    """Of the cells with a face on the plane, one per face: the one on the + side where two
    cells share it (a node plane inside the mesh), the only one on a boundary."""
    keep = np.zeros(conn.shape[0], dtype=bool)
    idx = np.flatnonzero(touching)
    if idx.size == 0:
        return keep
    faces = np.where(near[idx], conn[idx], -1)
    faces = np.sort(faces, axis=1)  # the on-plane nodes, the same row for both cells of a face
    side = above[idx].astype(np.intp)  # 1: the cell lies on the + side
    order = np.lexsort((-side, *faces.T[::-1]))  # by face, + side first
    faces, idx = faces[order], idx[order]
    first = np.ones(idx.size, dtype=bool)
    first[1:] = np.any(faces[1:] != faces[:-1], axis=1)
    keep[idx[first]] = True
    return keep


def particles_near(points: np.ndarray, spacing: float, axis: int, position: float) -> np.ndarray:
    """The particles (indices, increasing) with -s/2 < d <= s/2 (module docstring); a relative
    1e-6 s of slack keeps a lattice layer that lies exactly on a bound (round-off) on the same side."""
    d = np.asarray(points, dtype=np.float64)[:, axis] - position
    half, slack = 0.5 * spacing, 1e-6 * spacing
    chosen = np.flatnonzero((d > -half + slack) & (d <= half + slack))
    if chosen.size == 0:  # the plane on the lattice's far face: the layer below it
        chosen = np.flatnonzero((d >= -half - slack) & (d < half - slack))
    return chosen


def surface_section(vertices: np.ndarray, triangles: np.ndarray, axis: int, position: float) -> np.ndarray:
    """(ns, 2, 2) float64 segments (m, in-plane coordinates) where the plane cuts the triangles
    (module docstring). A vertex exactly on the plane counts as on its + side; a triangle that only
    touches the plane at a vertex gives no segment, so on a closed surface every segment end is
    shared by exactly two segments (the plane through a body's axis, which holds vertices, too)."""
    x = np.asarray(vertices, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.intp)
    d = x[tri, axis] - position  # (nt, 3)
    eps = 1e-9 * max(float(np.ptp(x, axis=0).max()), 1e-300)
    d = np.where(np.abs(d) <= eps, 0.0, d)  # a vertex on the plane to round-off (sin(pi) = 1e-16) is on it
    pos = d >= 0.0
    n_pos = pos.sum(axis=1)
    cut = (n_pos == 1) | (n_pos == 2)
    tri, d, pos = tri[cut], d[cut], pos[cut]
    if tri.shape[0] == 0:
        return np.zeros((0, 2, 2))
    # the lone vertex (the one on the side the other two are not) and its two edges
    lone_pos = pos.sum(axis=1) == 1
    lone = np.where(lone_pos, np.argmax(pos, axis=1), np.argmin(pos, axis=1))
    rows = np.arange(tri.shape[0])
    u, v = in_plane(axis)
    xy = x[:, [u, v]]
    ends = []
    for step in (1, 2):
        other = (lone + step) % 3
        dl, do = d[rows, lone], d[rows, other]
        t = dl / (dl - do)
        pl, po = xy[tri[rows, lone]], xy[tri[rows, other]]
        ends.append(pl + t[:, None] * (po - pl))
    segments = np.stack(ends, axis=1)
    # a triangle touching the plane at one vertex gives a point: not a piece of the outline
    return segments[np.any(segments[:, 0] != segments[:, 1], axis=1)]
