"""Mazars isotropic damage for concrete, modified for fast dynamics, with a damage delay.

Total Lagrangian (METHOD.md section 7). With the Green-Lagrange strain E = (F^T F - I)/2 and the
St Venant-Kirchhoff effective stress S~ = C : E = lambda tr(E) I + 2 mu E,

    S = (1 - D) S~,   P = F S,   psi = (1 - D) psi_e,   psi_e = lambda/2 tr(E)^2 + mu E:E

(so S = d psi / dE at fixed D: the law is secant, linear elastic with the damaged stiffness).

Equivalent strain, from the principal values eps_i of E and H_i = Heaviside(eps_i):

    mazars  (Mazars 1984):  eps~ = sqrt( sum_i (H_i eps_i)^2 )
    dynamic (the paper):    eps~ = sqrt( sum_i (H_i eps_i)^2 ) + sqrt(2) nu sqrt( sum_i ((1 - H_i) eps_i)^2 )

The original is blind to all-compressive strain states (uniaxial compressive strain, hydrostatic
compression), the dynamic one is not. History kappa = max(kappa0, max over time of eps~), and

    D_t = 1 - kappa0 (1 - A_t)/kappa - A_t exp(-B_t (kappa - kappa0))      (same for D_c)
    D_nc = alpha_t^beta D_t + alpha_c^beta D_c,   each of D_t, D_c, D_nc clipped to [0, 1].

Tension / compression shares (Mazars 1986, Eng. Fract. Mech. 25, 729-737; Pijaudier-Cabot &
Mazars 2001, "Damage models for concrete", Handbook of Materials Behavior Models, 500-512): the
principal effective stresses S~_i = lambda tr(E) + 2 mu eps_i are split in positive / negative
parts, and the strains they would produce in the undamaged material are

    eps^t_i = ((1 + nu) <S~_i>+ - nu sum_j <S~_j>+) / E,   eps^c_i = eps_i - eps^t_i,
    alpha_t = sum_i H_i eps^t_i eps_i / sum_i H_i eps_i^2,   alpha_c = 1 - alpha_t,

both clipped to [0, 1] (alpha_t can leave it by round-off or in strongly mixed triaxial states).
The denominator is Mazars' eps~^2 and is kept for both equivalent strains, so that alpha_t +
alpha_c = 1: 1/0 in uniaxial tension, 0/1 in uniaxial compression, 1/(1+nu) / nu/(1+nu) in
pure shear. Where no principal strain is positive (the dynamic equivalent strain damages there)
the state is all compressive: alpha_t = 0, alpha_c = 1.

Delay (Suffis & Combescure 2002, Revue Europ. Elem. Finis 11, 593-620; Allix & Deu 1997): with
``tau_c > 0`` the damage lags D_nc,

    dD/dt = (1/tau_c) (1 - exp(-a <D_nc - D>+))   while D < D_crit;   D = D_crit afterwards,

integrated by one explicit Euler step of the kernel's ``dt`` with D_nc at the new strain, capped
at D_nc (the exact solution never overshoots it; the cap only acts when dt > tau_c / a). The
rate never exceeds 1/tau_c. With ``tau_c = 0`` (no ``delay`` in the deck) the damage is
rate-independent, D = min(D_crit, max(D_old, D_nc)). Either way D never decreases.

A point at D = D_crit keeps the residual secant stiffness (1 - D_crit) C in tension and
compression alike (METHOD.md: S = (1 - D) C : E with D = D_crit close to 1); the separation of
failed SPH particles is the fracture rule of METHOD.md section 6 (bond removal), not this law's.

Energy: psi is the stored energy. The energy released by damage, dw_d = psi_e dD >= 0, is
accumulated per point in ``state[:, DISSIPATION]`` (J/m^3, trapezoidal in psi_e, consistent with a
midpoint-rule stress power). The energy balance of a damaging run needs a damage-dissipation
column, sum over points of weight x volume x state[:, DISSIPATION], which the solver does not
have yet (without it the solver's energy-error guard reads the dissipation as an error).

Calibration note: with the ``dynamic`` equivalent strain, eps~ = (1 + 2 nu^2) e in uniaxial
tension, so damage starts at E kappa0 / (1 + 2 nu^2); kappa0 = f_t / E then needs a hardening
B_t < 1/kappa0 to peak at f_t (tests/unit/test_mazars.py holds the calibrations).

History columns of ``state`` (zeros at t = 0 are the virgin state):

    KAPPA          largest equivalent strain reached, >= kappa0 after the first call (-)
    DAMAGE         D, the damage applied to the stress (-)          (Material.damage_index)
    STATIC_DAMAGE  D_nc at the last call (-)
    DISSIPATION    energy dissipated by damage so far (J/m^3 of reference volume)
    PSI_ELASTIC    psi_e at the last call (J/m^3), for the trapezoidal dissipation

The kernel integrates the history once per call: call it once per time step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from arlequin.materials.base import Material
from arlequin.materials.elastic import green_lagrange, svk_point

#: Columns of the history array.
KAPPA, DAMAGE, STATIC_DAMAGE, DISSIPATION, PSI_ELASTIC = 0, 1, 2, 3, 4
N_STATE = 5
#: Layout of the packed parameter array (see :func:`pack_params`).
PARAM_NAMES = (
    "lambda", "mu", "young", "poisson", "kappa0", "At", "Bt", "Ac", "Bc", "beta",
    "dynamic", "a", "tau_c", "critical_damage",
)  # fmt: skip
EQUIVALENT_STRAINS = ("mazars", "dynamic")

_SQRT2 = math.sqrt(2.0)
_JACOBI_SWEEPS = 16


@njit(cache=True, inline="always")
def _jacobi_rotation(app, aqq, apq, arp, arq):
    """One Jacobi rotation zeroing a_pq of a symmetric 3x3 (Numerical Recipes, 3rd ed., 11.1)."""
    theta = (aqq - app) / (2.0 * apq)
    if abs(theta) > 1e150:  # theta^2 would overflow; t -> 1/(2 theta)
        t = 0.5 / theta
    else:
        t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
        if theta < 0.0:
            t = -t
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    return app - t * apq, aqq + t * apq, c * arp - s * arq, s * arp + c * arq


@njit(cache=True, inline="always")
def sym3_eigenvalues(a00, a11, a22, a01, a02, a12):
    """Eigenvalues (unordered) of the symmetric 3x3 matrix [[a00 a01 a02] [. a11 a12] [. . a22]].

    Cyclic Jacobi on scalars (no allocation): stops when the off-diagonal is below 1e-17 of the
    diagonal (relative, in norm) or after 16 sweeps (3-4 are typical). Accurate for repeated
    eigenvalues, where closed (trigonometric) forms lose digits.
    """
    for _ in range(_JACOBI_SWEEPS):
        off = a01 * a01 + a02 * a02 + a12 * a12
        if off == 0.0 or off <= 1e-34 * (a00 * a00 + a11 * a11 + a22 * a22):
            break
        if a01 != 0.0:  # pair (0, 1), third index 2
            a00, a11, a02, a12 = _jacobi_rotation(a00, a11, a01, a02, a12)
            a01 = 0.0
        if a02 != 0.0:  # pair (0, 2), third index 1
            a00, a22, a01, a12 = _jacobi_rotation(a00, a22, a02, a01, a12)
            a02 = 0.0
        if a12 != 0.0:  # pair (1, 2), third index 0
            a11, a22, a01, a02 = _jacobi_rotation(a11, a22, a12, a01, a02)
            a12 = 0.0
    return a00, a11, a22


@njit(cache=True, inline="always")
def equivalent_strain(e0, e1, e2, nu, dynamic):
    """eps~ of the principal strains: Mazars' (dynamic False) or the paper's (dynamic True)."""
    pos = 0.0
    neg = 0.0
    for e in (e0, e1, e2):
        if e > 0.0:
            pos += e * e
        else:
            neg += e * e
    if dynamic:
        return math.sqrt(pos) + _SQRT2 * nu * math.sqrt(neg)
    return math.sqrt(pos)


@njit(cache=True, inline="always")
def tension_share(e0, e1, e2, lam, mu, young, nu):
    """Mazars' alpha_t of the principal strains (alpha_c = 1 - alpha_t), see the module docstring."""
    tr = e0 + e1 + e2
    s0 = max(lam * tr + 2.0 * mu * e0, 0.0)
    s1 = max(lam * tr + 2.0 * mu * e1, 0.0)
    s2 = max(lam * tr + 2.0 * mu * e2, 0.0)
    ssum = s0 + s1 + s2
    num = 0.0
    den = 0.0
    for e, s in ((e0, s0), (e1, s1), (e2, s2)):
        if e > 0.0:
            num += ((1.0 + nu) * s - nu * ssum) / young * e
            den += e * e
    if not den > 0.0:
        return 0.0
    return min(max(num / den, 0.0), 1.0)


