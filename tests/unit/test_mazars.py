"""The Mazars damage law with delay (arlequin/materials/mazars.py, METHOD.md section 7).

Single material points driven by an imposed deformation gradient. Concrete of the impact case
(paper_tables.yaml, table3): E = 30 GPa, nu = 0.22, f_t = 19.3 MPa, f_c = 115 MPa, a = 1,
tau_c = 8 us. "Uniaxial" tension and compression are uniaxial *stress*: E = diag(e, -nu e, -nu e),
for which the St Venant-Kirchhoff PK2 stress is exactly diag(E_young e, 0, 0) at any damage
(SVK is linear in E), so peaks are read on S11 = P11 / F11.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numba
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from arlequin.materials import build_material
from arlequin.materials import mazars as M
from arlequin.materials.elastic import elastic_stress

YOUNG, NU, FT, FC = 30.0e9, 0.22, 19.3e6, 115.0e6
TAU_C, A_DELAY = 8.0e-6, 1.0
KAPPA0 = FT / YOUNG
#: eps~ / e in uniaxial tension (dynamic) and uniaxial compression (mazars, dynamic)
K_T_DYNAMIC = 1.0 + 2.0 * NU**2
K_C_MAZARS = math.sqrt(2.0) * NU
K_C_DYNAMIC = 2.0 * math.sqrt(2.0) * NU

#: The calibrations (5 significant figures; the uniaxial peaks they give are within 2e-6 of
#: f_t and f_c, see test_uniaxial_*_peak_*). A_t = 1, A_c = 1.2 held (METHOD.md section 8).
CALIBRATIONS = {
    # Mazars' original equivalent strain, kappa0 = f_t / E: tension peaks at the threshold
    # for any B_t >= 1/kappa0 = 1554.
    "mazars": dict(equivalent_strain="mazars", kappa0=KAPPA0, At=1.0, Bt=1.0e4, Ac=1.2, Bc=444.785),
    # the paper's equivalent strain with the deck's kappa0 = f_t / E: damage starts at
    # f_t / 1.0968 = 17.6 MPa, so the tension peak needs B_t < 1/kappa0 (hardening to 19.3 MPa
    # at e = 9.32e-4, then a slow softening).
    "dynamic": dict(equivalent_strain="dynamic", kappa0=KAPPA0, At=1.0, Bt=978.32, Ac=1.2, Bc=199.670),
    # the paper's equivalent strain with kappa0 = (1 + 2 nu^2) f_t / E given in the deck: the
    # tension peak is at the threshold again, with the brittle B_t = 1e4 softening.
    "dynamic_scaled_kappa0": dict(
        equivalent_strain="dynamic", kappa0=K_T_DYNAMIC * KAPPA0, At=1.0, Bt=1.0e4, Ac=1.2, Bc=201.420
    ),
}  # fmt: skip


def params_of(name="mazars", tau_c=0.0, a=A_DELAY, critical_damage=0.99, beta=1.06):
    return M.pack_params(
        YOUNG,
        NU,
        **CALIBRATIONS[name],
        beta=beta,
        a=a,
        tau_c=tau_c,
        critical_damage=critical_damage,
    )


def evaluate(F, params, state=None, dt=0.0):
    """One kernel call on a batch (n, 3, 3) or a single (3, 3) F; returns P, psi, state."""
    F = np.ascontiguousarray(np.asarray(F, dtype=np.float64).reshape(-1, 3, 3))
    n = F.shape[0]
    state = np.zeros((n, M.N_STATE)) if state is None else state
    P = np.zeros((n, 3, 3))
    psi = np.zeros(n)
    M.mazars_stress(F, params, state, dt, P, psi)
    return P, psi, state


def stretch(E_diag):
    """F = diag(sqrt(1 + 2 E_ii)) for a diagonal Green-Lagrange strain (last axis = 3)."""
    E_diag = np.asarray(E_diag, dtype=np.float64)
    F = np.zeros(E_diag.shape[:-1] + (3, 3))
    for i in range(3):
        F[..., i, i] = np.sqrt(1.0 + 2.0 * E_diag[..., i])
    return F


def uniaxial_stress_F(e):
    """F of uniaxial stress along x: E = diag(e, -nu e, -nu e)."""
    e = np.atleast_1d(np.asarray(e, dtype=np.float64))
    return stretch(np.stack([e, -NU * e, -NU * e], axis=-1))


def rotation(axis, angle):
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * K @ K


def s11(P, F):
    return P[:, 0, 0] / F[:, 0, 0]


def uniaxial_peak(params, sign, e_max):
    """max |S11| over a monotone uniaxial-stress path from virgin state (rate-independent).

    On a proportional monotone path kappa = eps~ now, so a fresh point at strain e has the
    path's history: a grid locates the peak, a bounded scalar search refines it to 1e-13 in e.
    """
    es = sign * np.linspace(0.0, e_max, 4001)
    F = uniaxial_stress_F(es)
    P, _, _ = evaluate(F, params)
    i = int(np.argmax(np.abs(s11(P, F))))
    lo, hi = sorted((es[max(i - 1, 0)], es[min(i + 1, len(es) - 1)]))

    def minus_stress(e):
        F1 = uniaxial_stress_F(e)
        return -abs(s11(evaluate(F1, params)[0], F1)[0])

    res = minimize_scalar(minus_stress, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13})
    return -res.fun, res.x


# ------------------------------------------------------------------------------ eigenvalues
def test_closed_form_eigenvalues_match_lapack_including_repeated_ones():
    rng = np.random.default_rng(1)
    mats = [rng.normal(size=(3, 3)) for _ in range(200)]
    mats = [0.5 * (m + m.T) for m in mats]
    Q = rotation([1.0, 2.0, 3.0], 0.7)
    mats += [
        Q @ np.diag(d) @ Q.T for d in ([1, 1, 1], [2, 2, -1], [0, 0, 0], [1e-3, 1e-3, 1e-3 + 1e-15])
    ]
    mats += [
        np.diag([3.0, -1.0, 2.0]),
        np.zeros((3, 3)),
        np.array([[0, 1e-300, 0], [1e-300, 0, 0], [0, 0, 1]]),
    ]
    for m in mats:
        got = np.sort(M.sym3_eigenvalues(m[0, 0], m[1, 1], m[2, 2], m[0, 1], m[0, 2], m[1, 2]))
        want = np.linalg.eigvalsh(m)
        # backward-stable both: a few ulps of the matrix norm
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * max(np.abs(m).max(), 1e-300))


# ------------------------------------------------------------------------------ elasticity limit
@pytest.mark.parametrize("name", sorted(CALIBRATIONS))
def test_rigid_rotation_gives_zero_stress_and_no_damage_growth(name):
    params = params_of(name, tau_c=TAU_C)
    R = rotation([0.3, -1.0, 0.5], 1.9)
    state = None
    for _ in range(50):  # many steps: nothing may accumulate
        P, psi, state = evaluate(R, params, state, dt=TAU_C / 10)
    # |E| ~ 1e-16 from round-off in R^T R: stress ~ (lambda + 2 mu) 1e-16 ~ 1e-5 Pa
    assert np.abs(P).max() < 1e-4
    assert abs(psi[0]) < 1e-20
    assert state[0, M.KAPPA] == CALIBRATIONS[name]["kappa0"]
    assert state[0, M.DAMAGE] == 0.0 and state[0, M.STATIC_DAMAGE] == 0.0
    assert state[0, M.DISSIPATION] == 0.0


@pytest.mark.parametrize("name", sorted(CALIBRATIONS))
def test_below_threshold_stress_is_exactly_st_venant_kirchhoff(name):
    params = params_of(name, tau_c=TAU_C)
    rng = np.random.default_rng(7)
    F = np.eye(3) + 2.0e-4 * rng.normal(size=(500, 3, 3))
    Es = 0.5 * (np.einsum("nki,nkj->nij", F, F) - np.eye(3))
    eig = np.linalg.eigvalsh(Es)
    pos = np.sqrt((np.clip(eig, 0, None) ** 2).sum(axis=1))
    neg = np.sqrt((np.clip(eig, None, 0) ** 2).sum(axis=1))
    eq = pos + (
        math.sqrt(2) * NU * neg if CALIBRATIONS[name]["equivalent_strain"] == "dynamic" else 0
    )
    F = np.ascontiguousarray(F[eq < 0.9 * CALIBRATIONS[name]["kappa0"]])
    assert len(F) > 100
    P, psi, state = evaluate(F, params, dt=TAU_C)
    lam, mu = params[0], params[1]
    P_el, psi_el = np.zeros_like(P), np.zeros(len(F))
    elastic_stress(F, np.array([lam, mu]), np.zeros((len(F), 0)), 0.0, P_el, psi_el)
    np.testing.assert_array_equal(P, P_el)  # D = 0 scales by exactly 1.0
    np.testing.assert_array_equal(psi, psi_el)
    assert not state[:, M.DAMAGE].any()
    np.testing.assert_allclose(state[:, M.PSI_ELASTIC], psi_el, rtol=1e-13)


def test_rotation_of_a_damaged_state_rotates_the_stress_and_keeps_the_damage():
    params = params_of("dynamic")
    rng = np.random.default_rng(3)
    H = rng.normal(size=(3, 3))
    U = np.eye(3) + 1.5e-3 * 0.5 * (H + H.T)  # symmetric stretch, well past the threshold
    R = rotation([1.0, 1.0, -2.0], 2.4)
    P_u, psi_u, st_u = evaluate(U, params)
    P_r, psi_r, st_r = evaluate(R @ U, params)
    assert 0.05 < st_u[0, M.DAMAGE] < 0.99
    np.testing.assert_allclose(st_r, st_u, rtol=1e-10)
    np.testing.assert_allclose(P_r[0], R @ P_u[0], rtol=0, atol=1e-10 * np.abs(P_u).max())
    np.testing.assert_allclose(psi_r, psi_u, rtol=1e-10)


# ------------------------------------------------------------------------------ calibration
@pytest.mark.parametrize("name", sorted(CALIBRATIONS))
def test_uniaxial_tension_peak_is_the_tensile_strength(name):
    peak, e_peak = uniaxial_peak(params_of(name), +1.0, 4.0 * KAPPA0)
    assert peak == pytest.approx(FT, rel=1e-5)
    if name == "dynamic":  # hardening after the threshold, peak at e* = 1/(1.0968 B_t)
        assert e_peak == pytest.approx(1.0 / (K_T_DYNAMIC * CALIBRATIONS[name]["Bt"]), rel=1e-6)
    else:  # peak at the damage threshold eps~ = kappa0
        k = 1.0 if name == "mazars" else K_T_DYNAMIC
        assert e_peak == pytest.approx(CALIBRATIONS[name]["kappa0"] / k, rel=1e-6)


@pytest.mark.parametrize("name", sorted(CALIBRATIONS))
def test_uniaxial_compression_peak_is_the_compressive_strength(name):
    params = params_of(name)
    peak, e_peak = uniaxial_peak(params, -1.0, 0.03)
    assert peak == pytest.approx(FC, rel=1e-5)
    # hardening branch: peak where d/de [e exp(-B_c k e)] = 0, e* = 1/(k B_c)
    k = K_C_MAZARS if name == "mazars" else K_C_DYNAMIC
    assert -e_peak == pytest.approx(1.0 / (k * CALIBRATIONS[name]["Bc"]), rel=1e-6)
    # damage is all compressive there: D = D_c(k e)
    F = uniaxial_stress_F(e_peak)
    _, _, st = evaluate(F, params)
    d_c = M.branch_damage(k * -e_peak, CALIBRATIONS[name]["kappa0"], 1.2, CALIBRATIONS[name]["Bc"])
    assert st[0, M.DAMAGE] == pytest.approx(d_c, rel=1e-9)


def test_the_paper_s_transcribed_calibration_misses_the_strengths_with_the_dynamic_strain():
    """Documents why the calibration differs: At=1, Bt=1e4, Ac=1.2, Bc=445 (the deck example,
    calibrated for Mazars' strain) with the dynamic strain and kappa0 = f_t/E."""
    p = M.pack_params(YOUNG, NU, KAPPA0, 1.0, 1.0e4, 1.2, 445.0, equivalent_strain="dynamic")
    assert uniaxial_peak(p, +1.0, 4 * KAPPA0)[0] == pytest.approx(FT / K_T_DYNAMIC, rel=1e-6)
    assert uniaxial_peak(p, -1.0, 0.03)[0] < 0.6 * FC


@pytest.mark.parametrize("name", ["mazars", "dynamic"])
def test_pure_shear_damage_combines_the_branches_by_mazars_shares(name):
    c = CALIBRATIONS[name]
    g = 1.4 * KAPPA0
    U = stretch([g, -g, 0.0])
    R = rotation([2.0, -1.0, 1.0], 0.8)
    _, _, st = evaluate(np.stack([U, R @ U]), params_of(name))
    kappa = g if name == "mazars" else g * (1.0 + math.sqrt(2.0) * NU)
    alpha_t, alpha_c = 1.0 / (1.0 + NU), NU / (1.0 + NU)  # eps^t_1 = g / (1 + nu)
    d_t = (
        1.0
        - c["kappa0"] * (1 - c["At"]) / kappa
        - c["At"] * math.exp(-c["Bt"] * (kappa - c["kappa0"]))
    )
    d_c = (
        1.0
        - c["kappa0"] * (1 - c["Ac"]) / kappa
        - c["Ac"] * math.exp(-c["Bc"] * (kappa - c["kappa0"]))
    )
    want = alpha_t**1.06 * d_t + alpha_c**1.06 * d_c
    np.testing.assert_allclose(st[:, M.DAMAGE], want, rtol=1e-9)
    np.testing.assert_allclose(st[:, M.KAPPA], kappa, rtol=1e-12)


def test_all_compressive_strain_damages_only_with_the_dynamic_equivalent_strain():
    """Uniaxial compressive strain and hydrostatic compression have no positive principal strain:
    Mazars' eps~ is 0 there (no damage ever), the paper's is sqrt(2) nu |eps| (damage). In
    uniaxial compressive *stress* the lateral extension damages both."""
    e = np.linspace(0.0, 0.02, 201)
    confined = stretch(np.stack([-e, 0 * e, 0 * e], axis=-1))
    hydro = stretch(np.stack([-e / 3, -e / 3, -e / 3], axis=-1))
    E11 = 0.5 * (confined[:, 0, 0] ** 2 - 1.0)
    for F in (confined, hydro):
        _, _, st = evaluate(F, params_of("mazars"))
        assert not st[:, M.DAMAGE].any()
    _, _, st = evaluate(confined, params_of("dynamic"))
    kappa = np.maximum(math.sqrt(2.0) * NU * np.abs(E11), KAPPA0)
    want = [M.branch_damage(k, KAPPA0, 1.2, CALIBRATIONS["dynamic"]["Bc"]) for k in kappa]
    np.testing.assert_allclose(st[:, M.DAMAGE], want, rtol=1e-12, atol=0)
    assert (
        st[-1, M.DAMAGE] > 0.5
        and st[:, M.DAMAGE][np.abs(E11) * math.sqrt(2) * NU < KAPPA0].max() == 0
    )
    _, _, st = evaluate(hydro, params_of("dynamic"))
    E_h = 0.5 * (hydro[:, 0, 0] ** 2 - 1.0)
    kappa = np.maximum(math.sqrt(2.0) * NU * math.sqrt(3.0) * np.abs(E_h), KAPPA0)
    want = [M.branch_damage(k, KAPPA0, 1.2, CALIBRATIONS["dynamic"]["Bc"]) for k in kappa]
    np.testing.assert_allclose(st[:, M.DAMAGE], want, rtol=1e-12, atol=0)
    assert st[-1, M.DAMAGE] > 0.3
    for name in ("mazars", "dynamic"):
        _, _, st = evaluate(uniaxial_stress_F(-0.01), params_of(name))
        assert st[0, M.DAMAGE] > 0.1


# ------------------------------------------------------------------------------ history
def test_monotone_stepped_path_equals_the_one_shot_curve():
    params = params_of("dynamic")
    es = np.linspace(0.0, 4.0 * KAPPA0, 401)
    F = uniaxial_stress_F(es)
    _, _, curve = evaluate(F, params)
    state = np.zeros((1, M.N_STATE))
    for i in range(len(es)):
        P, _, state = evaluate(F[i], params, state)
        assert state[0, M.DAMAGE] == curve[i, M.DAMAGE]
        assert state[0, M.KAPPA] == curve[i, M.KAPPA]


@pytest.mark.parametrize("tau_c", [0.0, TAU_C])
def test_damage_never_decreases_on_unloading_and_reverse_loading(tau_c):
    params = params_of("mazars", tau_c=tau_c)
    e1 = 1.3 * KAPPA0
    # compression to -2e-3 stays below the history: sqrt(2) nu 2e-3 = 6.2e-4 < 1.3 kappa0
    path = np.concatenate(
        [np.linspace(0, e1, 60), np.linspace(e1, 0, 60), np.linspace(0, -2e-3, 60),
         np.linspace(-2e-3, 0.8 * e1, 60)]
    )  # fmt: skip
    F = uniaxial_stress_F(path)
    dt = TAU_C / 20  # the whole path in 12 tau_c: the delayed D catches up part of the way
    state = np.zeros((1, M.N_STATE))
    D, Dnc, kappa, S = [], [], [], []
    for i in range(len(path)):
        P, _, state = evaluate(F[i], params, state, dt)
        D.append(state[0, M.DAMAGE])
        Dnc.append(state[0, M.STATIC_DAMAGE])
        kappa.append(state[0, M.KAPPA])
        S.append(s11(P, F[i : i + 1])[0])
    D, Dnc, kappa, S = map(np.array, (D, Dnc, kappa, S))
    assert np.all(np.diff(D) >= 0.0) and np.all(np.diff(kappa) >= 0.0)
    assert np.diff(Dnc).min() < -0.5  # in compression D_c(kappa) << D_t(kappa): D_nc drops ...
    assert D[-1] >= D[59] > 0.2  # ... the damage does not
    # secant (damaged-elastic) response: S = (1 - D) E e
    np.testing.assert_allclose(S, (1.0 - D) * YOUNG * path, rtol=1e-9, atol=1e-3)
    if tau_c == 0.0:  # rate-independent: nothing grows after the first peak
        assert np.all(D[60:] == D[59])


@pytest.mark.parametrize("tau_c", [0.0, TAU_C])
def test_damage_saturates_at_the_critical_damage(tau_c):
    params = params_of("mazars", tau_c=tau_c, critical_damage=0.95)
    F = uniaxial_stress_F(10.0 * KAPPA0)  # D_nc = 1 - 1e-25
    state = np.zeros((1, M.N_STATE))
    dt = TAU_C / 50
    hit = None
    for n in range(1, 20 * 50):
        P, _, state = evaluate(F, params, state, dt)
        if hit is None and state[0, M.DAMAGE] >= 0.95:
            hit = n
    assert state[0, M.DAMAGE] == 0.95  # exactly, and it stays
    assert s11(P, F)[0] == pytest.approx(0.05 * YOUNG * 10 * KAPPA0, rel=1e-12)
    if tau_c:  # the rate cap 1/tau_c: at least D_crit tau_c to get there
        assert hit * dt >= 0.95 * TAU_C
    else:
        assert hit == 1


# ------------------------------------------------------------------------------ delay
@pytest.mark.parametrize("a", [1.0, 4.0])
def test_delay_integrator_converges_at_first_order_to_the_closed_form(a):
    """Held strain from the virgin state, constant D_nc (METHOD.md section 8):
    D(t) = D_nc - (1/a) ln(1 + (exp(a D_nc) - 1) exp(-a t / tau_c))."""
    params = params_of("mazars", tau_c=TAU_C, a=a)
    F = uniaxial_stress_F(KAPPA0 + 1.0e-4)
    d_nc = 1.0 - math.exp(-1.0e4 * 1.0e-4)  # A_t = 1: D_t = 1 - exp(-B_t (kappa - kappa0))
    T = 2.0 * TAU_C
    exact = d_nc - math.log1p((math.exp(a * d_nc) - 1.0) * math.exp(-a * T / TAU_C)) / a
    errors = []
    for n in (50, 100, 200, 400):
        state = np.zeros((1, M.N_STATE))
        for _ in range(2 * n):  # dt = tau_c / n, to t = 2 tau_c
            evaluate(F, params, state, TAU_C / n)
        assert state[0, M.STATIC_DAMAGE] == pytest.approx(d_nc, rel=1e-9)
        errors.append(abs(state[0, M.DAMAGE] - exact))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.05)  # explicit Euler: first order
    assert errors[-1] < 2e-3 * exact


