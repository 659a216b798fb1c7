"""Physical properties of the FE zone's 8-node hexahedra (hex8_reduced and hex8_full)."""

from __future__ import annotations

from types import SimpleNamespace

import numba
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from arlequin.fe.kernels import HOURGLASS_BASE, hourglass_gammas
from arlequin.fe.mesh import MeshError, box_mesh
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material

E_CONCRETE = 30e9
RHO = 2300.0
H = 1e-3  # element size, m
ELEMENTS = ["hex8_reduced", "hex8_full"]


def concrete(nu=0.22):
    return build_material(
        SimpleNamespace(model="elastic", density=RHO, young=E_CONCRETE, poisson=nu)
    )


def distorted_box(cells=(4, 4, 4), amplitude=0.2, seed=1):
    """Box of H-sized cells with interior nodes moved randomly by up to amplitude*H."""
    X, conn = box_mesh([0, 0, 0], np.asarray(cells) * H, cells)
    lo, hi = X.min(axis=0), X.max(axis=0)
    interior = np.all((X > lo + 1e-12) & (X < hi - 1e-12), axis=1)
    rng = np.random.default_rng(seed)
    X = X.copy()
    X[interior] += rng.uniform(-amplitude * H, amplitude * H, (interior.sum(), 3))
    return X, conn, interior


def svk_pk1(F, lam, mu):
    Ell = 0.5 * (F.T @ F - np.eye(3))
    S = lam * np.trace(Ell) * np.eye(3) + 2 * mu * Ell
    return F @ S


def rotation(angle_deg, axis):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    Kx = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    t = np.radians(angle_deg)
    return np.eye(3) + np.sin(t) * Kx + (1 - np.cos(t)) * Kx @ Kx


def linear_stiffness(zone, eps=1e-6 * H):
    """Tangent stiffness at u = 0 by central differences of f_int, column by column (dense).

    SVK forces are cubic in u, so the central difference is exact to O(eps^2 / H^2).
    """
    n = zone.X.size
    Km = np.zeros((n, n))
    fp = np.zeros_like(zone.X)
    fm = np.zeros_like(zone.X)
    u = np.zeros_like(zone.X)
    for col in range(n):
        u.flat[col] = eps
        zone.internal_forces(u, None, 0.0, fp)
        u.flat[col] = -eps
        zone.internal_forces(u, None, 0.0, fm)
        u.flat[col] = 0.0
        Km[:, col] = ((fp - fm) / (2 * eps)).ravel()
    return 0.5 * (Km + Km.T)


# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("element", ELEMENTS)
@pytest.mark.parametrize("strain", [1e-6, 0.08])
def test_patch_test_linear_field_gives_exact_uniform_stress(element, strain):
    """u = (F0 - I) X + c on a distorted mesh: F = F0 and P = P_SVK(F0) at every point, zero
    force at interior nodes (discrete divergence of a uniform stress), zero hourglass energy;
    at small strain P is the linear-elastic stress of the symmetric gradient."""
    mat = concrete()
    lam, mu = mat.lame
    X, conn, interior = distorted_box()
    zone = FEZone.build(X, conn, element, mat, None, 0.05)
    G = strain * np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.25, 0.05, 0.7]])
    F0 = np.eye(3) + G
    u = X @ G.T + np.array([1e-4, -2e-4, 3e-4])
    f = np.zeros_like(X)
    zone.internal_forces(u, None, 1e-9, f)

    np.testing.assert_allclose(zone.F, np.broadcast_to(F0, zone.F.shape), rtol=0, atol=1e-14)
    P0 = svk_pk1(F0, lam, mu)
    scale = np.abs(P0).max()
    # F carries a few ulps of absolute error, and so does E = (F^T F - I) / 2: P is exact to
    # (lambda + 2 mu) times a few ulps, whatever the strain
    atol = 16 * np.finfo(float).eps * (lam + 2 * mu) + 1e-13 * scale
    np.testing.assert_allclose(zone.P, np.broadcast_to(P0, zone.P.shape), rtol=0, atol=atol)
    if strain < 1e-5:  # linear elasticity, relative error O(strain)
        eps = 0.5 * (G + G.T)
        sig = lam * np.trace(eps) * np.eye(3) + 2 * mu * eps
        np.testing.assert_allclose(P0, sig, rtol=0, atol=5 * strain * scale)
    # an interior node sums 8 element forces ~ P H^2: what is left is the error on P
    assert np.abs(f[interior]).max() < 8 * atol * H**2
    assert np.abs(f[~interior]).max() > 1e-3 * scale * H**2  # the boundary carries the traction
    assert zone.hourglass_energy() < 1e-24 * scale * H**3
    # the stored energy is that of the uniform state; E carries a relative error eps/strain
    Ell = 0.5 * (F0.T @ F0 - np.eye(3))
    psi0 = 0.5 * lam * np.trace(Ell) ** 2 + mu * np.sum(Ell * Ell)
    rtol = 64 * np.finfo(float).eps / strain
    np.testing.assert_allclose(zone.strain_energy(), psi0 * 64 * H**3, rtol=rtol)


