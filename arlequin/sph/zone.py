"""The total-Lagrangian SPH zone: particle state arrays and the per-step force evaluation.

Formulation: Rabczuk, Belytschko & Xiao (2004), with the corrected kernel gradient, a variational
form of Ganzenmueller's (2015) hourglass control and Monaghan's artificial viscosity. The
equations and sign conventions are in :mod:`arlequin.sph.forces` (METHOD.md sections 5-6).
:class:`SPHZone` implements the zone interface :class:`arlequin.model.zone.ZonePhysics`.

Defaults, and why (measured in benchmarks/sph_defaults.md)
-----------------------------------------------------------
* kernel ``cubic_spline`` with h = 1.0 x spacing (:data:`DEFAULT_KERNEL`,
  :data:`DEFAULT_SMOOTHING`). With h = s the support 2h holds the 26 neighbours of the
  3 x 3 x 3 lattice stencil; a box corner keeps 7 and its moment matrix M_i stays well
  conditioned. It is both the most accurate and the cheapest choice on the Table 1 bar (a wider
  support adds neighbours and dispersion). Along a lattice axis the h = s stencil is the central
  difference whatever the kernel, so Wendland C2 gives the same timing with a smaller step.
* valid smoothing range h / s in :data:`SMOOTHING_RANGE` = [0.75, 2.0]: at h/s <= 1/sqrt(2)
  only the 6 face neighbours are left, too few for a robust correction and with many more
  zero-energy modes; above 2 the cost and the dispersion error grow with no gain in accuracy.
* hourglass coefficient c_hg = :data:`DEFAULT_HOURGLASS` = 1.0. The checkerboard mode, which
  the corrected gradient cannot see, then oscillates (below the top of the elastic spectrum)
  instead of drifting freely. The penalty vanishes for linear fields, and for a long wave k n it
  adds c_hg E/(lambda + 2 mu) V sum_d w_d (n.d)^4/|d|^2 k^2/4 to (w / c_d k)^2 (see
  :func:`arlequin.sph.spectrum.lattice_dispersion`): it partly cancels the lag of the stencil
  (phase velocity 1 - (ks)^2/6 for c_hg = 0 along an axis), at the price of a few % of the
  stable step (benchmarks/sph_hourglass.md for the bar). k_ij uses the material's (undamaged)
  Young's modulus: a damaged particle keeps its hourglass stiffness until its bonds are removed.
* artificial viscosity (q1, q2) = :data:`DEFAULT_VISCOSITY` = (0.06, 1.5), the magnitudes of the
  usual linear and quadratic bulk-viscosity defaults of explicit shock codes. The linear term
  slightly damps a smooth pulse and does nothing for timing; the quadratic term only acts in
  strong compression (impact).
Every coefficient set to 0 switches its term off.

Stable time step
----------------
``stable_dt(u, v) = factor * h / (c_d + max|v|)`` where ``factor`` is *measured*, not guessed: on
a lattice block of the zone's kernel, h / s, hourglass coefficient and Poisson ratio (with its
free faces, edges and corners) the linearised stiffness K and the viscous matrix C are
assembled and
    dt_crit = min_k (2 / w_k) (sqrt(1 + xi_k^2) - xi_k),  xi_k = phi_k^T C phi_k / (2 w_k)
over the eigenpairs (w_k^2, phi_k) of M^-1 K (the central-difference limit with damping,
Belytschko, Liu & Moran 2000, section 6.3), see :func:`arlequin.sph.spectrum.dt_spectrum`; the
factors are tabulated in benchmarks/sph_defaults.md. The hourglass penalty and the viscosity
lower the step (the quadratic viscosity term grows with |v|, on top of the c_d + |v|
denominator). Checked in the tests: a block of another shape is stable for 300 steps just under
this step and blows up just above it. The lattice block stands for a zone cut from a cubic
lattice (s = median(V)^(1/3)); a zone whose particles are irregular should check its step in a
run.
"""

from __future__ import annotations

import numpy as np

from arlequin.materials.base import Material
from arlequin.model.zone import copy_into
from arlequin.sph import forces
from arlequin.sph.kernels import KERNEL_IDS, KERNELS
from arlequin.sph.neighbours import SUPPORT_SHRINK, NeighbourList
from arlequin.sph.spectrum import dt_spectrum