def test_fast_ramp_damage_rate_is_capped_by_one_over_tau_c_and_lags_the_static_damage():
    params = params_of("dynamic_scaled_kappa0", tau_c=TAU_C)
    dt = TAU_C / 1000
    n_ramp = 100  # ramp to 5 x threshold in tau_c / 10, then hold
    e_max = 5.0 * CALIBRATIONS["dynamic_scaled_kappa0"]["kappa0"] / K_T_DYNAMIC
    path = np.concatenate([np.linspace(0, e_max, n_ramp + 1)[1:], np.full(8000, e_max)])
    F = uniaxial_stress_F(path)
    state = np.zeros((1, M.N_STATE))
    D, Dnc = [0.0], [0.0]
    for i in range(len(path)):
        evaluate(F[i], params, state, dt)
        D.append(state[0, M.DAMAGE])
        Dnc.append(state[0, M.STATIC_DAMAGE])
    D, Dnc = np.array(D), np.array(Dnc)
    rate = np.diff(D) / dt
    assert rate.max() <= 1.0 / TAU_C and rate.min() >= 0.0
    assert Dnc[n_ramp] > 0.999 and D[n_ramp] < 0.1 * 0.8  # damage rose < 0.1 in tau_c / 10
    assert np.all(D <= Dnc)
    damaging = Dnc[: n_ramp + 1] > 0.0
    assert damaging.sum() > 50 and np.all(D[: n_ramp + 1][damaging] < Dnc[: n_ramp + 1][damaging])
    # hold at D_nc = 1: the closed form reaches 0.99 at t = tau_c ln((e - 1)/(e^0.01 - 1)) = 5.1 tau_c
    reach = (np.argmax(D >= 0.99) - n_ramp) * dt
    assert D[-1] == 0.99 and 4.9 * TAU_C < reach < 5.3 * TAU_C


