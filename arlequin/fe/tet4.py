"""The linear 4-node tetrahedron: reference shape functions, quadrature rules, faces (numpy).

Node numbering (VTK / Gmsh / meshio ``tetra`` order) on the reference tetrahedron
{xi, eta, zeta >= 0, xi + eta + zeta <= 1}:

    0 (0, 0, 0)  1 (1, 0, 0)  2 (0, 1, 0)  3 (0, 0, 1)

    N_0 = 1 - xi - eta - zeta,  N_1 = xi,  N_2 = eta,  N_3 = zeta

A right-handed element has (x_1 - x_0) x (x_2 - x_0) . (x_3 - x_0) = 6 V > 0.
The module has the same functions as :mod:`arlequin.fe.hex8` (``shape_functions``,
``shape_gradients``, ``gauss_rule``, ``EDGES``, ``FACES``), so that code which integrates or
interpolates over elements (the Arlequin coupling, probes) takes either.
"""

from __future__ import annotations

import numpy as np

#: (4, 3) reference coordinates of the nodes.
NODE_COORDS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])

#: the 6 edges, local node pairs.
EDGES = np.array([[0, 1], [1, 2], [2, 0], [0, 3], [1, 3], [2, 3]], dtype=np.int64)

#: the 4 faces, each ordered counter-clockwise seen from outside a right-handed element (the face
#: opposite node 3, 2, 0, 1 in turn).
FACES = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]], dtype=np.int64)

_DN = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def shape_functions(xi: np.ndarray) -> np.ndarray:
    """N_a at reference points ``xi`` (m, 3) -> (m, 4)."""
    xi = np.atleast_2d(np.asarray(xi, dtype=np.float64))
    return np.concatenate([1.0 - xi.sum(axis=1, keepdims=True), xi], axis=1)


def shape_gradients(xi: np.ndarray) -> np.ndarray:
    """dN_a/dxi_k at reference points ``xi`` (m, 3) -> (m, 4, 3) (constant)."""
    xi = np.atleast_2d(xi)
    return np.broadcast_to(_DN, (xi.shape[0], 4, 3)).copy()


def gauss_rule(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Collapsed (Duffy) Gauss rule with ``order`` points per direction on the reference tet.

    The unit cube (u, v, w) is mapped onto the tetrahedron by xi = u, eta = v (1 - u),
    zeta = w (1 - u)(1 - v), Jacobian (1 - u)^2 (1 - v), and Gauss-Legendre is used on [0, 1]
    along each axis (Stroud, Approximate Calculation of Multiple Integrals, 1971, sec. 2.5):
    ``order``^3 points inside the element, positive weights summing to 1/6, exact for
    polynomials of total degree 2 order - 3 (and for every linear field from order 1).

    Returns points (order^3, 3) and weights (order^3,).
    """
    p, w = np.polynomial.legendre.leggauss(order)
    p, w = 0.5 * (p + 1.0), 0.5 * w
    U, V, W = (a.ravel() for a in np.meshgrid(p, p, p, indexing="ij"))
    WU, WV, WW = (a.ravel() for a in np.meshgrid(w, w, w, indexing="ij"))
    pts = np.stack([U, V * (1.0 - U), W * (1.0 - U) * (1.0 - V)], axis=1)
    wts = WU * WV * WW * (1.0 - U) ** 2 * (1.0 - V)
    return pts, wts


def signed_volumes(X: np.ndarray, conn: np.ndarray) -> np.ndarray:
    """V_e = (x_1 - x_0) x (x_2 - x_0) . (x_3 - x_0) / 6 of every element (ne,), m^3: positive
    for a right-handed element, zero for a degenerate (flat) one."""
    x = X[np.asarray(conn, dtype=np.int64)]
    a, b, c = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]
    return np.einsum("ij,ij->i", np.cross(a, b), c) / 6.0


def largest_face_areas(X: np.ndarray, conn: np.ndarray) -> np.ndarray:
    """A_max (ne,), m^2: the largest face area of every element."""
    x = X[np.asarray(conn, dtype=np.int64)]
    amax = np.zeros(x.shape[0])
    for f in FACES:
        n = np.cross(x[:, f[1]] - x[:, f[0]], x[:, f[2]] - x[:, f[0]])
        amax = np.maximum(amax, 0.5 * np.linalg.norm(n, axis=1))
    return amax


def reference_gradients(X: np.ndarray, conn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant gradients b_a = dN_a/dX (ne, 4, 3), 1/m, and volumes V (ne,), m^3.

    b_a = J^-T dN_a/dxi with J = [x_1 - x_0, x_2 - x_0, x_3 - x_0]; sum_a b_a = 0 and
    sum_a X_a (x) b_a = I hold to round-off (the exact patch test of the linear element).
    """
    x = X[np.asarray(conn, dtype=np.int64)]
    J = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)  # dX_i/dxi_k
    Jinv = np.linalg.inv(J)  # dxi_k/dX_j
    b = np.einsum("ak,ekj->eaj", _DN, Jinv)
    return np.ascontiguousarray(b), np.linalg.det(J) / 6.0


def box_tetrahedra(hex_conn: np.ndarray) -> np.ndarray:
    """Each hexahedron of a structured box mesh (VTK order, axis-aligned) split into 6
    tetrahedra around its 0-6 diagonal (Kuhn's triangulation: the tets of the 3! orderings of
    the axes; neighbouring cubes' face diagonals match, so the mesh is conforming), (6 ne, 4)
    int32, right-handed, the 6 tets of hexahedron e at rows 6 e .. 6 e + 5."""
    # the paths 0 -> 6 along the cube edges, one per permutation of the axes (local VTK nodes),
    # the middle two swapped for the odd permutations so that every tet is right-handed
    paths = np.array([[0, 1, 2, 6], [0, 2, 3, 6], [0, 3, 7, 6], [0, 7, 4, 6], [0, 4, 5, 6], [0, 5, 1, 6]])
    tets = np.asarray(hex_conn)[:, paths].reshape(-1, 4)
    return np.ascontiguousarray(tets, dtype=np.int32)