@njit(cache=True, inline="always")
def branch_damage(kappa, kappa0, A, B):
    """Mazars' D(kappa) = 1 - kappa0 (1 - A)/kappa - A exp(-B (kappa - kappa0)), clipped to [0, 1]."""
    if kappa <= kappa0:
        return 0.0
    d = 1.0 - kappa0 * (1.0 - A) / kappa - A * math.exp(-B * (kappa - kappa0))
    return min(max(d, 0.0), 1.0)


@njit(cache=True, inline="always")
def mazars_point(F, params, st, dt, P):
    """Update the history row ``st`` of one point, write its PK1 into ``P``; returns psi."""
    lam = params[0]
    mu = params[1]
    young = params[2]
    nu = params[3]
    kappa0 = params[4]
    beta = params[9]
    a = params[11]
    tau_c = params[12]
    d_crit = params[13]
    E00, E11, E22, E01, E02, E12 = green_lagrange(F)
    tr = E00 + E11 + E22
    ee = E00 * E00 + E11 * E11 + E22 * E22 + 2.0 * (E01 * E01 + E02 * E02 + E12 * E12)
    psi_e = 0.5 * lam * tr * tr + mu * ee
    e0, e1, e2 = sym3_eigenvalues(E00, E11, E22, E01, E02, E12)

    kappa = max(st[0], kappa0, equivalent_strain(e0, e1, e2, nu, params[10] > 0.5))
    alpha_t = tension_share(e0, e1, e2, lam, mu, young, nu)
    alpha_c = 1.0 - alpha_t
    d_t = branch_damage(kappa, kappa0, params[5], params[6])
    d_c = branch_damage(kappa, kappa0, params[7], params[8])
    d_nc = 0.0
    if alpha_t > 0.0:
        d_nc += alpha_t**beta * d_t
    if alpha_c > 0.0:
        d_nc += alpha_c**beta * d_c
    d_nc = min(max(d_nc, 0.0), 1.0)

    d_old = st[1]
    if d_old >= d_crit:
        d = d_crit
    elif tau_c > 0.0:
        d = d_old
        x = d_nc - d_old
        if x > 0.0 and dt > 0.0:
            # 1 - exp(-a x) = -expm1(-a x), exact for small x
            d = min(d_old - dt / tau_c * math.expm1(-a * x), d_nc)
        if d >= d_crit:
            d = d_crit
    else:
        d = min(max(d_old, d_nc), d_crit)

    st[0] = kappa
    st[1] = d
    st[2] = d_nc
    st[3] += 0.5 * (st[4] + psi_e) * (d - d_old)
    st[4] = psi_e
    return svk_point(F, lam, mu, 1.0 - d, P)