def test_slow_ramp_damage_follows_the_static_damage():
    """Lag y = D_nc - D: with a ramp whose static damage rate is at most r, y <= y* + dt r,
    y* = -ln(1 - tau_c r)/a (steady lag of the delay law at rate r), so y -> 0 as r -> 0."""
    params = params_of("mazars", tau_c=TAU_C)
    dt = TAU_C / 4
    e_max = KAPPA0 + 2.0e-4  # D_nc = 1 - exp(-2) = 0.865 at the end
    ramps = np.array([1.0e2, 1.0e3, 1.0e4]) * TAU_C
    n_steps = int(round(ramps[-1] / dt)) + int(round(20 * TAU_C / dt))  # + 20 tau_c of hold
    t = dt * np.arange(1, n_steps + 1)
    state = np.zeros((3, M.N_STATE))
    lag = np.zeros(3)
    dnc_prev = np.zeros(3)
    rate = np.zeros(3)
    for ti in t:
        evaluate(uniaxial_stress_F(e_max * np.minimum(ti / ramps, 1.0)), params, state, dt)
        lag = np.maximum(lag, state[:, M.STATIC_DAMAGE] - state[:, M.DAMAGE])
        rate = np.maximum(rate, (state[:, M.STATIC_DAMAGE] - dnc_prev) / dt)
        dnc_prev = state[:, M.STATIC_DAMAGE].copy()
    bound = -np.log1p(-TAU_C * rate) / A_DELAY + dt * rate
    assert np.all(lag <= bound)
    assert np.all(lag[1:] < 0.15 * lag[:-1])  # ~ proportional to the rate
    assert lag[-1] < 1e-3  # measured 6.3e-4 at T = 1e4 tau_c
    np.testing.assert_allclose(state[:, M.DAMAGE], 1.0 - math.exp(-2.0), rtol=1e-6)


