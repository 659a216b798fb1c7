"""The strength surface of the Mazars law (``materials.<m>.strength``, arlequin/materials/mazars.py).

Single material points under imposed deformation gradients: the deviatoric stress is returned
radially onto Y(p) = f_c min(S_max, A (1 - D) + B (p/f_c)^N) at fixed pressure; the dissipation
column is the step's trapezoidal work less the change of stored energy; a call at dt = 0 (the
refracture's) makes no plastic flow. Damage is switched off (kappa0 = 1) where a test is about
the plasticity alone.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from arlequin.materials import mazars as M

YOUNG, NU, FC = 30.0e9, 0.22, 115.0e6
HJC = (FC, 0.79, 1.60, 0.61, 7.0)
LAM = YOUNG * NU / ((1 + NU) * (1 - 2 * NU))
MU = YOUNG / (2 * (1 + NU))
K = LAM + 2 * MU / 3
DT = 1e-7


def params(strength=HJC, kappa0=1.0, tau_c=0.0):
    """The paper's concrete (B_t, B_c of the dynamic calibration); kappa0 = 1: no damage."""
    return M.pack_params(YOUNG, NU, kappa0, 1.0, 978.32, 1.2, 199.670, tau_c=tau_c, strength=strength)


def call(F, p, state, dt=DT):
    P = np.zeros((1, 3, 3))
    psi = np.zeros(1)
    M.mazars_stress(np.ascontiguousarray(F.reshape(1, 3, 3)), p, state, dt, P, psi)
    return P[0], psi[0]


def pk2(F, P):
    return np.linalg.solve(F, P)


def von_mises_and_pressure(S):
    p = -np.trace(S) / 3.0
    dev = S + p * np.eye(3)
    return math.sqrt(1.5 * np.sum(dev * dev)), p


def shear_path(gammas, squeeze=0.0):
    """F = (I + gamma e_x (x) e_y) diag(1 - squeeze): simple shear on a compressed point."""
    out = []
    for g in gammas:
        F = np.eye(3) * (1.0 - squeeze)
        F[0, 1] += g * (1.0 - squeeze)
        out.append(F)
    return out


def surface(p, D=0.0):
    fc, A, B, N, smax = HJC
    return fc * min(smax, A * (1 - D) + B * max(p / fc, 0.0) ** N)


def test_shear_past_the_surface_stays_on_it_at_the_elastic_pressure():
    prm = params()
    state = np.zeros((1, M.N_STATE_STRENGTH))
    yielded = 0
    for F in shear_path(np.linspace(0.0, 0.03, 61)[1:], squeeze=0.004):
        P, _ = call(F, prm, state)
        S = pk2(F, P)
        q, p = von_mises_and_pressure(S)
        E = 0.5 * (F.T @ F - np.eye(3))
        # the return is deviatoric: the pressure is the elastic one of the total strain
        assert p == pytest.approx(-K * np.trace(E), rel=1e-12)
        assert q <= surface(p) * (1 + 1e-9)
        if state[0, M.PLASTIC:M.PLASTIC + 6].any():
            yielded += 1
            assert q == pytest.approx(surface(p), rel=1e-9)
    assert yielded > 20  # the path goes well past the surface


def test_without_a_reachable_surface_the_stress_and_damage_are_those_of_mazars():
    # a surface far above any stress of the path: the same stress and damage bit for bit
    far = (FC, 1e6, 1e6, 1.0, 1e6)
    kappa0 = 19.3e6 / YOUNG
    with_s, without = params(far, kappa0), params(None, kappa0)
    st1, st0 = np.zeros((1, M.N_STATE_STRENGTH)), np.zeros((1, M.N_STATE))
    for e in np.linspace(0.0, 4e-3, 41)[1:]:
        F = np.diag([1.0 - e, 1.0 + NU * e, 1.0 + NU * e])
        P1, psi1 = call(F, with_s, st1)
        P0, psi0 = call(F, without, st0)
        assert np.array_equal(P1, P0) and psi1 == psi0
        assert np.array_equal(st1[0, :3], st0[0, :3])
    assert st0[0, M.DAMAGE] > 0.1
    # the two dissipation rules (trapezoidal work less stored energy; psi_e dD) agree to first order
    assert st1[0, M.DISSIPATION] == pytest.approx(st0[0, M.DISSIPATION], rel=0.05)


def test_dissipation_is_the_work_less_the_stored_energy_and_never_decreases():
    prm = params(kappa0=19.3e6 / YOUNG, tau_c=8e-6)
    state = np.zeros((1, M.N_STATE_STRENGTH))
    work, S_old, E_old, diss_old = 0.0, np.zeros((3, 3)), np.zeros((3, 3)), 0.0
    gammas = np.concatenate([np.linspace(0, 0.02, 41)[1:], np.linspace(0.02, -0.01, 61)[1:]])
    for F in shear_path(gammas, squeeze=0.003):
        P, psi = call(F, prm, state)
        S = pk2(F, P)
        E = 0.5 * (F.T @ F - np.eye(3))
        work += 0.5 * np.sum((S_old + S) * (E - E_old))
        S_old, E_old = S, E
        diss = state[0, M.DISSIPATION]
        assert diss >= diss_old - 1e-9 * max(work, 1.0)
        diss_old = diss
    assert state[0, M.DAMAGE] > 0.0 and np.abs(state[0, M.PLASTIC:M.PLASTIC + 6]).max() > 1e-3
    assert psi + state[0, M.DISSIPATION] == pytest.approx(work, rel=1e-12)
    assert state[0, M.DISSIPATION] > 0.5 * work  # most of the work of the cycle is dissipated


