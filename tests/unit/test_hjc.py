"""The Holmquist-Johnson-Cook concrete (arlequin/materials/hjc.py), at single material points.

Imposed deformation gradients: the pressure follows the compaction curve and its unloading
lines, the deviator stays on the pressure-dependent surface, damage is the plastic strain over
the fracture strain, the stress derives from the stored energy on elastic paths, and the law is
objective. The paper's concrete (E 30 GPa, nu 0.22, f_c 115 MPa, T 19.3 MPa) with HJC 1993's
other constants; C = 0 where a test is about the rate-independent surface.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arlequin.materials import hjc as H

YOUNG, NU, FC, T = 30.0e9, 0.22, 115.0e6, 19.3e6
G = YOUNG / (2 * (1 + NU))
KE = YOUNG / (3 * (1 - 2 * NU))
DT = 1e-7


def params(**kw):
    return H.pack_params(YOUNG, NU, FC, T, **kw)


def call(F, p, state, dt=DT):
    P = np.zeros((1, 3, 3))
    psi = np.zeros(1)
    H.hjc_stress(np.ascontiguousarray(np.asarray(F, dtype=float).reshape(1, 3, 3)), p, state, dt, P, psi)
    return P[0], psi[0]


def fresh():
    return np.zeros((1, H.N_STATE))


def hydrostatic(mu):
    """F of a volumetric strain mu = 1/J - 1."""
    return np.eye(3) * (1.0 / (1.0 + mu)) ** (1.0 / 3.0)


def cauchy(F, P):
    return P @ F.T / np.linalg.det(F)


def von_mises(S):
    dev = S - np.trace(S) / 3.0 * np.eye(3)
    return math.sqrt(1.5 * np.sum(dev * dev))


def named(p):
    return dict(zip(H.PARAM_NAMES, p))


def test_hydrostatic_loading_follows_the_elastic_crush_and_dense_curves():
    p = params()
    q = named(p)
    assert q["K_e"] == pytest.approx(KE) and q["mu_c"] == pytest.approx(FC / 3 / KE)
    # the dense curve gives P_l at mu_pl: the crushing line meets it
    mub = (q["mu_pl"] - q["mu_l"]) / (1 + q["mu_l"])
    assert q["K1"] * mub + q["K2"] * mub**2 + q["K3"] * mub**3 == pytest.approx(q["P_l"], rel=1e-12)
    st = fresh()
    mus = np.linspace(0.0, 0.14, 281)
    got = []
    for mu in mus:
        F = hydrostatic(mu)
        P, _ = call(F, p, st)
        sigma = cauchy(F, P)
        got.append(-np.trace(sigma) / 3.0)
        np.testing.assert_allclose(sigma - np.trace(sigma) / 3 * np.eye(3), 0.0, atol=1e-6 * abs(got[-1]) + 1e-3)
    got = np.array(got)
    mu_c, mu_pl = q["mu_c"], q["mu_pl"]
    mub = (mus - q["mu_l"]) / (1 + q["mu_l"])
    want = np.where(
        mus <= mu_c, KE * mus,
        np.where(mus <= mu_pl, q["P_c"] + (q["P_l"] - q["P_c"]) * (mus - mu_c) / (mu_pl - mu_c),
                 q["K1"] * mub + q["K2"] * mub**2 + q["K3"] * mub**3))  # fmt: skip
    np.testing.assert_allclose(got, want, rtol=1e-9)
    np.testing.assert_allclose(st[0, H.PRESSURE], want[-1], rtol=1e-12)


def test_unloading_from_the_crush_region_has_the_interpolated_modulus_and_a_permanent_strain():
    p = params(D1=1e6)  # no damage: the tension cut-off stays at -T
    q = named(p)
    st = fresh()
    mu_max = 0.5 * (q["mu_c"] + q["mu_pl"])
    for mu in np.linspace(0.0, mu_max, 101):
        call(hydrostatic(mu), p, st)
    p_max = st[0, H.PRESSURE]
    f = (mu_max - q["mu_c"]) / (q["mu_pl"] - q["mu_c"])
    k_u = (1 - f) * KE + f * q["K1"]
    for mu in np.linspace(mu_max, mu_max - 0.002, 11)[1:]:
        call(hydrostatic(mu), p, st)
    assert st[0, H.PRESSURE] == pytest.approx(p_max - k_u * 0.002, rel=1e-9)
    assert st[0, H.MU_MAX] == pytest.approx(mu_max)
    assert st[0, H.CRUSH] == pytest.approx(mu_max - p_max / k_u, rel=1e-12)
    # reloading retraces the line up to mu_max, then the crushing line goes on
    call(hydrostatic(mu_max), p, st)
    assert st[0, H.PRESSURE] == pytest.approx(p_max, rel=1e-9)


def test_hydrostatic_tension_is_cut_at_the_tensile_strength_times_one_minus_damage():
    p = params(D1=1e6)
    st = fresh()
    for mu in np.linspace(0.0, -0.01, 51):
        call(hydrostatic(mu), p, st)
    assert st[0, H.PRESSURE] == pytest.approx(-T, rel=1e-12)
    st[0, H.DAMAGE] = 0.75
    call(hydrostatic(-0.01), p, st, dt=0.0)
    assert st[0, H.PRESSURE] == pytest.approx(-0.25 * T, rel=1e-12)


def shear_at_pressure(mu, gammas, p, st, dt=DT):
    """Isochoric simple shear of a point held at volumetric strain mu; returns the last F, P."""
    for g in gammas:
        F = hydrostatic(mu) @ (np.eye(3) + g * np.outer([1, 0, 0], [0, 1, 0]))
        P, _ = call(F, p, st, dt)
    return F, P


def test_shear_under_confinement_stays_on_the_pressure_dependent_surface():
    p = params(C=0.0, D1=1e6)  # rate-independent, no damage: Y = f_c min(S_max, A + B P*^N)
    st = fresh()
    mu = 0.0015  # elastic region: P = K_e mu
    F, P = shear_at_pressure(mu, np.linspace(0.0, 0.03, 301), p, st)
    pr = KE * mu
    assert st[0, H.PRESSURE] == pytest.approx(pr, rel=1e-12)
    S = np.linalg.solve(F, P)
    dev = S + pr * np.linalg.det(F) * np.linalg.inv(F.T @ F)
    y = FC * (0.79 * (1.0 - st[0, H.DAMAGE]) + 1.60 * (pr / FC) ** 0.61)  # D ~ 1e-8 here
    assert von_mises(dev) == pytest.approx(y, rel=1e-9)
    assert st[0, H.PLASTIC] > 0.01


def test_damage_is_the_plastic_strain_over_the_fracture_strain_at_that_pressure():
    p = params(C=0.0)
    st = fresh()
    mu = 0.0015
    shear_at_pressure(mu, np.linspace(0.0, 0.012, 241), p, st)
    pr = KE * mu
    ef = max(0.01, 0.04 * (pr / FC + T / FC) ** 1.0)
    assert 0.0 < st[0, H.DAMAGE] < 1.0
    assert st[0, H.DAMAGE] == pytest.approx(st[0, H.PLASTIC] / ef, rel=1e-12)


def test_a_crushed_point_keeps_its_frictional_strength_and_loses_its_cohesion():
    p = params(C=0.0)
    st = fresh()
    shear_at_pressure(0.0015, np.linspace(0.0, 0.3, 601), p, st)
    assert st[0, H.DAMAGE] == 1.0
    pr = KE * 0.0015
    F, P = shear_at_pressure(0.0015, [0.3001], p, st)
    S = np.linalg.solve(F, P)
    dev = S + pr * np.linalg.det(F) * np.linalg.inv(F.T @ F)
    assert von_mises(dev) == pytest.approx(FC * 1.60 * (pr / FC) ** 0.61, rel=1e-6)
    # and no tension at D = 1
    call(hydrostatic(-0.001), p, st)
    assert st[0, H.PRESSURE] == 0.0


def test_the_rate_term_raises_the_surface():
    slow, fast = fresh(), fresh()
    p = params(D1=1e6)
    gam = np.linspace(0.0, 0.03, 301)
    shear_at_pressure(0.0015, gam, p, slow, dt=1.0)
    shear_at_pressure(0.0015, gam, p, fast, dt=1e-7)
    # the equivalent shear rate of the fast path, sqrt(2/3 |dev dE|^2) / dt with dE_01 = dgamma / 2
    rate = math.sqrt(2.0 / 3.0 * 2 * (0.5 * (gam[1] - gam[0])) ** 2) / 1e-7
    assert fast[0, H.PLASTIC] < slow[0, H.PLASTIC]
    y_slow = FC * (0.79 + 1.60 * (KE * 0.0015 / FC) ** 0.61)
    for st, y in ((slow, y_slow), (fast, y_slow * (1 + 0.007 * math.log(rate)))):
        S = st[0, H.STRESS:H.STRESS + 6]
        # PK2 deviator's von Mises, read from the stored stress at an isochoric shear: small strain
        assert st[0, H.PLASTIC] > 0
        sd = np.array([[S[0], S[3], S[4]], [S[3], S[1], S[5]], [S[4], S[5], S[2]]])
        assert von_mises(sd) == pytest.approx(y, rel=2e-2)


def test_the_stress_derives_from_the_stored_energy_on_an_unloading_line():
    p = params(D1=1e6)
    st = fresh()
    mu_max = 0.03
    for mu in np.linspace(0.0, mu_max, 61):
        call(hydrostatic(mu), p, st)
    F0 = hydrostatic(0.025) @ (np.eye(3) + 0.0004 * np.outer([0, 1, 0], [0, 0, 1]))
    call(F0, p, st)
    base = st.copy()
    P0, _ = call(F0, p, st.copy(), dt=0.0)
    # d psi / dF = P at fixed history (central differences, dt = 0)
    h = 1e-7
    for i in range(3):
        for j in range(3):
            Fp, Fm = F0.copy(), F0.copy()
            Fp[i, j] += h
            Fm[i, j] -= h
            _, psi_p = call(Fp, p, base.copy(), dt=0.0)
            _, psi_m = call(Fm, p, base.copy(), dt=0.0)
            assert (psi_p - psi_m) / (2 * h) == pytest.approx(P0[i, j], rel=1e-5, abs=1e-6 * np.abs(P0).max())


def test_elastic_paths_dissipate_nothing_and_a_crush_cycle_dissipates_its_loop():
    p = params()
    st = fresh()
    path = [hydrostatic(m) @ (np.eye(3) + g * np.outer([1, 0, 0], [0, 1, 0]))
            for m, g in zip(np.linspace(0, 0.0015, 200), np.linspace(0, 0.0005, 200))]  # fmt: skip
    for F in path + path[::-1]:
        call(F, p, st)
    assert abs(st[0, H.DISSIPATION]) < 1e-6 * (KE * 0.0015**2)
    assert st[0, H.DAMAGE] == 0.0
    st = fresh()
    mus = np.linspace(0.0, 0.06, 400)
    for mu in np.concatenate([mus, mus[::-1]]):
        call(hydrostatic(mu), p, st)
    # the loop's area: the work less what is stored at the end, >= 0 and of the loop's order
    q = named(p)
    area = 0.5 * (q["P_c"] + q["P_c"] + (q["P_l"] - q["P_c"]) * 0.06 / q["mu_pl"]) * 0.06
    assert 0.3 * area < st[0, H.DISSIPATION] < 1.2 * area


def test_a_second_call_at_the_same_strain_and_dt_zero_changes_nothing():
    p = params()
    st = fresh()
    F, _ = shear_at_pressure(0.01, np.linspace(0.0, 0.02, 81), p, st)
    P1, psi1 = call(F, p, st, dt=0.0)
    keep = st.copy()
    P2, psi2 = call(F, p, st, dt=0.0)
    assert np.array_equal(P1, P2) and psi1 == psi2 and np.array_equal(keep, st)


def test_a_call_at_dt_zero_after_a_strain_jump_returns_onto_the_surface_and_books_the_drop():
    p = params(C=0.0)
    st = fresh()
    F, _ = shear_at_pressure(0.0015, np.linspace(0.0, 0.002, 41), p, st)
    before = st.copy()
    jump = F @ (np.eye(3) + 0.01 * np.outer([0, 1, 0], [0, 0, 1]))  # a bond broke: F jumps
    # the energy of the jumped strain with the history of the step, then the call
    _, psi = call(jump, p, st, dt=0.0)
    assert st[0, H.PLASTIC] > before[0, H.PLASTIC] and st[0, H.DAMAGE] > before[0, H.DAMAGE]
    dev = st[0, H.ELASTIC:H.ELASTIC + 6]
    q = 2 * G * math.sqrt(1.5 * (dev[:3] @ dev[:3] + 2 * dev[3:] @ dev[3:]))
    pr = st[0, H.PRESSURE]
    assert q == pytest.approx(FC * (0.79 * (1 - st[0, H.DAMAGE]) + 1.60 * (pr / FC) ** 0.61), rel=1e-9)
    # booked: the drop from the elastic energy of the jumped strain (history of the step) to psi
    def sym(v):
        return np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])

    dE = 0.5 * (jump.T @ jump - np.eye(3)) - sym(before[0, H.STRAIN:H.STRAIN + 6])
    de = sym(before[0, H.ELASTIC:H.ELASTIC + 6]) + dE - np.trace(dE) / 3 * np.eye(3)
    psi_el = G * np.sum(de * de) + 0.5 * KE * (1 / np.linalg.det(jump) - 1) ** 2  # elastic region
    assert st[0, H.DISSIPATION] - before[0, H.DISSIPATION] == pytest.approx(psi_el - psi, rel=1e-3)
    keep = st.copy()
    call(jump, p, st, dt=0.0)
    assert np.array_equal(keep, st)


def test_a_rigid_rotation_gives_no_stress_and_rotates_a_loaded_point():
    p = params()
    c, s = math.cos(0.7), math.sin(0.7)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    st = fresh()
    P, psi = call(R, p, st)
    assert np.abs(P).max() < 1e-3 and abs(psi) < 1e-12 and st[0, H.DAMAGE] == 0.0
    a, b = fresh(), fresh()
    F, P = shear_at_pressure(0.02, np.linspace(0.0, 0.02, 41), p, a)
    for g in np.linspace(0.0, 0.02, 41):
        Fg = hydrostatic(0.02) @ (np.eye(3) + g * np.outer([1, 0, 0], [0, 1, 0]))
        PR, _ = call(R @ Fg, p, b)
    np.testing.assert_allclose(PR, R @ P, atol=1e-6 * np.abs(P).max())
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_the_wave_speed_and_stable_step_read_the_locked_bulk_modulus():
    from types import SimpleNamespace

    spec = SimpleNamespace(model="hjc", density=2300.0, young=YOUNG, poisson=NU, compressive_strength=FC,
                           tensile_strength=T, crush_pressure=None, reference_strain_rate=1.0,
                           **{k: v for k, v in H.HJC_1993.items()})  # fmt: skip
    m = H.build(spec)
    assert m.dilatational_wave_speed == pytest.approx(math.sqrt((85e9 + 4 * G / 3) / 2300.0))
    nu_w = (3 * 85e9 - 2 * G) / (2 * (3 * 85e9 + G))
    assert m.wave_poisson == pytest.approx(nu_w)
    from arlequin.materials import elastic

    e = elastic.build(SimpleNamespace(density=2300.0, young=YOUNG, poisson=NU))
    assert e.wave_poisson == NU
    assert e.dilatational_wave_speed == pytest.approx(math.sqrt(YOUNG * (1 - NU) / ((1 + NU) * (1 - 2 * NU)) / 2300))


def test_the_deck_refuses_constants_outside_the_law_with_the_key(tmp_path):
    from arlequin.deck import DeckError, load_deck_text
    from tests.unit.impact_scene import ogive_into_block

    good = "{model: hjc, density: 2300, young: 30 GPa, poisson: 0.22, compressive_strength: 115 MPa, tensile_strength: 19.3 MPa}"
    deck = load_deck_text(ogive_into_block(good), tmp_path)
    assert deck.materials["hsc"].K2 == -171e9
    bad = good.replace("}", ", lock_pressure: 20 MPa}")
    with pytest.raises(DeckError, match="lock_pressure must be > crush_pressure"):
        load_deck_text(ogive_into_block(bad), tmp_path)
    rate = good.replace("}", ", reference_strain_rate: 2 m}")
    with pytest.raises(DeckError, match="reference_strain_rate"):
        load_deck_text(ogive_into_block(rate), tmp_path)


def test_the_energy_balance_of_an_hjc_impact_closes_and_the_struck_material_crushes(tmp_path):
    """The ogive into the block of tests/unit/impact_scene.py, 2 mm, 20 us, HJC concrete with
    bond breaking at D = 1: the balance closes with the dissipation column."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck_text
    from tests.unit.impact_scene import ogive_into_block

    material = ("{model: hjc, density: 2300, young: 30 GPa, poisson: 0.22, compressive_strength: 115 MPa, "
                "tensile_strength: 19.3 MPa}")
    text = ogive_into_block(material).replace("    spacing: 2 mm\n", "    spacing: 2 mm\n    fracture: {criterion: damage}\n")
    keep = {}
    summary = run_deck(load_deck_text(text, tmp_path), tmp_path / "run", quiet=True,
                       after=lambda p, d, model, s: keep.update(model=model))  # fmt: skip
    assert summary["finished"]
    zone = next(z.physics for z in keep["model"].zones if hasattr(z.physics, "neighbours"))
    D = zone.state[:, H.DAMAGE]
    crushed = zone.state[:, H.CRUSH]
    err = summary["energy"]["max_total_energy_error_over_peak_kinetic"]
    print(f"D = 1 at {(D >= 1).sum()} of {len(D)} particles, crushed {(crushed > 0).sum()}, energy error {err:.2e}")
    assert (D >= 1.0).sum() >= 5 and (crushed > 0).sum() >= 10
    assert err < 1e-3
