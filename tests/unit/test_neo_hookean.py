"""The compressible neo-Hookean law: a hyperelastic, objective law with no limit point in compression."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from arlequin.materials import build_material

E, NU = 30e9, 0.22
NH = build_material(SimpleNamespace(model="neo_hookean", density=2300.0, young=E, poisson=NU))
SVK = build_material(SimpleNamespace(model="elastic", density=2300.0, young=E, poisson=NU))
LAM, MU = NH.lame


def _stress(mat, F):
    """(P, psi) of ``mat`` for one F (3, 3) or a batch (n, 3, 3)."""
    F = np.ascontiguousarray(np.asarray(F, dtype=float).reshape(-1, 3, 3))
    P = np.empty_like(F)
    psi = np.empty(F.shape[0])
    mat.stress(F, mat.params, np.zeros((F.shape[0], 0)), 0.0, P, psi)
    return P, psi


def _finite_deformations(n, seed):
    """Random deformation gradients with 0.3 <= stretches <= 1.6 and a finite rotation."""
    rng = np.random.default_rng(seed)
    U = []
    for _ in range(n):
        A = rng.normal(size=(3, 3))
        Qs, _ = np.linalg.qr(A)
        U.append(Qs @ np.diag(rng.uniform(0.3, 1.6, 3)) @ Qs.T)
    R = Rotation.random(n, random_state=seed).as_matrix()
    return np.einsum("nij,njk->nik", R, np.array(U))


def test_parameters_are_the_lame_constants_of_young_and_poisson():
    assert NH.model == "neo_hookean" and NH.n_state == 0
    np.testing.assert_allclose(NH.params, [LAM, MU], rtol=1e-15)
    np.testing.assert_allclose(NH.params, SVK.params, rtol=1e-15)


def test_stress_is_the_derivative_of_the_stored_energy():
    # central differences: truncation h^2 psi''' ~ 1e-12 mu, rounding eps psi / h ~ 1e-10 mu,
    # against |P| ~ mu: a relative error of 1e-7 leaves a margin of 1000
    F = _finite_deformations(6, seed=1)
    P, _ = _stress(NH, F)
    h = 1e-6
    dP = np.empty_like(F)
    for i in range(3):
        for j in range(3):
            Fp, Fm = F.copy(), F.copy()
            Fp[:, i, j] += h
            Fm[:, i, j] -= h
            dP[:, i, j] = (_stress(NH, Fp)[1] - _stress(NH, Fm)[1]) / (2 * h)
    np.testing.assert_allclose(dP, P, rtol=0, atol=1e-7 * MU)


def test_rigid_rotation_gives_zero_stress_and_zero_energy():
    R = Rotation.random(8, random_state=2).as_matrix()
    P, psi = _stress(NH, R)
    # round-off of F - F^-T and of I1 - 3 for an orthogonal F: a few ulp times mu
    np.testing.assert_allclose(P, 0.0, atol=1e-13 * MU)
    np.testing.assert_allclose(psi, 0.0, atol=1e-13 * MU)


def test_small_strain_limit_agrees_with_st_venant_kirchhoff_to_second_order():
    # Both laws are linear elasticity with lambda, mu to first order in the displacement gradient:
    # their difference is c2 eps^2 + c3 eps^3 + ..., so |dP| / eps^2 tends to the constant c2.
    # From eps = 1e-3 to 1e-4 the ratio moves by c3/c2 eps ~ 1e-3 (round-off in dP at eps = 1e-4:
    # 1e-16 mu / (1e-8 mu) ~ 1e-8; measured 3e-4); 0.3 % is ten times the measured shift.
    rng = np.random.default_rng(3)
    G = rng.normal(size=(4, 3, 3))
    ratios = []
    for eps in (1e-2, 1e-3, 1e-4):
        F = np.eye(3) + eps * G
        d = np.abs(_stress(NH, F)[0] - _stress(SVK, F)[0]).max(axis=(1, 2))
        lin = np.abs(_stress(SVK, F)[0]).max(axis=(1, 2))
        assert np.all(d < 20 * eps * lin)  # second order: small against the first-order stress
        ratios.append(d / (eps**2 * (LAM + 2 * MU)))
    np.testing.assert_allclose(ratios[2], ratios[1], rtol=3e-3)
    assert np.all(ratios[1] < 50.0)  # c2 is of the order of (lambda + 2 mu) |G|^2, |G| ~ 3
    assert np.all(ratios[1] > 1e-3)  # and the two laws do differ at second order


def test_stress_is_objective_under_a_superposed_rotation():
    F = _finite_deformations(6, seed=4)
    Q = Rotation.random(6, random_state=5).as_matrix()
    P, psi = _stress(NH, F)
    PQ, psiQ = _stress(NH, np.einsum("nij,njk->nik", Q, F))
    np.testing.assert_allclose(PQ, np.einsum("nij,njk->nik", Q, P), rtol=0, atol=1e-12 * MU)
    np.testing.assert_allclose(psiQ, psi, rtol=1e-12)


def _uniaxial_stress_P11(mat, stretch):
    """P11 under uniaxial stress (P22 = P33 = 0, lateral stretch solved for) at axial ``stretch``."""
    def p22(t):
        return _stress(mat, np.diag([stretch, t, t]))[0][0, 1, 1]
    t = brentq(p22, 0.5, 3.0, xtol=1e-14)
    return _stress(mat, np.diag([stretch, t, t]))[0][0, 0, 0]


def test_uniaxial_compression_stress_falls_monotonically_down_to_stretch_0_2():
    stretches = np.linspace(0.2, 1.0, 41)
    for P11 in (
        [_stress(NH, np.diag([s, 1.0, 1.0]))[0][0, 0, 0] for s in stretches],  # uniaxial strain
        [_uniaxial_stress_P11(NH, s) for s in stretches],  # uniaxial stress
    ):
        assert np.all(np.diff(P11) > 0)  # more compression, more compressive stress
    # St Venant-Kirchhoff has its limit point at stretch 1/sqrt(3) in uniaxial strain:
    # P11 = (lambda + 2 mu) l (l^2 - 1) / 2, whose slope changes sign there
    svk = np.array([_stress(SVK, np.diag([s, 1.0, 1.0]))[0][0, 0, 0] for s in stretches])
    k = np.argmin(svk)
    assert abs(stretches[k] - 1 / np.sqrt(3)) <= 0.02 + 1e-12 and np.any(np.diff(svk) < 0)


def test_energy_grows_without_bound_as_the_volume_vanishes_and_inversion_gives_finite_output():
    J = np.array([1e-1, 1e-3, 1e-6, 1e-9])
    _, psi = _stress(NH, np.array([np.eye(3) * j ** (1 / 3) for j in J]))
    assert np.all(np.diff(psi) > 0) and psi[-1] > 10 * (LAM + MU)
    # det F <= 0 (outside the law's domain): finite zeros, so the solver's det F check reports it
    P, psi = _stress(NH, np.array([np.diag([-0.5, 1.0, 1.0]), np.zeros((3, 3))]))
    assert np.all(P == 0.0) and np.all(psi == 0.0)


CUBE = """
title: one-element cube in uniaxial compression under a dead step force
materials:
  m: {model: MODEL, density: 2300, young: 30 GPa, poisson: 0}