# ------------------------------------------------------------------------------ energy
def test_dissipation_closes_the_energy_balance_of_a_loading_unloading_cycle():
    """Work of the stress sum_n (S_n + S_n+1)/2 : (E_n+1 - E_n) = psi + dissipated energy."""
    params = params_of("dynamic_scaled_kappa0")
    e1 = 1.6 * CALIBRATIONS["dynamic_scaled_kappa0"]["kappa0"] / K_T_DYNAMIC
    gaps = []
    for n in (500, 1000):
        path = np.concatenate([np.linspace(0, e1, n), np.linspace(e1, 0.3 * e1, n)[1:]])
        F = uniaxial_stress_F(path)
        E = np.stack([path, -NU * path, -NU * path], axis=-1)
        state = np.zeros((1, M.N_STATE))
        S_prev = np.zeros(3)
        work = 0.0
        for i in range(len(path)):
            P, psi, state = evaluate(F[i], params, state)
            S = np.diag(np.linalg.solve(F[i], P[0]))  # S = F^-1 P, diagonal here
            if i:
                work += 0.5 * (S + S_prev) @ (E[i] - E[i - 1])
            S_prev = S
        w_d = state[0, M.DISSIPATION]
        assert 0.5 < state[0, M.DAMAGE] < 0.99 and w_d > 0.9 * work
        gaps.append(abs(work - psi[0] - w_d) / work)
    # trapezoidal dissipation vs trapezoidal work: second order in the step (measured 3.9e-6,
    # 9.9e-7 at 500, 1000 steps per branch)
    assert gaps[-1] < 2e-6 and 3.5 < gaps[0] / gaps[1] < 4.5