@njit(cache=True, parallel=True)
def mazars_stress(F, params, state, dt, P, psi):
    """Damaged St Venant-Kirchhoff PK1 and history update at every point (module docstring)."""
    for q in prange(F.shape[0]):
        psi[q] = mazars_point(F[q], params, state[q], dt, P[q])


def pack_params(
    young: float,
    poisson: float,
    kappa0: float,
    At: float,
    Bt: float,
    Ac: float,
    Bc: float,
    beta: float = 1.06,
    equivalent_strain: str = "dynamic",
    a: float = 1.0,
    tau_c: float = 0.0,
    critical_damage: float = 0.99,
) -> np.ndarray:
    """The kernel's parameter array (layout :data:`PARAM_NAMES`); ``tau_c = 0``: no delay.

    Raises ValueError on values outside the law's domain (the kernel does not check).
    """
    e, nu = float(young), float(poisson)
    checks = (
        (e > 0.0, "young must be > 0"),
        (-1.0 < nu < 0.5, "poisson must be in (-1, 0.5)"),
        (kappa0 > 0.0, "kappa0 must be > 0"),
        (min(At, Bt, Ac, Bc) >= 0.0, "At, Bt, Ac, Bc must be >= 0"),
        (beta > 0.0, "beta must be > 0"),
        (equivalent_strain in EQUIVALENT_STRAINS, f"equivalent_strain must be one of {EQUIVALENT_STRAINS}"),
        (a > 0.0, "delay a must be > 0"),
        (tau_c >= 0.0, "delay tau_c must be >= 0 (0: no delay)"),
        (0.0 < critical_damage <= 1.0, "critical_damage must be in (0, 1]"),
    )  # fmt: skip
    for ok, message in checks:
        if not ok:
            raise ValueError(f"mazars: {message}")
    lam = e * nu / ((1 + nu) * (1 - 2 * nu))
    mu = e / (2 * (1 + nu))
    dynamic = 1.0 if equivalent_strain == "dynamic" else 0.0
    return np.array(
        [lam, mu, e, nu, kappa0, At, Bt, Ac, Bc, beta, dynamic, a, tau_c, critical_damage],
        dtype=np.float64,
    )


def build(spec) -> Material:
    """Mazars material from a validated deck material spec (arlequin.deck.schema.MaterialSpec).

    Reads ``density young poisson kappa0 (or tensile_strength) At Bt Ac Bc beta
    equivalent_strain delay {a, tau_c} critical_damage``; no ``delay``: rate-independent damage.
    """
    young = float(spec.young)
    kappa0 = getattr(spec, "kappa0", None)
    if kappa0 is None:
        kappa0 = float(spec.tensile_strength) / young
    keys = ("beta", "equivalent_strain", "critical_damage")
    missing = [k for k in keys if getattr(spec, k, None) is None]
    if missing:
        raise ValueError(f"mazars: {', '.join(missing)} not set (build from a validated deck spec)")
    delay = getattr(spec, "delay", None)
    params = pack_params(
        young, float(spec.poisson), float(kappa0),
        float(spec.At), float(spec.Bt), float(spec.Ac), float(spec.Bc),
        beta=float(spec.beta), equivalent_strain=str(spec.equivalent_strain),
        a=1.0 if delay is None else float(delay.a),
        tau_c=0.0 if delay is None else float(delay.tau_c),
        critical_damage=float(spec.critical_damage),
    )  # fmt: skip
    return Material(
        model="mazars",
        density=float(spec.density),
        young=young,
        poisson=float(spec.poisson),
        params=params,
        n_state=N_STATE,
        stress=mazars_stress,
        damage_index=DAMAGE,
        dissipation_index=DISSIPATION,
    )
