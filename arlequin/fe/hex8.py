"""The trilinear 8-node hexahedron: reference shape functions and Gauss rules (numpy).

Node numbering (VTK / Gmsh / Abaqus C3D8 order) on the reference cube [-1, 1]^3:

    0 (-1,-1,-1)  1 (+1,-1,-1)  2 (+1,+1,-1)  3 (-1,+1,-1)
    4 (-1,-1,+1)  5 (+1,-1,+1)  6 (+1,+1,+1)  7 (-1,+1,+1)

    N_a(xi) = (1 + xi_a xi)(1 + eta_a eta)(1 + zeta_a zeta) / 8
"""

from __future__ import annotations

import numpy as np

#: (8, 3) reference coordinates of the nodes, VTK order.
NODE_SIGNS = np.array(
    [
        [-1, -1, -1],
        [1, -1, -1],
        [1, 1, -1],
        [-1, 1, -1],
        [-1, -1, 1],
        [1, -1, 1],
        [1, 1, 1],
        [-1, 1, 1],
    ],
    dtype=np.float64,
)

#: the 12 edges, local node pairs.
EDGES = np.array(
    [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]],
    dtype=np.int64,
)


def shape_functions(xi: np.ndarray) -> np.ndarray:
    """N_a at reference points ``xi`` (m, 3) -> (m, 8)."""
    xi = np.atleast_2d(xi)
    return np.prod(1.0 + xi[:, None, :] * NODE_SIGNS[None, :, :], axis=2) / 8.0


def shape_gradients(xi: np.ndarray) -> np.ndarray:
    """dN_a/dxi_k at reference points ``xi`` (m, 3) -> (m, 8, 3)."""
    xi = np.atleast_2d(xi)
    f = 1.0 + xi[:, None, :] * NODE_SIGNS[None, :, :]  # (m, 8, 3)
    g = np.empty_like(f)
    g[..., 0] = NODE_SIGNS[:, 0] * f[..., 1] * f[..., 2]
    g[..., 1] = f[..., 0] * NODE_SIGNS[:, 1] * f[..., 2]
    g[..., 2] = f[..., 0] * f[..., 1] * NODE_SIGNS[:, 2]
    return g / 8.0


def gauss_rule(order: int) -> tuple[np.ndarray, np.ndarray]:
    """Tensor Gauss-Legendre rule with ``order`` points per direction on [-1, 1]^3.

    Returns points (order^3, 3) and weights (order^3,), the weights summing to 8.
    """
    p, w = np.polynomial.legendre.leggauss(order)
    P = np.stack(np.meshgrid(p, p, p, indexing="ij"), axis=-1).reshape(-1, 3)
    W = np.prod(np.stack(np.meshgrid(w, w, w, indexing="ij"), axis=-1).reshape(-1, 3), axis=1)
    return P, W