#: default smoothing kernel
DEFAULT_KERNEL = "cubic_spline"
#: default h / spacing
DEFAULT_SMOOTHING = 1.0
#: accepted h / spacing (see the module docstring)
SMOOTHING_RANGE = (0.75, 2.0)
#: default hourglass coefficient c_hg (dimensionless; 0 = off)
DEFAULT_HOURGLASS = 1.0
#: default artificial viscosity (linear q1, quadratic q2) (dimensionless; 0 = off)
DEFAULT_VISCOSITY = (0.06, 1.5)
#: a particle needs at least this many neighbours (3 non-coplanar ones span 3D)
MIN_NEIGHBOURS = 3
#: smallest accepted eigenvalue of the (dimensionless) moment matrix M_i; it is 1 in the
#: interior of a lattice (normalised kernel) and 0.30 at a box corner for h = s
MIN_MOMENT_EIGENVALUE = 1e-3
#: relative eigenvalue cut-off of the pseudo-inverse used after bonds are removed
_PINV_RTOL = 1e-8


class SPHError(ValueError):
    """A particle set that the SPH zone cannot discretise (too few neighbours, singular M_i)."""


def _moment_inverse(M: np.ndarray, rtol: float = _PINV_RTOL) -> np.ndarray:
    """Pseudo-inverse of symmetric positive semi-definite 3x3 matrices M (k, 3, 3).

    Equal to the inverse for a regular M. After bond removal a particle may keep neighbours in
    a plane or on a line only; the pseudo-inverse then reproduces F exactly in the span of its
    bonds (a particle with one bond gets a_p = X_ij / |X_ij|^2) and leaves the rest of F = I.
    """
    if M.shape[0] == 0:
        return M.copy()
    w, Q = np.linalg.eigh(M)
    wmax = w[:, -1:]
    inv = np.where(w > rtol * wmax, 1.0 / np.where(w > 0.0, w, 1.0), 0.0)
    inv[wmax[:, 0] <= 0.0] = 0.0
    return np.einsum("kab,kb,kcb->kac", Q, inv, Q)


def check_particles(
    X: np.ndarray,
    volume: np.ndarray,
    h: float,
    kernel: str = DEFAULT_KERNEL,
    min_neighbours: int = MIN_NEIGHBOURS,
    min_eigenvalue: float = MIN_MOMENT_EIGENVALUE,
):
    """Check that every particle can carry a corrected gradient; raise :class:`SPHError` if not.

    Returns ``(neighbours, M, counts, r, w, dw)``: the :class:`NeighbourList`, the moment matrices
    M_i (n, 3, 3) (dimensionless), the neighbour counts (n,) and the per-pair reference distance
    (m), kernel value (1/m^3) and kernel derivative (1/m^4). Deck-independent: usable to validate a
    particle set before a run.
    """
    X = np.ascontiguousarray(X, dtype=np.float64)
    volume = np.ascontiguousarray(volume, dtype=np.float64)
    n = X.shape[0]
    if X.ndim != 2 or X.shape[1] != 3:
        raise SPHError(f"positions must have shape (n, 3), got {X.shape}")
    if volume.shape != (n,):
        raise SPHError(f"volume must have shape ({n},), got {volume.shape}")
    if n == 0:
        raise SPHError("the SPH zone has no particle")
    if np.any(volume <= 0.0):
        i = int(np.nonzero(volume <= 0.0)[0][0])
        raise SPHError(f"particle {i} has a non-positive volume {volume[i]}")
    if kernel not in KERNELS:
        raise SPHError(f"unknown kernel {kernel!r}; known: {sorted(KERNELS)}")
    if not h > 0.0:
        raise SPHError(f"smoothing length must be > 0, got {h!r}")
    support = KERNELS[kernel][2]
    nl = NeighbourList.build(X, support * h * (1.0 - SUPPORT_SHRINK))
    counts = np.diff(nl.ptr)
    few = np.nonzero(counts < min_neighbours)[0]
    if few.size:
        i = int(few[0])
        raise SPHError(
            f"particle {i} at X = {X[i].tolist()} has {int(counts[i])} neighbours within "
            f"{support} h = {support * h:.6g} m (needs >= {min_neighbours})"
            + (f"; {few.size} particles are in this case" if few.size > 1 else "")
        )
    r = np.empty(nl.nnz)
    wv = np.empty(nl.nnz)
    dw = np.empty(nl.nnz)
    forces.pair_geometry(nl.ptr, nl.idx, X, float(h), KERNEL_IDS[kernel], r, wv, dw)
    if np.any(r <= 0.0):
        p = int(np.nonzero(r <= 0.0)[0][0])
        raise SPHError(f"particles {int(nl.row[p])} and {int(nl.idx[p])} coincide")
    M = np.empty((n, 3, 3))
    rows = np.arange(n, dtype=np.int64)
    forces.moment_matrices(nl.ptr, nl.idx, nl.active, X, volume, r, dw, rows, M)
    lam_min = np.linalg.eigvalsh(M)[:, 0]
    bad = np.nonzero(~(lam_min >= min_eigenvalue))[0]
    if bad.size:
        i = int(bad[np.argmin(lam_min[bad])])
        raise SPHError(
            f"particle {i} at X = {X[i].tolist()} with {int(counts[i])} neighbours has a singular "
            f"correction matrix (smallest eigenvalue of M_i {lam_min[i]:.3g}, needs >= "
            f"{min_eigenvalue:g}; its neighbours are too few or nearly coplanar)"
            + (f"; {bad.size} particles are in this case" if bad.size > 1 else "")
        )
    return nl, M, counts, r, wv, dw


