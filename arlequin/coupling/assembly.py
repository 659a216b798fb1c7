"""Set-up of the Arlequin coupling operators L_FE and L_SPH (METHOD.md §3, §4; run once).

Quadrature: a tensor Gauss rule on each overlap hexahedron (isoparametric, reference
configuration), or the collapsed Gauss rule of :func:`arlequin.fe.tet4.gauss_rule` (order^3
points) on each overlap tetrahedron, order from :func:`auto_gauss_order` unless given. With P the quadrature of
"N_a times a field at the Gauss points", Q the FE and M the MLS interpolation at the Gauss
points (coupling/mls.py), the ``l2`` form is

    L_FE = P Q,   L_SPH = P M,

and the ``h1`` form adds l^2 int grad N_a . grad N_b to L_FE and l^2 int grad N_a . grad M_j
to L_SPH, one Cartesian component c at a time: P_c (quadrature of dN_a/dX_c times a field),
G_c (dN_b/dX_c at the Gauss points) and dM_c (MLS gradients):

    L_FE += l^2 sum_c P_c G_c,   L_SPH += l^2 sum_c P_c dM_c.

The same rule serves both zones, so that L_FE 1 = L_SPH 1 holds to round-off (both
interpolations are partitions of unity at every Gauss point, and the gradient terms of a
constant vanish): the coupling forces cancel and momentum is conserved exactly.

Also here: the inverse lumped masses of the constrained nodes and particles, and the flat CSR
arrays that the per-step kernels (coupling/kernels.py) read. scipy.sparse throughout; this is
not a per-step path.

Units: positions m, L_FE and L_SPH m^3, masses kg.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from arlequin.coupling.mls import MLSError, mls_shape_functions
from arlequin.fe import hex8, tet4

if TYPE_CHECKING:  # scipy is imported where an overlap or an MLS probe is built: a deck without one never imports it
    import scipy.sparse as sp



def element_shape(conn: np.ndarray):
    """The reference element module of a connectivity (ne, 8) or (ne, 4): hex8 or tet4."""
    return hex8 if conn.shape[1] == 8 else tet4


class CouplingError(ValueError):
    """The coupling operators cannot be built (inverted overlap element, singular B, ...)."""


class OverlapQuadrature(NamedTuple):
    """Gauss points of the k overlap elements (nen = 8 or 4 nodes), ng per element, flattened
    element-major.

    N (ng, nen) and dN (ng, nen, 3) are the shape functions and their reference gradients at the
    reference points, J (k, ng, 3, 3) the Jacobians dX_i/dxi_j, X (k*ng, 3) the points (m) and
    wdet (k*ng,) the weights w_g det J (m^3).
    """

    N: np.ndarray
    dN: np.ndarray
    J: np.ndarray
    X: np.ndarray
    wdet: np.ndarray


def auto_gauss_order(
    fe_X: np.ndarray, conn_overlap: np.ndarray, sph_X: np.ndarray, support_radius: float
) -> tuple[int, float, float]:
    """Gauss points per direction for the overlap (METHOD.md §3).

    n = max(2, ceil(element size / particle spacing)), with the element size the longest edge
    of the overlap elements and the particle spacing the median nearest-neighbour distance of
    the particles within ``support_radius`` of the overlap's bounding box.

    Returns (order, element_size, particle_spacing), lengths in m.
    """
    Xe = fe_X[conn_overlap]  # (k, nen, 3)
    E = element_shape(conn_overlap).EDGES
    edges = Xe[:, E[:, 1]] - Xe[:, E[:, 0]]
    size = float(np.sqrt(np.einsum("eqk,eqk->eq", edges, edges)).max())
    lo = Xe.reshape(-1, 3).min(axis=0) - support_radius
    hi = Xe.reshape(-1, 3).max(axis=0) + support_radius
    near = sph_X[np.all((sph_X >= lo) & (sph_X <= hi), axis=1)]
    if near.shape[0] < 2:
        near = sph_X
    if near.shape[0] < 2:
        raise CouplingError("the SPH zone has fewer than 2 particles: no particle spacing")
    from scipy.spatial import cKDTree

    dist = cKDTree(near).query(near, k=2)[0][:, 1]
    spacing = float(np.median(dist))
    if not spacing > 0.0:
        raise CouplingError("coincident SPH particles: particle spacing is zero")
    # The small relative shave keeps an exact ratio (1 mm / 0.25 mm) from rounding up.
    order = max(2, int(math.ceil(size / spacing * (1.0 - 1e-9))))
    return order, size, spacing


def overlap_quadrature(
    fe_X: np.ndarray, conn_o: np.ndarray, overlap: np.ndarray, order: int
) -> OverlapQuadrature:
    """Isoparametric Gauss points of the overlap elements ``conn_o`` (k, 8 | 4), ``order`` per
    axis (hexahedra) or order^3 collapsed Gauss points (tetrahedra).

    Raises :class:`CouplingError` naming the element (id from ``overlap``) where det J <= 0.
    """
    shape = element_shape(conn_o)
    xi, wq = shape.gauss_rule(order)
    N = shape.shape_functions(xi)  # (ng, nen)
    dN = shape.shape_gradients(xi)  # (ng, nen, 3)
    Xe = fe_X[conn_o]  # (k, nen, 3)
    J = np.einsum("gak,eai->egik", dN, Xe)  # J_ik = dx_i / dxi_k
    detJ = np.linalg.det(J)  # (k, ng)
    bad = ~(detJ > 0.0)
    if bad.any():
        e = int(np.flatnonzero(bad.any(axis=1))[0])
        raise CouplingError(
            f"overlap element {int(overlap[e])} is inverted or degenerate "
            f"(det J = {detJ[e].min():.3g} m^3 at a Gauss point)"
        )
    Xg = np.einsum("ga,eai->egi", N, Xe).reshape(-1, 3)  # (k*ng, 3)
    wdet = (wq[None, :] * detJ).ravel()  # (k*ng,) m^3
    return OverlapQuadrature(N, dN, J, Xg, wdet)


def mls_at_gauss_points(
    quad: OverlapQuadrature,
    overlap: np.ndarray,
    sph_X: np.ndarray,
    sph_h: float,
    sph_kernel: str,
    gradients: bool,
):
    """MLS shape functions M (k*ng, np) CSR at the Gauss points, and (dM_x, dM_y, dM_z) or None.

    An :class:`MLSError` is raised again with the overlap element id and the Gauss point index
    within it (``element``, ``gauss_point``).
    """
    try:
        M = mls_shape_functions(quad.X, sph_X, sph_h, sph_kernel, gradients=gradients)
    except MLSError as err:
        e, g = divmod(err.point_index, quad.N.shape[0])
        new = MLSError(
            err.point_index,
            err.point,
            err.neighbour_count,
            err.rcond,
            err.n_bad,
            detail=f"Gauss point {g} of overlap element {int(overlap[e])}",
            rcond_min=err.rcond_min,
            element=int(overlap[e]),
            gauss_point=int(g),
        )
        raise new from err
    return M if gradients else (M, None)


def coupling_operators(
    quad: OverlapQuadrature,
    conn_o: np.ndarray,
    fe_nodes: np.ndarray,
    nn: int,
    M,
    dM=None,
    ell: float = 0.0,
) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """L_FE (n_lambda, nn) and L_SPH (n_lambda, np), canonical CSR without explicit zeros, m^3.

    ``fe_nodes`` (n_lambda,) are the sorted node ids of ``conn_o`` (the multiplier rows), ``M``
    the MLS values at the Gauss points; ``dM`` None gives the ``l2`` form, the three MLS
    gradient components the ``h1`` form with length ``ell`` (m).
    """
    import scipy.sparse as sp

    k, ng = quad.J.shape[0], quad.J.shape[1]
    nen = conn_o.shape[1]
    row_of = np.searchsorted(fe_nodes, conn_o)  # (k, nen)
    gp = np.arange(k * ng, dtype=np.int64)
    # P[a, g] = w_g detJ_g N_a(xi_g): the quadrature of "N_a times a field at Gauss points".
    P = sp.csr_matrix(
        (
            (quad.wdet.reshape(k, ng)[:, :, None] * quad.N[None, :, :]).ravel(),
            (np.broadcast_to(row_of[:, None, :], (k, ng, nen)).ravel(), np.repeat(gp, nen)),
        ),
        shape=(fe_nodes.shape[0], k * ng),
    )
    # Q[g, b] = N_b(xi_g): FE interpolation at the Gauss points.
    Q = sp.csr_matrix(
        (
            np.broadcast_to(quad.N[None, :, :], (k, ng, nen)).ravel(),
            (np.repeat(gp, nen), np.broadcast_to(conn_o[:, None, :], (k, ng, nen)).ravel()),
        ),
        shape=(k * ng, nn),
    )
    if dM is None:
        L_fe = (P @ Q).tocsr()
        L_sph = (P @ M).tocsr()
    else:
        L_fe, L_sph = _h1_operators(P, Q, M, dM, quad, row_of, conn_o, ell, nn)
    for L in (L_fe, L_sph):
        L.sum_duplicates()
        L.eliminate_zeros()
        L.sort_indices()
    return L_fe, L_sph


def _h1_operators(P, Q, M, dM, quad, row_of, conn_o, ell, nn):
    """L_FE and L_SPH of the h1 form: the L2 parts plus l^2 int grad N_a . grad (N_b | M_j).

    ``P`` (n_lambda, n_gauss) quadrature of N_a, ``Q`` (n_gauss, nn) FE values, ``M``
    (n_gauss, np) MLS values and ``dM`` its three gradient components; ``quad`` the Gauss
    points (reference gradients, Jacobians, weights), ``row_of`` (k, 8) the multiplier row of
    each element node.
    """
    import scipy.sparse as sp

    dN, J, wdet = quad.dN, quad.J, quad.wdet
    k, ng = J.shape[0], J.shape[1]
    nen = conn_o.shape[1]
    dNdX = np.einsum("gak,egki->egai", dN, np.linalg.inv(J))  # (k, ng, nen, 3), 1/m
    gp = np.arange(k * ng, dtype=np.int64)
    rows = np.broadcast_to(row_of[:, None, :], (k, ng, nen)).ravel()
    cols_g = np.repeat(gp, nen)
    cols_n = np.broadcast_to(conn_o[:, None, :], (k, ng, nen)).ravel()
    L_fe = P @ Q
    L_sph = P @ M
    for c in range(3):
        g = dNdX[:, :, :, c]
        Pc = sp.csr_matrix(
            ((wdet.reshape(k, ng)[:, :, None] * g).ravel(), (rows, cols_g)), shape=P.shape
        )
        Gc = sp.csr_matrix((g.ravel(), (cols_g, cols_n)), shape=(k * ng, nn))
        L_fe = L_fe + ell**2 * (Pc @ Gc)
        L_sph = L_sph + ell**2 * (Pc @ dM[c])
    return L_fe.tocsr(), L_sph.tocsr()


def inverse_masses(
    m_fe: np.ndarray,
    m_sph: np.ndarray,
    fixed_fe: np.ndarray,
    fixed_sph: np.ndarray,
    fe_nodes: np.ndarray,
    sph_particles: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """minv_FE (n_lambda, 3) and minv_SPH (n_touched, 3) (1/kg), 0 on fixed components.

    ``m_fe`` (nn,) and ``m_sph`` (np,) are the lumped, weighted masses, ``fixed_*`` the fixed
    (or prescribed-velocity) components; only the constrained ``fe_nodes`` and
    ``sph_particles`` are kept. Raises :class:`CouplingError` on a non-positive or non-finite
    mass where some component is free.
    """
    minv_fe = _inverse_mass("FE node", m_fe[fe_nodes], fe_nodes, fixed_fe[fe_nodes])
    minv_sph = _inverse_mass(
        "SPH particle", m_sph[sph_particles], sph_particles, fixed_sph[sph_particles]
    )
    return np.ascontiguousarray(minv_fe), np.ascontiguousarray(minv_sph)


def _inverse_mass(name: str, m: np.ndarray, ids: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """1/m broadcast to the three components, 0 where fixed (``ids`` for the message only)."""
    # A mass is needed only where some component is free.
    good = np.isfinite(m) & (m > 0.0)
    badm = ~good & ~fixed.all(axis=1)
    if badm.any():
        i = int(np.flatnonzero(badm)[0])
        raise CouplingError(
            f"{name} {int(ids[i])} of the overlap has mass {m[i]:.6g} kg; must be > 0"
        )
    inv = np.divide(1.0, m, out=np.zeros_like(m), where=good)
    return np.where(fixed, 0.0, inv[:, None])


def csr_arrays(M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indptr int64, indices int64, data float64) of M as canonical CSR."""
    import scipy.sparse as sp

    M = sp.csr_matrix(M)
    M.sum_duplicates()
    M.sort_indices()
    return (
        M.indptr.astype(np.int64),
        M.indices.astype(np.int64),
        np.ascontiguousarray(M.data, dtype=np.float64),
    )