@pytest.mark.parametrize("element", ELEMENTS)
def test_rigid_translation_and_finite_rotation_give_zero_stress_and_zero_hourglass_force(element):
    """u = (R - I) X + t with a 30 degree rotation: F = R, no stress, no force, and the FB
    hourglass vectors (orthogonal to every linear field) see no hourglass deformation."""
    mat = concrete()
    X, conn, _ = distorted_box()
    zone = FEZone.build(X, conn, element, mat, None, 0.05)
    R = rotation(30.0, [1.0, 2.0, 3.0])
    u = X @ (R - np.eye(3)).T + np.array([0.01, -0.02, 0.005])
    f = np.zeros_like(X)
    zone.internal_forces(u, None, 1e-9, f)
    np.testing.assert_allclose(zone.F, np.broadcast_to(R, zone.F.shape), rtol=0, atol=1e-14)
    assert np.abs(zone.P).max() < 1e-13 * E_CONCRETE
    assert np.abs(f).max() < 1e-13 * E_CONCRETE * H**2
    fh = np.empty_like(X)
    zone.hourglass_forces(u, fh)
    assert np.abs(fh).max() < 1e-13 * E_CONCRETE * H**2
    assert zone.hourglass_energy() < 1e-26 * E_CONCRETE * H**3
    assert zone.strain_energy() < 1e-26 * E_CONCRETE * H**3
    np.testing.assert_allclose(zone.element_stress(), 0.0, atol=1e-13 * E_CONCRETE)


def test_hourglass_gammas_are_orthogonal_to_linear_fields_and_reproduce_the_base_on_a_cube():
    X, conn, _ = distorted_box((2, 2, 2), amplitude=0.25)
    zone = FEZone.build(X, conn, "hex8_reduced", concrete(), None, 0.05)
    g = hourglass_gammas(zone.grad[:, 0], zone.hg_c)  # (ne, 4, 8)
    xe = X[conn]
    np.testing.assert_allclose(g.sum(axis=2), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.einsum("eka,eaj->ekj", g, xe), 0.0, atol=1e-17)
    Xc, connc = box_mesh([0, 0, 0], [H, H, H], [1, 1, 1])
    zc = FEZone.build(Xc, connc, "hex8_reduced", concrete(), None, 0.05)
    np.testing.assert_allclose(
        hourglass_gammas(zc.grad[:, 0], zc.hg_c)[0], HOURGLASS_BASE / 8, atol=1e-15
    )