# ------------------------------------------------------------------------------ kernel
def test_results_do_not_depend_on_the_thread_count():
    params = params_of("dynamic", tau_c=TAU_C)
    rng = np.random.default_rng(11)
    F = np.eye(3) + 2e-3 * rng.normal(size=(3000, 3, 3))
    n0 = numba.get_num_threads()
    outs = []
    try:
        for n in sorted({1, numba.config.NUMBA_NUM_THREADS}):
            numba.set_num_threads(n)
            state = np.zeros((len(F), M.N_STATE))
            for _ in range(3):
                P, psi, state = evaluate(F, params, state, TAU_C / 10)
            outs.append((P, psi, state))
    finally:
        numba.set_num_threads(n0)
    for P, psi, state in outs[1:]:
        np.testing.assert_array_equal(P, outs[0][0])
        np.testing.assert_array_equal(psi, outs[0][1])
        np.testing.assert_array_equal(state, outs[0][2])
    assert 0.1 < outs[0][2][:, M.DAMAGE].mean() < 0.9


def test_build_from_a_deck_spec_packs_the_parameters_and_marks_the_damage_column():
    spec = M.Spec.model_validate(
        {"model": "mazars", "density": 2300, "young": "30 GPa", "poisson": 0.22,
         "tensile_strength": "19.3 MPa", "At": 1.0, "Bt": 978.32, "Ac": 1.2, "Bc": 199.67,
         "delay": {"a": 1.0, "tau_c": "8 us"}}
    )  # fmt: skip
    mat = build_material(spec)
    assert (mat.model, mat.n_state, mat.damage_index) == ("mazars", M.N_STATE, M.DAMAGE)
    assert (mat.density, mat.young, mat.poisson) == (2300.0, YOUNG, NU)
    np.testing.assert_array_equal(mat.params, params_of("dynamic", tau_c=TAU_C))
    assert mat.initial_state(4).shape == (4, M.N_STATE)
    no_delay = SimpleNamespace(
        **{**dict(spec), "delay": None, "kappa0": None, "equivalent_strain": "mazars"}
    )
    assert M.build(no_delay).params[12] == 0.0  # tau_c = 0: rate-independent
    with pytest.raises(ValueError, match="critical_damage"):
        M.build(SimpleNamespace(**{**dict(no_delay.__dict__), "critical_damage": 0.0}))