class SPHZone:
    """Total-Lagrangian SPH particles as a struct of arrays.

    Attributes (n particles, nnz neighbour pairs; SI units)
    ----------
    X : (n, 3) reference positions (m)
    volume : (n,) reference volumes V (m^3)
    weight : (n,) Arlequin weight alpha (-) on mass, stress and external force
    mass : (n,) lumped mass alpha rho0 V (kg)
    h : smoothing length (m);  kernel : kernel name;  material : :class:`Material`
    hourglass : c_hg (-);  viscosity : (q1, q2) (-)
    neighbours : :class:`NeighbourList` (ptr, idx, rev, active)
    L : (n, 3, 3) correction matrices (-);  gsum : (n, 3) sum_j V_j g_ij (1/m)
    grad : (nnz, 3) a_p = V_j g_ij (1/m);  grad_rev : (nnz, 3) b_p = a[rev] (1/m)
    k_hg, k_hg_rev : (nnz,) hourglass pair stiffness k_ij and k_ji (N/m)
    c_visc : (nnz,) viscous pair coefficient (kg/m^2)
    F, H, P : (n, 3, 3) deformation gradient, F - I, PK1 stress (Pa, unweighted)
    psi : (n,) stored energy density (J/m^3);  state : (n, s) material history
    e_hg : (n,) hourglass energy of each particle's stencil (J)
    f_viscous : (n, 3) viscous part of the last f_int (N);  f_hourglass : None (variational)
    """

    #: what one point of the zone is called in messages (zone interface)
    point_name = "particle"

    def __init__(self, X, volume, h, kernel, material, weight, hourglass, viscosity,
                 neighbours, M, r, wv, dw):  # fmt: skip
        n = X.shape[0]
        self.X = X
        self.volume = volume
        self.weight = weight
        self.h = float(h)
        self.kernel = kernel
        self.material = material
        self.hourglass = float(hourglass)
        self.viscosity = (float(viscosity[0]), float(viscosity[1]))
        self.neighbours = neighbours
        self.mass = weight * material.density * volume
        self.alpha_volume = weight * volume
        self.sound_speed = material.dilatational_wave_speed
        self.spacing = float(np.median(volume) ** (1.0 / 3.0))
        self._r, self._dw = r, dw
        nl = neighbours
        self.L = _moment_inverse(M)
        self.grad = np.zeros((nl.nnz, 3))
        self.gsum = np.zeros((n, 3))
        rows = np.arange(n, dtype=np.int64)
        forces.corrected_gradients(
            nl.ptr, nl.idx, nl.active, X, volume, r, dw, self.L, rows, self.grad, self.gsum
        )
        self.grad_rev = np.ascontiguousarray(self.grad[nl.rev])
        i, j = nl.row, nl.idx
        self.k_hg = np.ascontiguousarray(
            self.hourglass * material.young * weight[i] * volume[i] * volume[j] * wv / r**2
        )
        self.k_hg_rev = np.ascontiguousarray(self.k_hg[nl.rev])
        self.c_visc = np.ascontiguousarray(
            material.density * 0.5 * (weight[i] + weight[j]) * volume[i] * volume[j]
            * np.abs(dw) / r
        )  # fmt: skip
        self.F = np.zeros((n, 3, 3))
        self.F[:, 0, 0] = self.F[:, 1, 1] = self.F[:, 2, 2] = 1.0
        self.H = np.zeros((n, 3, 3))
        self.P = np.zeros((n, 3, 3))
        self.Q = np.zeros((n, 3, 3))
        self.T = np.zeros((n, 3, 3))
        self.psi = np.zeros(n)
        self.e_hg = np.zeros(n)
        self.state = material.initial_state(n)
        self.f_viscous = np.zeros((n, 3))
        #: the hourglass control is variational (stored energy): no separate dissipative force
        self.f_hourglass = None
        self._dt_spectrum = None

    @classmethod
    def build(
        cls,
        X: np.ndarray,
        volume: np.ndarray,
        h: float,
        kernel: str,
        material: Material,
        weight: np.ndarray,
        hourglass: float = DEFAULT_HOURGLASS,
        viscosity: tuple[float, float] = DEFAULT_VISCOSITY,
        *,
        min_neighbours: int = MIN_NEIGHBOURS,
        min_eigenvalue: float = MIN_MOMENT_EIGENVALUE,
    ) -> SPHZone:
        """Neighbour search, correction matrices and pair coefficients, once.

        Parameters
        ----------
        X : (n, 3) reference positions (m);  volume : (n,) volumes (m^3)
        h : smoothing length (m) (:data:`DEFAULT_SMOOTHING` x spacing by default in decks)
        kernel : name in :data:`arlequin.sph.kernels.KERNELS`
        material : :class:`Material`;  weight : (n,) Arlequin weight alpha in (0, 1]
        hourglass : c_hg >= 0;  viscosity : (q1, q2) >= 0

        Raises
        ------
        SPHError
            A particle with fewer than ``min_neighbours`` neighbours or with a singular moment
            matrix (the message names the particle and its neighbour count), or bad arguments.
        """
        X = np.ascontiguousarray(X, dtype=np.float64)
        volume = np.ascontiguousarray(volume, dtype=np.float64)
        weight = np.ascontiguousarray(np.broadcast_to(np.asarray(weight, float), volume.shape))
        if np.any(~(weight > 0.0)) or np.any(weight > 1.0):
            i = int(np.nonzero(~((weight > 0.0) & (weight <= 1.0)))[0][0])
            raise SPHError(f"particle {i} has weight {weight[i]}, must be in (0, 1]")
        if not hourglass >= 0.0:
            raise SPHError(f"hourglass coefficient must be >= 0, got {hourglass!r}")
        if len(viscosity) != 2 or not (viscosity[0] >= 0.0 and viscosity[1] >= 0.0):
            raise SPHError(f"viscosity must be two coefficients >= 0, got {viscosity!r}")
        nl, M, _, r, wv, dw = check_particles(X, volume, h, kernel, min_neighbours, min_eigenvalue)
        return cls(X, volume, h, kernel, material, weight, hourglass, viscosity, nl, M, r, wv, dw)

    # ------------------------------------------------------------------ sizes
    @property
    def n_particles(self) -> int:
        return self.X.shape[0]

    def neighbour_counts(self) -> np.ndarray:
        """(n,) int64: active bonds of each particle."""
        return self.neighbours.counts()

    # ------------------------------------------------------------------ per step
    def internal_forces(self, u: np.ndarray, v: np.ndarray, dt: float, f_int: np.ndarray) -> None:
        """Resisting force f_int (n, 3) (N) at displacements u (m) and velocities v (m/s).

        f_int = dE/du (stress and hourglass, E = sum alpha V psi + E_hg) + viscous force, so that
        a = (F_ext - f_int) / mass. The viscous part is kept in ``self.f_viscous``: the power it
        dissipates is ``f_viscous . v`` (>= 0, see :meth:`viscous_power`). ``dt`` (s) is handed to
        the material (rate-dependent models). Updates F, H, P, psi, state, e_hg.
        """
        n = self.n_particles
        if u.shape != (n, 3) or v.shape != (n, 3) or f_int.shape != (n, 3):
            raise ValueError(f"u, v and f_int must have shape ({n}, 3)")
        nl = self.neighbours
        hg = self.hourglass > 0.0
        forces.deformation_pass(
            nl.ptr, nl.idx, nl.active, self.X, u, self.grad, self.k_hg, hg,
            self.F, self.H, self.Q, self.e_hg,
        )  # fmt: skip
        m = self.material
        m.stress(self.F, m.params, self.state, float(dt), self.P, self.psi)
        forces.combine_stress(self.Q, self.P, self.alpha_volume, self.T)
        forces.force_pass(
            nl.ptr, nl.idx, nl.active, self.X, u, v, self.grad_rev, self.gsum,
            self.k_hg, self.k_hg_rev, self.c_visc, self.T, self.H, hg,
            self.h, self.sound_speed, self.viscosity[0], self.viscosity[1],
            f_int, self.f_viscous,
        )  # fmt: skip

    def viscous_power(self, v: np.ndarray) -> float:
        """Power dissipated by the artificial viscosity, sum_i f_viscous_i . v_i (W), >= 0."""
        return float(np.einsum("ij,ij->", self.f_viscous, v))

    # ------------------------------------------------------------------ energies, fields
    def strain_energy(self) -> float:
        """Weighted stored energy sum_i alpha_i V_i psi_i (J) at the last internal_forces call."""
        return float(np.dot(self.alpha_volume, self.psi))

    def damage_dissipation(self) -> float:
        """Energy dissipated by the material so far, sum_i alpha_i V_i w_d,i (J); 0 if none."""
        k = self.material.dissipation_index
        return float(np.dot(self.alpha_volume, self.state[:, k])) if k >= 0 else 0.0

    def damage(self) -> np.ndarray:
        """(n,) damage D of each particle (zeros if the material has none)."""
        k = self.material.damage_index
        return self.state[:, k].copy() if k >= 0 else np.zeros(self.n_particles)

    def hourglass_energy(self) -> float:
        """Stored hourglass energy E_hg = 1/2 sum_i sum_j k_ij |e_ij|^2 (J), last call."""
        return float(self.e_hg.sum())

    def particle_stress(self) -> np.ndarray:
        """(n, 6) Cauchy stress sigma = P F^T / J (Pa), order (xx, yy, zz, xy, yz, xz)."""
        out = np.empty((self.n_particles, 6))
        forces.cauchy_voigt(self.F, self.P, out)
        return out

    def deformation_gradient(self) -> np.ndarray:
        """(n, 3, 3) deformation gradient F at the last internal_forces call (the zone's own
        array, overwritten by the next call: copy it to keep it)."""
        return self.F

    # ------------------------------------------------------------------ fracture
    def remove_bonds(self, pair_mask: np.ndarray) -> np.ndarray:
        """Remove the bonds selected by ``pair_mask`` ((nnz,) bool over the CSR pairs, or pair
        indices), both directions, and recompute the correction of the particles concerned.

        Returns the particles whose bonds changed. A particle left with bonds in a plane or on a
        line only gets a pseudo-inverse correction (see :func:`_moment_inverse`); one with no
        bond left carries no stress and no force.
        """
        nl = self.neighbours
        rows = nl.deactivate(pair_mask)
        if rows.size == 0:
            return rows
        M = np.empty((self.n_particles, 3, 3))
        forces.moment_matrices(nl.ptr, nl.idx, nl.active, self.X, self.volume, self._r,
                               self._dw, rows, M)  # fmt: skip
        self.L[rows] = _moment_inverse(M[rows])
        forces.corrected_gradients(nl.ptr, nl.idx, nl.active, self.X, self.volume, self._r,
                                   self._dw, self.L, rows, self.grad, self.gsum)  # fmt: skip
        forces.gather_reverse(nl.ptr, nl.rev, rows, self.grad, self.grad_rev)
        return rows

    # ------------------------------------------------------------------ time step
    @property
    def smoothing_ratio(self) -> float:
        """h / s, with s = (median volume)^(1/3) (m)."""
        return self.h / self.spacing

    def _spectrum(self):
        if self._dt_spectrum is None:
            self._dt_spectrum = dt_spectrum(
                SPHZone, self.kernel, round(self.smoothing_ratio, 9), self.hourglass, self.material.poisson
            )
        return self._dt_spectrum

    @property
    def dt_factor(self) -> float:
        """Measured factor of the stable step without viscosity: dt = factor h / c_d."""
        w_hat, _ = self._spectrum()
        return float(2.0 / w_hat.max())

    def stable_dt(self, u: np.ndarray | None, v: np.ndarray | None) -> float:
        """Central-difference stable step (s): factor h / (c_d + max|v|), see the module docstring.

        u (m) does not enter (the factor is that of the reference lattice). The factor includes
        the hourglass stiffening and the damping of the artificial viscosity (its quadratic term
        enters as an extra linear coefficient q2 * 2 max|v| (h/s) / c_d). The caller applies the
        deck's safety factor.
        """
        c = self.sound_speed
        vmax = 0.0 if v is None or v.size == 0 else float(np.sqrt((v * v).sum(axis=1).max()))
        w_hat, xi1 = self._spectrum()
        q1, q2 = self.viscosity
        q_eff = q1 + q2 * 2.0 * vmax * self.smoothing_ratio / c
        xi = q_eff * xi1
        factor = float(np.min(2.0 / w_hat * (np.sqrt(1.0 + xi * xi) - xi)))
        return factor * self.h / (c + vmax)

    # ------------------------------------------------------------------ zone interface
    def kick_external(self, f_ext: np.ndarray) -> None:
        """The kick uses the external forces as they are (zone interface)."""

    def viscous_forces(self) -> np.ndarray:
        """(n, 3) viscous part of the last f_int (N): ``f_viscous``, the zone's own array,
        overwritten by the next internal_forces call (zone interface)."""
        return self.f_viscous

    def health(self) -> None:
        """Nothing to report: a particle cannot invert (zone interface)."""
        return None

    def field_mesh(self) -> tuple[str, None]:
        """("points", None): the fields are per particle (zone interface)."""
        return "points", None

    def field(self, name: str) -> tuple[str, np.ndarray] | None:
        """("node", (n, 6) Cauchy stress, Pa) for "stress", ("node", (n,) damage D) for
        "damage", else None (zone interface)."""
        if name == "stress":
            return "node", self.particle_stress()
        if name == "damage":
            return "node", self.damage()
        return None

    def sizes(self) -> dict[str, int]:
        """{"particles": n, "neighbours": active bonds, both directions} (zone interface)."""
        return {"particles": self.n_particles, "neighbours": int(np.sum(self.neighbour_counts()))}

    # ------------------------------------------------------------------ checkpoint
    #: the arrays a run changes that are read before the next internal_forces call rewrites
    #: them: the material history, F, P, psi, e_hg of the last call (the stress field, the
    #: strain and hourglass energies of the sample at the top of a step), and f_viscous
    STATE = ("F", "P", "psi", "e_hg", "state", "f_viscous")
    #: the corrections that depend on the live bonds, rewritten by :meth:`remove_bonds`
    BONDS = ("L", "grad", "gsum", "grad_rev")

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The zone's own arrays of :data:`STATE`, the bonds mask ``active``, and, once a bond
        is removed, the corrections of :data:`BONDS` (before, they are the build's, which the
        same deck builds again bit for bit) (zone interface)."""
        out = {k: getattr(self, k) for k in self.STATE}
        out["active"] = self.neighbours.active
        if not np.all(self.neighbours.active):
            out.update({k: getattr(self, k) for k in self.BONDS})
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Copy the :data:`STATE` arrays, ``active`` and the :data:`BONDS` corrections (when the
        checkpoint has them) back in place (zone interface)."""
        copy_into(self, arrays, self.STATE, "SPH zone")
        copy_into(self.neighbours, arrays, ("active",), "SPH zone neighbours")
        if not np.all(self.neighbours.active):
            copy_into(self, arrays, self.BONDS, "SPH zone (removed bonds)")