def test_unloading_from_the_surface_is_elastic_and_leaves_a_plastic_strain():
    prm = params()
    state = np.zeros((1, M.N_STATE_STRENGTH))
    for F in shear_path(np.linspace(0, 0.02, 21)[1:]):
        call(F, prm, state)
    Ep = state[0, M.PLASTIC:M.PLASTIC + 6].copy()
    F = np.eye(3)
    F[0, 1] = 0.019
    P, _ = call(F, prm, state)
    E = 0.5 * (F.T @ F - np.eye(3))
    S = pk2(F, P)
    # elastic unloading: the plastic strain does not move, S = C : (E - E_p)
    assert np.array_equal(state[0, M.PLASTIC:M.PLASTIC + 6], Ep)
    Ee = E - np.array([[Ep[0], Ep[3], Ep[4]], [Ep[3], Ep[1], Ep[5]], [Ep[4], Ep[5], Ep[2]]])
    assert np.allclose(S, LAM * np.trace(Ee) * np.eye(3) + 2 * MU * Ee, rtol=0, atol=1e-9 * FC)


def test_a_second_call_at_the_same_strain_and_dt_zero_changes_nothing():
    prm = params(kappa0=19.3e6 / YOUNG, tau_c=8e-6)
    state = np.zeros((1, M.N_STATE_STRENGTH))
    for F in shear_path(np.linspace(0, 0.02, 21)[1:], squeeze=0.003):
        P, psi = call(F, prm, state)
    before = state.copy()
    P2, psi2 = call(F, prm, state, dt=0.0)
    assert np.array_equal(P2, P) and psi2 == psi and np.array_equal(state, before)


def test_a_rotation_of_the_plastic_point_rotates_its_stress():
    prm = params()
    st_a = np.zeros((1, M.N_STATE_STRENGTH))
    st_b = np.zeros((1, M.N_STATE_STRENGTH))
    c, s = math.cos(0.7), math.sin(0.7)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    for F in shear_path(np.linspace(0, 0.02, 21)[1:], squeeze=0.002):
        Pa, _ = call(F, prm, st_a)
        Pb, _ = call(R @ F, prm, st_b)
    assert np.allclose(Pb, R @ Pa, rtol=0, atol=1e-12 * np.abs(Pa).max())


def test_the_damage_shrinks_the_surface():
    # Y = f_c (A (1 - D) + B (p/f_c)^N): at the same pressure a damaged point is weaker
    prm = params()
    lo = M.strength_surface(50e6, 0.5, prm)
    hi = M.strength_surface(50e6, 1.0, prm)
    assert hi - lo == pytest.approx(FC * 0.79 * 0.5, rel=1e-12)
    assert M.strength_surface(1e12, 1.0, prm) == pytest.approx(7.0 * FC, rel=1e-12)
    assert M.strength_surface(-1e6, 1.0, prm) == pytest.approx(0.79 * FC, rel=1e-12)


def test_the_deck_key_gives_the_holmquist_johnson_cook_constants():
    from types import SimpleNamespace

    spec = M.Spec.model_validate({
        "model": "mazars", "density": 2300, "young": "30 GPa", "poisson": 0.22,
        "tensile_strength": "19.3 MPa", "At": 1.0, "Bt": 978.32, "Ac": 1.2, "Bc": 199.670,
        "strength": {"compressive_strength": "115 MPa"},
    })  # fmt: skip
    mat = M.build(spec)
    assert mat.n_state == M.N_STATE_STRENGTH == len(mat.state_names)
    names = M.PARAM_NAMES
    got = [mat.params[names.index(k)] for k in ("fc", "strength_A", "strength_B", "strength_N", "strength_max")]
    assert got == pytest.approx(list(HJC), rel=1e-15)
    assert M.build(SimpleNamespace(**{**spec.__dict__, "strength": None})).n_state == M.N_STATE
    with pytest.raises(ValueError, match="strength"):
        M.pack_params(YOUNG, NU, 1e-3, 1.0, 1.0, 1.0, 1.0, strength=(FC, -1.0, 1.6, 0.61, 7.0))


def test_the_energy_balance_of_a_strength_limited_impact_closes(tmp_path):
    """The ogive into a Mazars block (tests/unit/impact_scene.py), 2 mm, 20 us, with the surface:
    the points flow, and the dissipation column keeps the balance closed."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck_text
    from tests.unit.impact_scene import ogive_into_block

    material = ("{model: mazars, density: 2300, young: 30 GPa, poisson: 0.22, tensile_strength: 19.3 MPa, "
                "At: 1.0, Bt: 978.32, Ac: 1.2, Bc: 199.670, delay: {a: 1.0, tau_c: 8 us}, "
                "strength: {compressive_strength: 115 MPa}}")
    keep = {}
    summary = run_deck(load_deck_text(ogive_into_block(material), tmp_path), tmp_path / "run", quiet=True,
                       after=lambda p, d, model, s: keep.update(model=model))
    assert summary["finished"]
    zone = next(z.physics for z in keep["model"].zones if hasattr(z.physics, "neighbours"))
    plastic = np.abs(zone.state[:, M.PLASTIC:M.PLASTIC + 6]).max(axis=1)
    print(f"{(plastic > 0).sum()} of {len(plastic)} particles flowed; energy error "
          f"{summary['energy']['max_total_energy_error_over_peak_kinetic']:.2e}")
    assert (plastic > 1e-3).sum() >= 10
    assert summary["energy"]["max_total_energy_error_over_peak_kinetic"] < 1e-3
