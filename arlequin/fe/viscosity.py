"""Bulk viscosity of FE elements: the shock viscosity of explicit codes.

At every material point that is being compressed, a pressure

    q = rho l (Q1 c |d| + Q2 l d^2)      for d = d(ln J)/dt < 0, else 0

is added to the stress (von Neumann & Richtmyer 1950 for the quadratic term, Landshoff 1955
for the linear one; the form and the defaults 0.06 / 1.5 of LS-DYNA's *CONTROL_BULK_VISCOSITY
and of Benson, "Computational methods in Lagrangian and Eulerian hydrocodes", CMAME 99 (1992)
235-394, section 3.3): rho = rho0 / J the current density, l = the element's characteristic
length scaled by J^(1/3), c the material's dilatational wave speed. The quadratic term spreads a
shock over a few elements; the linear one damps the ringing behind it. As a first Piola stress,
P_q = -q J F^-T. It does work only while the element is compressed (q d <= 0), and that work is
dissipated: the zone keeps its nodal forces apart (:meth:`arlequin.fe.zone.FEZone.viscous_forces`)
so the energy balance books it in the ``viscous`` column.

The volumetric rate is taken over the last step from the point's J at the last and the present
evaluation, d = (ln J^n - ln J^(n-1)) / dt: explicit, as the rest of the stress.
"""

from __future__ import annotations

import math

from numba import njit, prange


@njit(cache=True, inline="always")
def _viscous_point(F, detF, detF_old, dt, rho0, c, length, q1, q2, P, k):
    """P[k] = -q J F^-T at material point k (zero where it is not compressed)."""
    J = detF[k]
    for i in range(3):
        for j in range(3):
            P[k, i, j] = 0.0
    if not (dt > 0.0 and J > 0.0 and detF_old[k] > 0.0):
        return
    d = (math.log(J) - math.log(detF_old[k])) / dt
    if d >= 0.0:
        return
    ell = length * J ** (1.0 / 3.0)
    q = rho0 / J * ell * (q1 * c * (-d) + q2 * ell * d * d)
    f = F[k]
    # cofactor of F: J F^-T, so that P = -q cof(F)
    P[k, 0, 0] = -q * (f[1, 1] * f[2, 2] - f[1, 2] * f[2, 1])
    P[k, 0, 1] = -q * (f[1, 2] * f[2, 0] - f[1, 0] * f[2, 2])
    P[k, 0, 2] = -q * (f[1, 0] * f[2, 1] - f[1, 1] * f[2, 0])
    P[k, 1, 0] = -q * (f[0, 2] * f[2, 1] - f[0, 1] * f[2, 2])
    P[k, 1, 1] = -q * (f[0, 0] * f[2, 2] - f[0, 2] * f[2, 0])
    P[k, 1, 2] = -q * (f[0, 1] * f[2, 0] - f[0, 0] * f[2, 1])
    P[k, 2, 0] = -q * (f[0, 1] * f[1, 2] - f[0, 2] * f[1, 1])
    P[k, 2, 1] = -q * (f[0, 2] * f[1, 0] - f[0, 0] * f[1, 2])
    P[k, 2, 2] = -q * (f[0, 0] * f[1, 1] - f[0, 1] * f[1, 0])


@njit(cache=True, parallel=True)
def viscous_stress(F, detF, detF_old, dt, rho0, c, length, nq, q1, q2, P):
    """P (n_points, 3, 3) = the bulk-viscosity first Piola stress of every material point
    (points e * nq .. e * nq + nq - 1 of element e, of characteristic length length[e]); then
    detF_old <- detF (the next step's rate)."""
    for k in prange(F.shape[0]):
        _viscous_point(F, detF, detF_old, dt, rho0, c, length[k // nq], q1, q2, P, k)
        detF_old[k] = detF[k]
