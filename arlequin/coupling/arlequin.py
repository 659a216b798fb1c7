"""Arlequin coupling of one FE zone and one SPH zone by Lagrange multipliers (METHOD.md §3, §5).

Constraint (rigid junction, displacement mediator discretised on the FE shape functions of the
overlap V_g), imposed on each Cartesian component k with the same scalar matrices:

    L_FE u_FE - L_SPH u_SPH = 0,
    (L_FE)_ab  = int_{V_g} N_a N_b dV0      (a: FE node of an overlap element, b: FE node)
    (L_SPH)_aj = int_{V_g} N_a M_j dV0      (M_j: first-order MLS functions, coupling/mls.py)

integrated with a tensor Gauss rule on each overlap hexahedron (isoparametric, reference
configuration). The same rule serves both matrices, so that L_FE 1 = L_SPH 1 holds to round-off
(sum_b N_b = sum_j M_j = 1 at every Gauss point): the coupling forces then sum to zero and
momentum is conserved exactly; and a linear field given to both zones satisfies the constraint
exactly (both interpolations reproduce it at every Gauss point).

Multiplier step (central differences, lumped weighted masses m, inverse masses minv = 0 on fixed
components), per component k:

    B_k lambda = -(L_FE a*_FE - L_SPH a*_SPH) - r / dt,   r = L_FE v_FE - L_SPH v_SPH
    B_k = L_FE diag(minv_FE,k) L_FE^T + L_SPH diag(minv_SPH,k) L_SPH^T
    a_FE = a*_FE + minv_FE L_FE^T lambda ,   a_SPH = a*_SPH - minv_SPH L_SPH^T lambda

so that the coupling force on the FE nodes is +L_FE^T lambda and on the particles -L_SPH^T lambda
(lambda in N/m^3, a force per reference volume), and v + dt a meets the velocity constraint to
round-off at every step (the -r/dt term removes the drift of the previous steps). A multiplier row
whose FE and SPH entries all sit on fixed components has B_k row zero: it is dropped (lambda = 0
there) before factorising. B_k is factorised once (scipy SuperLU); components with the same
fixity share one factor. Prescribed-velocity components are passed as fixed, with their
prescribed acceleration in a* and their velocity in v: the known part of the constraint then
enters the right-hand side through L a* and r (METHOD.md §5).

With the paper's weights (alpha_FE = 0.001) the nodes on the boundary of V_g carry the full
mass of their outer elements and the inner ones 1/1000 of theirs, which makes B ill-conditioned
(lambda_min/lambda_max ~ 5e-5 after Jacobi scaling in the tests); SuperLU without pivoting on
this symmetric positive-definite matrix is backward stable, and the constraint is still met to
~1e-13 of the cancelling terms.

Sources: Ben Dhia (1998), Rateau (2003) for the Arlequin coupling; METHOD.md §3-§5.

Units: positions m, masses kg, L_FE and L_SPH m^3, B m^6/kg, velocities m/s, accelerations m/s^2.
Shapes: FE arrays (nn, 3) over all FE nodes, SPH arrays (np, 3) over all particles; the
operators touch only the nodes of the overlap elements and the particles within the kernel
support of its Gauss points.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numba import njit, prange
from scipy.spatial import cKDTree

from arlequin.coupling.mls import MLSError, mls_shape_functions
from arlequin.fe.hex8 import gauss_rule, shape_functions, shape_gradients
from arlequin.sph.kernels import KERNELS

#: the 12 edges of a hexahedron in VTK node order (for the element size)
_HEX_EDGES = np.array(
    [[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4], [0, 4], [1, 5], [2, 6], [3, 7]]
)

#: smallest accepted lambda_min/lambda_max of the Jacobi-scaled B (checked densely when small)
B_RCOND_MIN = 1.0e-12

#: largest active multiplier count for which the dense conditioning check of B is run
_DENSE_CHECK_MAX = 2000


class CouplingError(ValueError):
    """The coupling operators cannot be built (inverted overlap element, singular B, ...)."""


def auto_gauss_order(
    fe_X: np.ndarray, conn_overlap: np.ndarray, sph_X: np.ndarray, support_radius: float
) -> tuple[int, float, float]:
    """Gauss points per direction for the overlap (METHOD.md §3).

    n = max(2, ceil(element size / particle spacing)), with the element size the longest edge
    of the overlap hexahedra and the particle spacing the median nearest-neighbour distance of
    the particles within ``support_radius`` of the overlap's bounding box.

    Returns (order, element_size, particle_spacing), lengths in m.
    """
    Xe = fe_X[conn_overlap]  # (k, 8, 3)
    edges = Xe[:, _HEX_EDGES[:, 1]] - Xe[:, _HEX_EDGES[:, 0]]
    size = float(np.sqrt(np.einsum("eqk,eqk->eq", edges, edges)).max())
    lo = Xe.reshape(-1, 3).min(axis=0) - support_radius
    hi = Xe.reshape(-1, 3).max(axis=0) + support_radius
    near = sph_X[np.all((sph_X >= lo) & (sph_X <= hi), axis=1)]
    if near.shape[0] < 2:
        near = sph_X
    if near.shape[0] < 2:
        raise CouplingError("the SPH zone has fewer than 2 particles: no particle spacing")
    dist = cKDTree(near).query(near, k=2)[0][:, 1]
    spacing = float(np.median(dist))
    if not spacing > 0.0:
        raise CouplingError("coincident SPH particles: particle spacing is zero")
    # The small relative shave keeps an exact ratio (1 mm / 0.25 mm) from rounding up.
    order = max(2, int(math.ceil(size / spacing * (1.0 - 1e-9))))
    return order, size, spacing


class _Factor:
    """One factorised B shared by the components ``comps`` (same fixity).

    ``rows`` are the active multiplier rows (None: all), ``lu`` the SuperLU factor of
    B[rows][:, rows].
    """

    __slots__ = ("comps", "rows", "lu", "n_active", "rcond")

    def __init__(self, comps, rows, lu, n_active, rcond):
        self.comps = comps
        self.rows = rows
        self.lu = lu
        self.n_active = n_active
        self.rcond = rcond


class Coupling:
    """The Arlequin coupling operators of one FE zone and one SPH zone, and the multiplier step.

    Build with :meth:`Coupling.build`. Per step call :meth:`correct` after the free accelerations.
    At t = 0 call :meth:`project_velocities` so that the run starts compatible.

    Attributes
    ----------
    last_multipliers : (n_lambda, 3) float64
        lambda of the last :meth:`correct` (N/m^3), 0 on dropped rows.
    operator : str
        The coupling form, ``l2`` or ``h1`` (see :meth:`build`).
    length : float
        l (m) of the ``h1`` form; 0 for ``l2``.
    element_size, particle_spacing : float
        Longest overlap hexahedron edge and median particle spacing near the overlap (m).
    last_residual : float
        max |L_FE v_FE - L_SPH v_SPH| (m^4/s) over all rows and components, before the last
        correction, with the velocities given to :meth:`correct`.
    """

    def __init__(
        self,
        *,
        L_fe_full,
        L_sph_full,
        fe_nodes,
        sph_particles,
        minv_fe,
        minv_sph,
        factors,
        gauss_order,
        element_size,
        particle_spacing,
        overlap_volume,
        operator="l2",
        length=0.0,
    ):
        self._L_fe_full = L_fe_full
        self._L_sph_full = L_sph_full
        self._fe_nodes = fe_nodes
        self._sph = sph_particles
        # Per-step data as flat CSR arrays for the numba kernels: the rows of L_FE / L_SPH with
        # their global column ids (gather), and the transposes restricted to the touched
        # columns (scatter, one output node or particle per row: no write conflicts).
        self._f_ptr, self._f_ind, self._f_val = _csr_arrays(L_fe_full)
        self._s_ptr, self._s_ind, self._s_val = _csr_arrays(L_sph_full)
        self._ft_ptr, self._ft_ind, self._ft_val = _csr_arrays(L_fe_full[:, fe_nodes].T)
        self._st_ptr, self._st_ind, self._st_val = _csr_arrays(L_sph_full[:, sph_particles].T)
        big = L_sph_full.nnz >= PARALLEL_NNZ
        self._rows_kernel = _constraint_rows_parallel if big else _constraint_rows
        self._scatter_kernel = _scatter_correction_parallel if big else _scatter_correction
        self._nn = L_fe_full.shape[1]
        self._np = L_sph_full.shape[1]
        self._r = np.zeros((fe_nodes.shape[0], 3))
        self._w = np.zeros((fe_nodes.shape[0], 3))
        self._minv_fe = minv_fe
        self._minv_sph = minv_sph
        self._factors = factors
        self._single = len(factors) == 1 and factors[0].rows is None
        self._gauss_order = gauss_order
        self.element_size = element_size
        self.particle_spacing = particle_spacing
        self.overlap_volume = overlap_volume
        self.operator = operator
        self.length = length
        n = fe_nodes.shape[0]
        self.last_multipliers = np.zeros((n, 3))
        self.last_residual = 0.0
        self.last_power = 0.0

    # ------------------------------------------------------------------ build
    @classmethod
    def build(
        cls,
        fe_X: np.ndarray,
        fe_conn: np.ndarray,
        overlap_elements: np.ndarray,
        sph_X: np.ndarray,
        sph_h: float,
        sph_kernel: str,
        m_fe: np.ndarray,
        m_sph: np.ndarray,
        fixed_fe: np.ndarray,
        fixed_sph: np.ndarray,
        gauss_order: int | None = None,
        operator: str = "h1",
        length: float | None = None,
    ) -> Coupling:
        """Assemble L_FE, L_SPH and factorise B (METHOD.md §3, §5). Set-up, run once.

        Parameters
        ----------
        fe_X : (nn, 3) float64
            FE node reference positions (m).
        fe_conn : (ne, 8) int
            Hexahedra, VTK node order (see arlequin/fe/hex8.py).
        overlap_elements : (k,) int
            Elements of V_g (ids into ``fe_conn``), no repeats.
        sph_X : (np, 3) float64
            Particle reference positions (m).
        sph_h : float
            Smoothing length (m) of the reference kernel used for the MLS.
        sph_kernel : str
            Kernel name in arlequin.sph.kernels.KERNELS.
        m_fe, m_sph : (nn,), (np,) float64
            Lumped, weighted masses (kg); must be > 0 on the nodes and particles the constraint
            touches.
        fixed_fe, fixed_sph : (nn, 3), (np, 3) bool
            Fixed (or prescribed-velocity) components: they get no correction (minv = 0).
        gauss_order : int, optional
            Gauss points per direction on each overlap hexahedron (>= 1); default
            :func:`auto_gauss_order`.
        operator : {"l2", "h1"}
            Coupling bilinear form. ``l2`` (METHOD.md §3, the paper's):
            C(lambda, u) = int_Vg lambda . u dV0. ``h1``:
            C(lambda, u) = int_Vg (lambda . u + l^2 grad lambda : grad u) dV0, which adds
            l^2 int grad N_a . grad N_b to L_FE and l^2 int grad N_a . grad M_j to L_SPH
            (Guidault & Belytschko, On the L2 and the H1 couplings for an overlapping domain
            decomposition method using Lagrange multipliers, IJNME 70 (2007) 322-350). The
            gradient term makes the FE nodal values of the overlap follow the SPH field's
            slope instead of its local mean, which is what reflects a wave at the overlap's
            edge (benchmarks/overlap_pulse.md).
        length : float, optional
            l (m) of the ``h1`` form; default the element size of the overlap (its longest
            hexahedron edge).

        Raises
        ------
        MLSError
            A Gauss point where the MLS moment matrix is singular; its ``point_index`` is the
            flattened Gauss point index, ``element`` the FE element id and ``point`` its position.
        CouplingError
            Inverted overlap element, non-positive mass on a touched node or particle, or B
            singular after dropping the rows with no free component.
        ValueError
            Bad shapes or arguments.
        """
        fe_X = np.ascontiguousarray(fe_X, dtype=np.float64)
        sph_X = np.ascontiguousarray(sph_X, dtype=np.float64)
        fe_conn = np.asarray(fe_conn)
        overlap = np.asarray(overlap_elements, dtype=np.int64).ravel()
        m_fe = np.asarray(m_fe, dtype=np.float64)
        m_sph = np.asarray(m_sph, dtype=np.float64)
        fixed_fe = np.asarray(fixed_fe, dtype=bool)
        fixed_sph = np.asarray(fixed_sph, dtype=bool)
        nn, npart = fe_X.shape[0], sph_X.shape[0]
        _check_shape("fe_X", fe_X, (nn, 3))
        _check_shape("sph_X", sph_X, (npart, 3))
        _check_shape("fe_conn", fe_conn, (fe_conn.shape[0], 8))
        _check_shape("m_fe", m_fe, (nn,))
        _check_shape("m_sph", m_sph, (npart,))
        _check_shape("fixed_fe", fixed_fe, (nn, 3))
        _check_shape("fixed_sph", fixed_sph, (npart, 3))
        if not np.issubdtype(fe_conn.dtype, np.integer):
            raise ValueError(f"fe_conn must be integer, got {fe_conn.dtype}")
        if overlap.size == 0:
            raise ValueError("overlap_elements is empty")
        if overlap.min() < 0 or overlap.max() >= fe_conn.shape[0]:
            raise ValueError("overlap_elements holds ids outside fe_conn")
        if np.unique(overlap).size != overlap.size:
            raise ValueError("overlap_elements holds repeated ids")
        if fe_conn.size and (fe_conn.min() < 0 or fe_conn.max() >= nn):
            raise ValueError("fe_conn holds node ids outside fe_X")
        if sph_kernel not in KERNELS:
            raise ValueError(f"unknown kernel {sph_kernel!r}; known: {sorted(KERNELS)}")
        if not (np.isfinite(sph_h) and sph_h > 0.0):
            raise ValueError(f"sph_h must be > 0, got {sph_h}")
        support = KERNELS[sph_kernel][2] * float(sph_h)
        if operator not in ("l2", "h1"):
            raise ValueError(f"operator must be l2 or h1, got {operator!r}")
        if length is not None and not (operator == "h1" and np.isfinite(length) and length > 0.0):
            raise ValueError(f"length must be > 0 and given with operator h1 only, got {length!r}")

        conn_o = fe_conn[overlap].astype(np.int64)  # (k, 8)
        k = conn_o.shape[0]
        order, size, spacing = auto_gauss_order(fe_X, conn_o, sph_X, support)
        if gauss_order is not None:
            if int(gauss_order) != gauss_order or gauss_order < 1:
                raise ValueError(f"gauss_order must be an integer >= 1, got {gauss_order}")
            order = int(gauss_order)

        # Isoparametric Gauss points of the overlap hexahedra.
        xi, wq = gauss_rule(order)
        N = shape_functions(xi)  # (ng, 8)
        dN = shape_gradients(xi)  # (ng, 8, 3)
        ng = N.shape[0]
        Xe = fe_X[conn_o]  # (k, 8, 3)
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

        fe_nodes = np.unique(conn_o)
        nlam = fe_nodes.shape[0]
        row_of = np.searchsorted(fe_nodes, conn_o)  # (k, 8)
        gp = np.arange(k * ng, dtype=np.int64)
        # P[a, g] = w_g detJ_g N_a(xi_g): the quadrature of "N_a times a field at Gauss points".
        P = sp.csr_matrix(
            (
                (wdet.reshape(k, ng)[:, :, None] * N[None, :, :]).ravel(),
                (np.broadcast_to(row_of[:, None, :], (k, ng, 8)).ravel(), np.repeat(gp, 8)),
            ),
            shape=(nlam, k * ng),
        )
        # Q[g, b] = N_b(xi_g): FE interpolation at the Gauss points.
        Q = sp.csr_matrix(
            (
                np.broadcast_to(N[None, :, :], (k, ng, 8)).ravel(),
                (np.repeat(gp, 8), np.broadcast_to(conn_o[:, None, :], (k, ng, 8)).ravel()),
            ),
            shape=(k * ng, nn),
        )
        try:
            M = mls_shape_functions(Xg, sph_X, float(sph_h), sph_kernel, gradients=operator == "h1")
        except MLSError as err:
            e, g = divmod(err.point_index, ng)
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

        ell = 0.0
        if operator == "h1":
            M, dM = M
            ell = size if length is None else float(length)
            L_fe, L_sph = _h1_operators(P, Q, M, dM, dN, J, wdet, row_of, conn_o, ell, nn)
        else:
            L_fe = (P @ Q).tocsr()
            L_sph = (P @ M).tocsr()
        for L in (L_fe, L_sph):
            L.sum_duplicates()
            L.eliminate_zeros()
            L.sort_indices()
        sph_particles = np.unique(L_sph.indices).astype(np.int64)

        mf = m_fe[fe_nodes]
        ms = m_sph[sph_particles]
        minvs = []
        for name, m, ids, fixed in (
            ("FE node", mf, fe_nodes, fixed_fe[fe_nodes]),
            ("SPH particle", ms, sph_particles, fixed_sph[sph_particles]),
        ):
            # A mass is needed only where some component is free.
            good = np.isfinite(m) & (m > 0.0)
            badm = ~good & ~fixed.all(axis=1)
            if badm.any():
                i = int(np.flatnonzero(badm)[0])
                raise CouplingError(
                    f"{name} {int(ids[i])} of the overlap has mass {m[i]:.6g} kg; must be > 0"
                )
            inv = np.divide(1.0, m, out=np.zeros_like(m), where=good)
            minvs.append(np.where(fixed, 0.0, inv[:, None]))
        minv_fe, minv_sph = minvs

        Lf = L_fe[:, fe_nodes].tocsr()
        Ls = L_sph[:, sph_particles].tocsr()
        factors = []
        seen = {}
        for c in range(3):
            key = (minv_fe[:, c].tobytes(), minv_sph[:, c].tobytes())
            if key in seen:
                factors[seen[key]].comps = factors[seen[key]].comps + (c,)
                continue
            seen[key] = len(factors)
            factors.append(_factor_B(Lf, Ls, minv_fe[:, c], minv_sph[:, c], (c,)))
        for f in factors:
            f.comps = np.array(f.comps, dtype=np.int64)

        return cls(
            L_fe_full=L_fe,
            L_sph_full=L_sph,
            fe_nodes=fe_nodes,
            sph_particles=sph_particles,
            minv_fe=np.ascontiguousarray(minv_fe),
            minv_sph=np.ascontiguousarray(minv_sph),
            factors=factors,
            gauss_order=order,
            element_size=size,
            particle_spacing=spacing,
            operator=operator,
            length=ell,
            overlap_volume=float(wdet.sum()),
        )

    # --------------------------------------------------------------- per step
    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        """x with B_k x_k = rhs_k per component on the active rows, 0 on dropped rows."""
        # SuperLU returns Fortran order; the kernels take C order (one compiled layout).
        if self._single:
            return np.ascontiguousarray(self._factors[0].lu.solve(rhs))
        x = np.zeros_like(rhs)
        for f in self._factors:
            if f.rows is None:
                x[:, f.comps] = f.lu.solve(np.ascontiguousarray(rhs[:, f.comps]))
            elif f.n_active:
                ix = np.ix_(f.rows, f.comps)
                x[ix] = f.lu.solve(np.ascontiguousarray(rhs[ix]))
        return x

    def _check(self, name: str, x: np.ndarray, n: int) -> None:
        # The kernels do no bounds checks: refuse what they cannot index safely.
        if x.shape != (n, 3) or x.dtype != np.float64 or not x.flags.c_contiguous:
            raise ValueError(
                f"{name} must be a C-contiguous float64 array of shape {(n, 3)}, "
                f"got {x.dtype} {x.shape}"
            )

    def _rows(self, v_fe, v_sph, a_fe, a_sph, inv_dt) -> None:
        """self._r = L_FE v - L_SPH v, self._w = -(L_FE a - L_SPH a) - r inv_dt."""
        self._check("v_fe", v_fe, self._nn)
        self._check("v_sph", v_sph, self._np)
        self._check("a_fe", a_fe, self._nn)
        self._check("a_sph", a_sph, self._np)
        self._rows_kernel(
            self._f_ptr, self._f_ind, self._f_val, self._s_ptr, self._s_ind, self._s_val,
            v_fe, v_sph, a_fe, a_sph, inv_dt, self._r, self._w,
        )  # fmt: skip

    def _residual(self, v_fe: np.ndarray, v_sph: np.ndarray) -> np.ndarray:
        """r = L_FE v_FE - L_SPH v_SPH, (n_lambda, 3), a fresh array."""
        self._rows(v_fe, v_sph, v_fe, v_sph, 0.0)
        return self._r.copy()

    def _apply(self, lam: np.ndarray, x_fe: np.ndarray, x_sph: np.ndarray) -> None:
        """x_FE += minv_FE L_FE^T lam, x_SPH -= minv_SPH L_SPH^T lam (free components only)."""
        self._scatter_kernel(
            self._ft_ptr, self._ft_ind, self._ft_val, self._fe_nodes, self._minv_fe, lam, 1.0, x_fe
        )
        self._scatter_kernel(
            self._st_ptr, self._st_ind, self._st_val, self._sph, self._minv_sph, lam, -1.0, x_sph
        )

    def correct(
        self,
        a_fe: np.ndarray,
        a_sph: np.ndarray,
        v_fe: np.ndarray,
        v_sph: np.ndarray,
        dt: float,
    ) -> None:
        """Add the coupling accelerations to the free ones, in place (METHOD.md §5, step 4-5).

        B lambda = -(L_FE a*_FE - L_SPH a*_SPH) - r/dt, r = L_FE v_FE - L_SPH v_SPH;
        a_FE += minv_FE L_FE^T lambda, a_SPH -= minv_SPH L_SPH^T lambda.

        Parameters
        ----------
        a_fe, a_sph : (nn, 3), (np, 3) float64, C-contiguous
            Free accelerations a* (m/s^2) on entry, corrected on exit. Fixed components must hold
            their prescribed acceleration (0 for a fixed one); they are not changed.
        v_fe, v_sph : (nn, 3), (np, 3) float64, C-contiguous
            Current half-step velocities v^{n-1/2} (m/s), so that v + dt a meets the constraint.
        dt : float
            Time step (s), > 0.
        """
        self._rows(v_fe, v_sph, a_fe, a_sph, 1.0 / dt)
        self.last_residual = float(np.abs(self._r).max())
        lam = self._solve(self._w)
        # power of the coupling forces over the step that produced v (trapezoid in lambda):
        # (lambda^{n-1} + lambda^n)/2 . r(v^{n-1/2}); dt times this is the step's coupling work
        self.last_power = 0.5 * float(np.sum((self.last_multipliers + lam) * self._r))
        self.last_multipliers = lam
        self._apply(lam, a_fe, a_sph)

    # ------------------------------------------------------------ diagnostics
    def velocity_residual(self, v_fe: np.ndarray, v_sph: np.ndarray) -> float:
        """max over rows and components of |L_FE v_FE - L_SPH v_SPH| (m^4/s)."""
        return float(np.abs(self._residual(v_fe, v_sph)).max())

    def project_velocities(self, v_fe: np.ndarray, v_sph: np.ndarray) -> None:
        """Make the velocities compatible, in place (METHOD.md §5, initial conditions).

        The change of least kinetic energy sum m |dv|^2 / 2 (fixed components kept) with
        L_FE v_FE = L_SPH v_SPH: B mu = -r, v_FE += minv_FE L_FE^T mu, v_SPH -= minv_SPH L_SPH^T mu.
        """
        self._rows(v_fe, v_sph, v_fe, v_sph, 0.0)  # self._w = -r
        mu = self._solve(self._w)
        self._apply(mu, v_fe, v_sph)

    def coupling_power(self, v_fe: np.ndarray, v_sph: np.ndarray) -> float:
        """Power of the last coupling forces on the given velocities (W).

        P_c = v_FE . L_FE^T lambda - v_SPH . L_SPH^T lambda = sum lambda . (L_FE v_FE - L_SPH v_SPH),
        with lambda = :attr:`last_multipliers`; dt P_c is the coupling work of a step, ~0 when
        the constraint holds.
        """
        return float(np.sum(self.last_multipliers * self._residual(v_fe, v_sph)))

    # ------------------------------------------------------------- properties
    @property
    def n_multipliers(self) -> int:
        """Number of multiplier rows n_lambda (FE nodes of the overlap elements)."""
        return int(self._fe_nodes.shape[0])

    @property
    def gauss_order(self) -> int:
        """Gauss points per direction used on each overlap hexahedron."""
        return self._gauss_order

    @property
    def L_fe(self) -> sp.csr_matrix:
        """L_FE (n_lambda, nn) CSR, m^3."""
        return self._L_fe_full

    @property
    def L_sph(self) -> sp.csr_matrix:
        """L_SPH (n_lambda, np) CSR, m^3."""
        return self._L_sph_full

    @property
    def fe_nodes(self) -> np.ndarray:
        """(n_lambda,) FE node ids of the multiplier rows, sorted."""
        return self._fe_nodes

    @property
    def sph_particles(self) -> np.ndarray:
        """Ids of the particles with a non-zero L_SPH column, sorted."""
        return self._sph

    @property
    def n_factorisations(self) -> int:
        """Number of distinct factorised B_k (1 when the three components share the fixity)."""
        return len(self._factors)

    @property
    def active(self) -> np.ndarray:
        """(n_lambda, 3) bool: multiplier rows kept per component (False: dropped, lambda = 0)."""
        act = np.zeros((self.n_multipliers, 3), dtype=bool)
        for f in self._factors:
            if f.rows is None:
                act[:, f.comps] = True
            else:
                act[np.ix_(f.rows, f.comps)] = True
        return act

    @property
    def b_rcond(self) -> float:
        """Smallest lambda_min/lambda_max of the Jacobi-scaled B_k (nan where not checked)."""
        r = np.array([f.rcond for f in self._factors])
        return float(np.nanmin(r)) if np.isfinite(r).any() else float("nan")


def _h1_operators(P, Q, M, dM, dN, J, wdet, row_of, conn_o, ell, nn):
    """L_FE and L_SPH of the h1 form: the L2 parts plus l^2 int grad N_a . grad (N_b | M_j).

    ``P`` (n_lambda, n_gauss) quadrature of N_a, ``Q`` (n_gauss, nn) FE values, ``M``
    (n_gauss, np) MLS values and ``dM`` its three gradient components; ``dN`` (ng, 8, 3)
    reference shape gradients, ``J`` (k, ng, 3, 3) Jacobians dx/dxi, ``wdet`` (k*ng,) weights.
    """
    k, ng = J.shape[0], J.shape[1]
    dNdX = np.einsum("gak,egki->egai", dN, np.linalg.inv(J))  # (k, ng, 8, 3), 1/m
    gp = np.arange(k * ng, dtype=np.int64)
    rows = np.broadcast_to(row_of[:, None, :], (k, ng, 8)).ravel()
    cols_g = np.repeat(gp, 8)
    cols_n = np.broadcast_to(conn_o[:, None, :], (k, ng, 8)).ravel()
    L_fe = P @ Q
    L_sph = P @ M
    for c in range(3):
        g = dNdX[:, :, :, c]
        Pc = sp.csr_matrix(((wdet.reshape(k, ng)[:, :, None] * g).ravel(), (rows, cols_g)), shape=P.shape)
        Gc = sp.csr_matrix((g.ravel(), (cols_g, cols_n)), shape=(k * ng, nn))
        L_fe = L_fe + ell**2 * (Pc @ Gc)
        L_sph = L_sph + ell**2 * (Pc @ dM[c])
    return L_fe.tocsr(), L_sph.tocsr()


def _check_shape(name: str, a: np.ndarray, shape: tuple[int, ...]) -> None:
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")


def _factor_B(Lf, Ls, minv_f, minv_s, comps) -> _Factor:
    """Factorise B = Lf diag(minv_f) Lf^T + Ls diag(minv_s) Ls^T on its non-zero rows."""
    B = (Lf @ sp.diags(minv_f) @ Lf.T + Ls @ sp.diags(minv_s) @ Ls.T).tocsc()
    diag = B.diagonal()
    # B is positive semi-definite: a zero diagonal entry means a zero row (no free component).
    act = diag > 0.0
    n_act = int(act.sum())
    rows = None if n_act == B.shape[0] else np.flatnonzero(act)
    if n_act == 0:
        return _Factor(comps, rows, None, 0, float("nan"))
    if rows is not None:
        B = B[rows][:, rows].tocsc()
    rcond = float("nan")
    if n_act <= _DENSE_CHECK_MAX:
        s = 1.0 / np.sqrt(diag[act])
        ev = np.linalg.eigvalsh(s[:, None] * B.toarray() * s[None, :])
        rcond = float(ev[0] / ev[-1])
        if not rcond >= B_RCOND_MIN:
            raise CouplingError(
                f"coupling matrix B (component {comps[0]}) is singular: rcond {rcond:.3g}; "
                "the particles are too coarse for the overlap mesh, or fixed components leave "
                "multiplier rows dependent"
            )
    try:
        lu = spla.splu(
            B,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError as err:  # exactly singular
        raise CouplingError(f"coupling matrix B (component {comps[0]}) is singular: {err}") from err
    return _Factor(comps, rows, lu, n_act, rcond)


def _csr_arrays(M) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indptr int64, indices int64, data float64) of M as canonical CSR."""
    M = sp.csr_matrix(M)
    M.sum_duplicates()
    M.sort_indices()
    return (
        M.indptr.astype(np.int64),
        M.indices.astype(np.int64),
        np.ascontiguousarray(M.data, dtype=np.float64),
    )


#: nnz of L_SPH from which the per-step kernels run in parallel. Below it a call is ~100 us of
#: work: a parallel launch gained at most 1.5-2x on 2 idle cores and cost 3-10x whenever another
#: process held a core; above it the work (~1 ms and more) hides the launch.
PARALLEL_NNZ = 250_000


@njit(cache=True, inline="always")
def _constraint_row(
    i, f_ptr, f_ind, f_val, s_ptr, s_ind, s_val, v_fe, v_sph, a_fe, a_sph, inv_dt, r, w
):
    """Row i (fixed summation order, one writer per row):

    r_ik = (L_FE v_FE)_ik - (L_SPH v_SPH)_ik,
    w_ik = -((L_FE a_FE)_ik - (L_SPH a_SPH)_ik) - r_ik inv_dt.
    """
    fv0 = fv1 = fv2 = fa0 = fa1 = fa2 = 0.0
    for p in range(f_ptr[i], f_ptr[i + 1]):
        b = f_ind[p]
        L = f_val[p]
        fv0 += L * v_fe[b, 0]
        fv1 += L * v_fe[b, 1]
        fv2 += L * v_fe[b, 2]
        fa0 += L * a_fe[b, 0]
        fa1 += L * a_fe[b, 1]
        fa2 += L * a_fe[b, 2]
    sv0 = sv1 = sv2 = sa0 = sa1 = sa2 = 0.0
    for p in range(s_ptr[i], s_ptr[i + 1]):
        j = s_ind[p]
        L = s_val[p]
        sv0 += L * v_sph[j, 0]
        sv1 += L * v_sph[j, 1]
        sv2 += L * v_sph[j, 2]
        sa0 += L * a_sph[j, 0]
        sa1 += L * a_sph[j, 1]
        sa2 += L * a_sph[j, 2]
    r0 = fv0 - sv0
    r1 = fv1 - sv1
    r2 = fv2 - sv2
    r[i, 0] = r0
    r[i, 1] = r1
    r[i, 2] = r2
    w[i, 0] = -(fa0 - sa0) - r0 * inv_dt
    w[i, 1] = -(fa1 - sa1) - r1 * inv_dt
    w[i, 2] = -(fa2 - sa2) - r2 * inv_dt


@njit(cache=True)
def _constraint_rows(
    f_ptr, f_ind, f_val, s_ptr, s_ind, s_val, v_fe, v_sph, a_fe, a_sph, inv_dt, r, w
):
    """r = L_FE v_FE - L_SPH v_SPH and w = -(L_FE a_FE - L_SPH a_SPH) - r inv_dt, serial."""
    for i in range(r.shape[0]):
        _constraint_row(
            i, f_ptr, f_ind, f_val, s_ptr, s_ind, s_val, v_fe, v_sph, a_fe, a_sph, inv_dt, r, w
        )


@njit(cache=True, parallel=True)
def _constraint_rows_parallel(
    f_ptr, f_ind, f_val, s_ptr, s_ind, s_val, v_fe, v_sph, a_fe, a_sph, inv_dt, r, w
):
    """As :func:`_constraint_rows`, rows in parallel (bit-for-bit the same result)."""
    for i in prange(r.shape[0]):
        _constraint_row(
            i, f_ptr, f_ind, f_val, s_ptr, s_ind, s_val, v_fe, v_sph, a_fe, a_sph, inv_dt, r, w
        )


@njit(cache=True, inline="always")
def _scatter_row(c, t_ptr, t_ind, t_val, ids, minv, lam, sign, x):
    """x[ids[c], k] += sign minv[c, k] (L^T lam)_ck for the free components (minv != 0).

    Row c of the transpose L^T belongs to one node or particle ids[c] (ids unique): one writer
    per output; fixed components (minv = 0) are left bit-for-bit.
    """
    s0 = s1 = s2 = 0.0
    for p in range(t_ptr[c], t_ptr[c + 1]):
        i = t_ind[p]
        L = t_val[p]
        s0 += L * lam[i, 0]
        s1 += L * lam[i, 1]
        s2 += L * lam[i, 2]
    g = ids[c]
    if minv[c, 0] != 0.0:
        x[g, 0] += sign * minv[c, 0] * s0
    if minv[c, 1] != 0.0:
        x[g, 1] += sign * minv[c, 1] * s1
    if minv[c, 2] != 0.0:
        x[g, 2] += sign * minv[c, 2] * s2


@njit(cache=True)
def _scatter_correction(t_ptr, t_ind, t_val, ids, minv, lam, sign, x):
    """x[ids] += sign minv L^T lam on the free components, serial."""
    for c in range(ids.shape[0]):
        _scatter_row(c, t_ptr, t_ind, t_val, ids, minv, lam, sign, x)


@njit(cache=True, parallel=True)
def _scatter_correction_parallel(t_ptr, t_ind, t_val, ids, minv, lam, sign, x):
    """As :func:`_scatter_correction`, outputs in parallel (bit-for-bit the same result)."""
    for c in prange(ids.shape[0]):
        _scatter_row(c, t_ptr, t_ind, t_val, ids, minv, lam, sign, x)