@pytest.mark.parametrize("mode", range(4))
@pytest.mark.parametrize("component", range(3))
def test_hourglass_mode_has_zero_energy_without_control_and_is_restored_with_it(mode, component):
    """On a cube, u_a = d Gamma_ka e_i is invisible to the one-point element (F = I); with
    control its energy is kappa d^2 / 2 and the force kappa d Gamma_k / 8 opposes it."""
    X, conn = box_mesh([0, 0, 0], [H, H, H], [1, 1, 1])
    mat = concrete()
    d = 1e-6
    u = np.zeros_like(X)
    u[conn[0], component] = d * HOURGLASS_BASE[mode]
    f = np.zeros_like(X)

    free = FEZone.build(X, conn, "hex8_reduced", mat, None, 0.0)
    free.internal_forces(u, None, 1e-9, f)
    np.testing.assert_allclose(free.F[0], np.eye(3), rtol=0, atol=1e-15)
    assert free.strain_energy() == pytest.approx(0.0, abs=1e-30)
    assert np.abs(f).max() < 1e-12 * E_CONCRETE * H * d

    ctl = FEZone.build(X, conn, "hex8_reduced", mat, None, 0.05)
    ctl.internal_forces(u, None, 1e-9, f)
    kappa = ctl.hg_kappa[0]
    lam, mu = mat.lame
    assert kappa == pytest.approx(0.05 * (lam + 2 * mu) * 1.5 * H, rel=1e-12)
    assert ctl.hourglass_energy() == pytest.approx(0.5 * kappa * d**2, rel=1e-12)
    expected = np.zeros_like(X)
    expected[conn[0], component] = kappa * d * HOURGLASS_BASE[mode] / 8
    np.testing.assert_allclose(f, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    assert np.sum(f * u) > 0.0  # resisting: the force does positive work against u


def _run_global_hourglass_mode(hourglass, n_steps):
    """Free 3x3x3 cube mesh launched in the global x-y-z checkerboard of x velocities."""
    X, conn = box_mesh([0, 0, 0], [3 * H] * 3, [3, 3, 3])
    zone = FEZone.build(X, conn, "hex8_reduced", concrete(), None, hourglass)
    ijk = np.rint(X / H).astype(int)
    sign = (-1.0) ** ijk.sum(axis=1)
    v0 = 1e-3
    m = zone.lumped_mass()
    u = np.zeros_like(X)
    v = np.zeros_like(X)
    v[:, 0] = v0 * sign
    a = np.zeros_like(X)
    f = np.zeros_like(X)
    dt = 0.5 * zone.stable_dt(None, None)
    amp, energy = [], []
    e_n = 0.0
    for _ in range(n_steps):
        v_old = v.copy()
        v += dt * a
        if amp:  # leapfrog kinetic energy at t_n with the stored energy at u_n
            energy.append(0.5 * np.sum(m[:, None] * v_old * v) + e_n)
        u += dt * v
        zone.internal_forces(u, None, dt, f)
        e_n = zone.strain_energy() + zone.hourglass_energy()
        a[:] = -f / m[:, None]
        amp.append(u[:, 0] * sign)
    return zone, np.array(amp), np.array(energy), dt, v0


def test_hourglass_control_turns_the_zero_energy_mode_into_an_energy_conserving_oscillation():
    """Each element of the checkerboard mode carries Q = d in the xi-eta-zeta mode; with lumped
    masses it is an exact eigenmode, omega^2 = kappa / (rho V). Without control the nodes drift
    at constant velocity (zero energy); with control they follow the central-difference
    oscillator u_n = v0 dt sin(n theta) / sin(theta), cos(theta) = 1 - omega^2 dt^2 / 2."""
    n = 120
    _, amp, _, dt, v0 = _run_global_hourglass_mode(0.0, n)
    t = dt * np.arange(1, n + 1)
    np.testing.assert_allclose(amp, np.broadcast_to((v0 * t)[:, None], amp.shape), rtol=1e-9)

    zone, amp, energy, dt, v0 = _run_global_hourglass_mode(0.05, n)
    omega2 = zone.hg_kappa[0] / (RHO * H**3)
    theta = np.arccos(1 - 0.5 * omega2 * dt**2)
    exact = v0 * dt * np.sin(theta * np.arange(1, n + 1)) / np.sin(theta)
    A = v0 * dt / np.sin(theta)
    np.testing.assert_allclose(
        amp, np.broadcast_to(exact[:, None], amp.shape), rtol=0, atol=1e-9 * A
    )
    assert np.ptp(energy) < 1e-9 * energy[0]


@pytest.mark.parametrize("element", ELEMENTS)
def test_internal_forces_sum_to_zero_for_any_displacement(element):
    """sum_a grad N_a = 0 and sum_a gamma_ka = 0: internal forces conserve linear momentum."""
    X, conn, _ = distorted_box()
    zone = FEZone.build(X, conn, element, concrete(), None, 0.05)
    u = np.random.default_rng(3).normal(scale=0.03 * H, size=X.shape)
    f = np.zeros_like(X)
    zone.internal_forces(u, None, 1e-9, f)
    assert np.abs(f.sum(axis=0)).max() < 1e-13 * np.abs(f).sum()


def test_lumped_mass_sums_to_weighted_rho_v_and_weights_scale_everything():
    mat = concrete()
    X, conn, _ = distorted_box()
    ne = conn.shape[0]
    alpha = np.where(np.arange(ne) % 3 == 0, 0.001, 1.0)
    zone = FEZone.build(X, conn, "hex8_reduced", mat, alpha, 0.05)
    m = zone.lumped_mass()
    assert np.all(m > 0)
    # boundary nodes are unmoved, so the elements still fill the 4 mm box exactly
    np.testing.assert_allclose(zone.element_volumes.sum(), 64 * H**3, rtol=1e-13)
    np.testing.assert_allclose(m.sum(), RHO * np.sum(alpha * zone.element_volumes), rtol=1e-13)

    # a power-of-two weight scales forces, energies and masses exactly
    u = np.random.default_rng(4).normal(scale=0.01 * H, size=X.shape)
    for element in ELEMENTS:
        one = FEZone.build(X, conn, element, mat, None, 0.05)
        quarter = FEZone.build(X, conn, element, mat, np.full(ne, 0.25), 0.05)
        f1, fq = np.zeros_like(X), np.zeros_like(X)
        one.internal_forces(u, None, 1e-9, f1)
        quarter.internal_forces(u, None, 1e-9, fq)
        np.testing.assert_array_equal(fq, 0.25 * f1)
        np.testing.assert_array_equal(quarter.lumped_mass(), 0.25 * one.lumped_mass())
        assert quarter.strain_energy() == 0.25 * one.strain_energy()
        assert quarter.hourglass_energy() == 0.25 * one.hourglass_energy()
        np.testing.assert_array_equal(quarter.element_stress(), one.element_stress())


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("element", ELEMENTS)
def test_results_are_bit_identical_with_one_and_two_threads_and_serial_kernels(element):
    X, conn, _ = distorted_box((7, 5, 3))
    zones = {
        p: FEZone.build(X, conn, element, concrete(), None, 0.05, parallel=p) for p in (True, False)
    }
    u = np.random.default_rng(5).normal(scale=0.02 * H, size=X.shape)
    before = numba.get_num_threads()
    out = []
    try:
        for threads, par in ((1, True), (2, True), (2, False), (1, True)):
            numba.set_num_threads(threads)
            zone = zones[par]
            f = np.zeros_like(X)
            zone.internal_forces(u, None, 1e-9, f)
            out.append((f, zone.P.copy(), zone.strain_energy(), zone.hourglass_energy()))
    finally:
        numba.set_num_threads(before)
    for f, P, es, eh in out[1:]:
        np.testing.assert_array_equal(f, out[0][0])
        np.testing.assert_array_equal(P, out[0][1])
        assert es == out[0][2] and eh == out[0][3]


@pytest.mark.parametrize("element", ELEMENTS)
def test_stable_dt_of_unit_cubes_is_edge_over_wave_speed_and_critical_for_zero_poisson(element):
    """L_e = V / A_max = h for cubes. With nu = 0 the highest mode of a cube mesh is the 1D
    odd-even axial mode, omega = 2 c_d / h, so dt_crit = 2 / omega_max = h / c_d exactly."""
    mat = concrete(nu=0.0)
    X, conn = box_mesh([0, 0, 0], [3 * H, 2 * H, 2 * H], [3, 2, 2])
    zone = FEZone.build(X, conn, element, mat, None, 0.05)
    np.testing.assert_allclose(zone.char_length, H, rtol=1e-14)
    assert zone.stable_dt(None, None) == pytest.approx(H / mat.dilatational_wave_speed, rel=1e-14)
    Km = linear_stiffness(zone)
    s = 1.0 / np.sqrt(np.repeat(zone.lumped_mass(), 3))
    omega_max = np.sqrt(sla.eigvalsh(s[:, None] * Km * s[None, :]).max())
    assert 2.0 / omega_max == pytest.approx(zone.stable_dt(None, None), rel=1e-7)


@pytest.mark.parametrize("element", ELEMENTS)
def test_element_stress_is_cauchy_stress_of_a_uniaxial_stretch(element):
    mat = concrete()
    lam, mu = mat.lame
    X, conn = box_mesh([0, 0, 0], [2 * H, H, H], [2, 1, 1])
    zone = FEZone.build(X, conn, element, mat, None, 0.05)
    s = 1.1
    u = np.zeros_like(X)
    u[:, 0] = (s - 1.0) * X[:, 0]
    zone.internal_forces(u, None, 1e-9, np.zeros_like(X))
    e11 = 0.5 * (s * s - 1.0)
    S11 = (lam + 2 * mu) * e11
    S22 = lam * e11
    expected = np.array([s * S11, S22 / s, S22 / s, 0.0, 0.0, 0.0])  # sigma = F S F^T / J
    np.testing.assert_allclose(
        zone.element_stress(), np.tile(expected, (2, 1)), rtol=0, atol=1e-9 * S11
    )


@pytest.mark.parametrize("element", ELEMENTS)
def test_min_det_F_reports_the_compressed_element(element):
    X, conn = box_mesh([0, 0, 0], [3 * H, H, H], [3, 1, 1])
    zone = FEZone.build(X, conn, element, concrete(), None, 0.05)
    u = np.zeros_like(X)
    u[np.isclose(X[:, 0], 2 * H), 0] = -0.7 * H  # element 1 shortens to 0.3 H (J = 0.3)
    zone.internal_forces(u, None, 1e-9, np.zeros_like(X))
    J, e = zone.min_det_F()
    assert e == 1 and J == pytest.approx(0.3, rel=1e-12)


def test_build_rejects_inverted_elements_and_bad_weights():
    X, conn = box_mesh([0, 0, 0], [H, H, H], [1, 1, 1])
    mirrored = conn[:, [0, 3, 2, 1, 4, 7, 6, 5]]
    with pytest.raises(MeshError, match="non-positive corner Jacobian"):
        FEZone.build(X, mirrored, "hex8_reduced", concrete(), None, 0.05)
    with pytest.raises(ValueError, match="weights"):
        FEZone.build(X, conn, "hex8_full", concrete(), np.zeros(1), 0.05)
    with pytest.raises(ValueError, match="unknown element"):
        FEZone.build(X, conn, "hex27", concrete(), None, 0.05)


def _cantilever_tip_deflection(hourglass, cells=(18, 3, 3)):
    """Static tip deflection of a clamped 36 x 5 x 5 mm concrete beam under 3 N (linear)."""
    L, b = 0.036, 0.005
    X, conn = box_mesh([0, 0, 0], [L, b, b], cells)
    zone = FEZone.build(X, conn, "hex8_reduced", concrete(nu=0.0), None, hourglass)
    nx, ny, nz = cells
    ijk = np.rint(X / (np.array([L, b, b]) / cells)).astype(int)
    # sparse stiffness by central differences, perturbing nodes 3 apart together (colouring):
    # a node's column is the force on its 27 structured neighbours
    eps = 1e-6 * L / nx
    rows, cols, vals = [], [], []
    fp, fm = np.zeros_like(X), np.zeros_like(X)
    colour = (ijk % 3) @ np.array([1, 3, 9])
    offsets = np.stack(np.meshgrid(*[[-1, 0, 1]] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    for c in range(27):
        sel = np.flatnonzero(colour == c)
        for comp in range(3):
            u = np.zeros_like(X)
            u[sel, comp] = eps
            zone.internal_forces(u, None, 0.0, fp)
            zone.internal_forces(-u, None, 0.0, fm)
            d = (fp - fm) / (2 * eps)
            for off in offsets:
                t = ijk[sel] + off
                ok = np.all((t >= 0) & (t <= cells), axis=1)
                nb = t[ok] @ np.array([1, nx + 1, (nx + 1) * (ny + 1)])
                for r in range(3):
                    rows.append(3 * nb + r)
                    cols.append(3 * sel[ok] + comp)
                    vals.append(d[nb, r])
    n = X.size
    Km = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), (n, n))
    clamped = np.flatnonzero(ijk[:, 0] == 0)
    free = np.setdiff1d(np.arange(n), (3 * clamped[:, None] + np.arange(3)).ravel())
    tip = np.flatnonzero(ijk[:, 0] == nx)
    w = np.where(np.isin(ijk[tip, 1], [0, ny]), 0.5, 1.0) * np.where(
        np.isin(ijk[tip, 2], [0, nz]), 0.5, 1.0
    )
    w /= w.sum()
    f = np.zeros(n)
    f[3 * tip + 2] = -3.0 * w  # consistent load: excites no hourglass pattern
    u = np.zeros(n)
    u[free] = spl.spsolve(Km[free][:, free].tocsc(), f[free])
    return -np.sum(u[3 * tip + 2] * w)


def test_default_hourglass_control_barely_stiffens_cantilever_bending():
    """Bending loads the hourglass modes of each element in proportion to its share of the
    curvature, so their added stiffness kappa (about 6 % of an element's own bending stiffness
    at c_hg = 0.05) weighs roughly as 1/n^2 with n elements through the thickness: with n = 3
    the tip deflection must move by under 2 % (1.2 % measured; 0.3 % with n = 5)."""
    free = _cantilever_tip_deflection(1e-4)
    default = _cantilever_tip_deflection(0.05)
    assert 0.0 < (free - default) / free < 0.02