parts:
  c:
    kind: fe
    material: m
    mesh: {box: {min: [0, 0, 0], max: ["1 mm", "1 mm", "1 mm"], cells: [1, 1, 1]}}
    element: hex8_full
constraints:
  - {fix: [x], where: {plane: {x: 0}}}
  - {fix: [y], where: {plane: {y: 0}}}
  - {fix: [z], where: {plane: {z: 0}}}
loads:
  - {force: ["-4800 N", 0, 0], where: {plane: {x: "1 mm"}}, history: step}
time: {end: 2 us, safety: 0.05}
output:
  probes:
    - {name: end, point: ["1 mm", "0.5 mm", "0.5 mm"], quantity: displacement, component: x}
"""


@pytest.mark.parametrize("model", ["neo_hookean", "elastic"])
def test_dead_step_compression_turns_at_the_energy_root_with_neo_hookean_and_collapses_with_svk(model, tmp_path):
    # One fully integrated cube on rollers, poisson 0: the deformation stays homogeneous,
    # F = diag(l, 1, 1) (lambda = 0, so P22 = mu (t - 1/t) = 0 keeps t = 1). The dead nominal
    # stress s0 = 4.8 GPa = 0.32 mu does the work s0 (1 - l) per unit volume; the end turns where
    # it equals psi(l) = mu ((l^2 - 1)/2 - ln l): l = 0.7147. St Venant-Kirchhoff can store at
    # most E/8 (1 - l^2)^2 against the work 0.16 E (1 - l), which never catch up (max of
    # (1 - l)(1 + l)^2 is 1.185 < 1.28): the cube is crushed through and inverts.
    # Safety 0.05: at the turning point of this one-mass oscillator the leapfrog kinetic energy
    # v^(n-1/2).v^(n+1/2) is -(a dt / 2)^2 m / 2 < 0, which the solver's bound (1e-3 of the
    # energy put in) refuses at safety 0.1.
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck_text

    deck = load_deck_text(CUBE.replace("MODEL", model), tmp_path)
    summary = run_deck(deck, tmp_path / "out", quiet=True)
    _, u = summary["_history"]
    if model == "elastic":
        assert not summary["finished"] and "inverted" in summary["error"]
        return
    assert summary["finished"]
    s0 = 4800.0 / 1e-6
    mu = 30e9 / 2
    root = brentq(lambda s: mu * (0.5 * (s * s - 1) - np.log(s)) - s0 * (1 - s), 0.3, 0.99)
    # leapfrog (second order, ~20 steps to the turning point) and the probe sampled once per step:
    # measured 1e-4 off; 1e-3 of the length is the bound
    assert abs((1 + u[:, 0].min() / 1e-3) - root) < 1e-3
