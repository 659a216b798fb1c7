"""Physical properties of the total-Lagrangian SPH zone (METHOD.md sections 5-6)."""

from __future__ import annotations

from types import SimpleNamespace

import numba
import numpy as np
import pytest
from numba import njit, prange

from arlequin.materials import build_material
from arlequin.materials.base import Material
from arlequin.sph.particles import lattice_points
from arlequin.sph.spectrum import lattice_dispersion
from arlequin.sph.zone import SPHError, SPHZone

S = 1e-3  # spacing (m)
E, NU, RHO = 30e9, 0.22, 2300.0


def concrete(nu=NU):
    return build_material(SimpleNamespace(model="elastic", density=RHO, young=E, poisson=nu))


@njit(cache=True, parallel=True)
def _linear_stress(F, params, state, dt, P, psi):
    """Small-strain linear elasticity P = lambda tr(H) I + mu (H + H^T), H = F - I: an exactly
    quadratic energy, so that energy and gradient checks are not blurred by nonlinearity."""
    lam, mu = params[0], params[1]
    for q in prange(F.shape[0]):
        tr = F[q, 0, 0] + F[q, 1, 1] + F[q, 2, 2] - 3.0
        e = 0.0
        for a in range(3):
            for b in range(3):
                eps = 0.5 * (F[q, a, b] + F[q, b, a]) - (1.0 if a == b else 0.0)
                P[q, a, b] = 2.0 * mu * eps + (lam * tr if a == b else 0.0)
                e += eps * eps
        psi[q] = 0.5 * lam * tr * tr + mu * e


def linear_material(nu=NU):
    lam = E * nu / ((1 + nu) * (1 - 2 * nu))
    mu = E / (2 * (1 + nu))
    return Material("linear_test", RHO, E, nu, np.array([lam, mu]), 0, _linear_stress)


def block(shape=(6, 6, 6), h_ratio=1.0, kernel="cubic_spline", hourglass=1.0,
          viscosity=(0.0, 0.0), weight=1.0, nu=NU, material=None):  # fmt: skip
    X = lattice_points([0, 0, 0], np.array(shape) * S, S)
    n = X.shape[0]
    mat = concrete(nu) if material is None else material
    return SPHZone.build(X, np.full(n, S**3), h_ratio * S, kernel, mat,
                         np.full(n, weight), hourglass, viscosity)  # fmt: skip


def forces_at(zone, u, v=None):
    f = np.zeros_like(u)
    zone.internal_forces(u, np.zeros_like(u) if v is None else v, 1e-8, f)
    return f


def lattice_index(zone):
    return np.rint(zone.X / S - 0.5).astype(int)


def checkerboard(zone):
    return (-1.0) ** lattice_index(zone).sum(axis=1)


# ------------------------------------------------------------------------ consistency


@pytest.mark.parametrize("kernel", ["cubic_spline", "wendland_c2"])
@pytest.mark.parametrize("h_ratio", [1.0, 1.3])
def test_linear_displacement_gives_exact_deformation_gradient_at_every_particle(kernel, h_ratio):
    zone = block(h_ratio=h_ratio, kernel=kernel)
    A = np.array([[0.012, -0.02, 0.031], [0.005, -0.011, 0.02], [-0.007, 0.03, 0.009]])
    u = zone.X @ A.T + np.array([1e-4, -2e-4, 3e-4])
    forces_at(zone, u)
    err = np.abs(zone.deformation_gradient() - (np.eye(3) + A)).max(axis=(1, 2))
    corners = zone.neighbour_counts() == zone.neighbour_counts().min()
    assert corners.sum() == 8
    assert err[corners].max() < 1e-10 and err.max() < 1e-10
    assert zone.hourglass_energy() < 1e-20 * E * S**3


def test_rigid_translation_gives_zero_stress_and_zero_force():
    zone = block(viscosity=(0.06, 1.5))
    u = np.tile([3e-4, -1e-4, 2e-4], (zone.n_particles, 1))
    v = np.tile([10.0, -5.0, 2.0], (zone.n_particles, 1))
    f = forces_at(zone, u, v)
    assert np.all(f == 0.0)
    assert np.all(zone.particle_stress() == 0.0)
    assert zone.strain_energy() == 0.0 and zone.hourglass_energy() == 0.0


def test_finite_rigid_rotation_gives_zero_stress_and_zero_hourglass_force():
    zone = block(h_ratio=1.0, hourglass=1.0)
    th = np.pi / 6
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    R = R @ np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
    c = zone.X.mean(axis=0)
    u = (zone.X - c) @ R.T + c - zone.X + 1e-3
    f = forces_at(zone, u)
    np.testing.assert_allclose(zone.deformation_gradient(), np.broadcast_to(R, (zone.n_particles, 3, 3)),
                               rtol=0, atol=1e-13)  # fmt: skip
    # round-off scale: a unit strain gives stresses ~E and forces ~E s^2
    assert np.abs(zone.particle_stress()).max() < 1e-12 * E
    assert np.abs(f).max() < 1e-12 * E * S**2
    assert zone.hourglass_energy() < 1e-24 * E * S**3


def test_uniform_stretch_stores_the_weighted_strain_energy_and_uniaxial_stress():
    zone = block(weight=0.999, nu=0.0)
    eps = 1e-4
    u = zone.X * np.array([eps, 0.0, 0.0])
    forces_at(zone, u)
    Exx = eps + 0.5 * eps * eps  # Green-Lagrange
    psi = 0.5 * E * Exx**2  # nu = 0: lambda = 0, mu = E/2
    vol = zone.n_particles * S**3
    assert abs(zone.strain_energy() - 0.999 * vol * psi) < 1e-12 * vol * psi
    sig = zone.particle_stress()
    # Cauchy sigma_xx = F S F^T / J = (1 + eps)^2 E Exx / (1 + eps)
    np.testing.assert_allclose(sig[:, 0], (1 + eps) * E * Exx, rtol=1e-12)
    assert np.abs(sig[:, 1:]).max() < 1e-12 * E * eps
    np.testing.assert_allclose(zone.mass, 0.999 * RHO * S**3, rtol=1e-15)


# ------------------------------------------------------------------------ conservation


def random_state(zone, seed=3):
    rng = np.random.default_rng(seed)
    u = rng.normal(scale=1e-3 * S, size=(zone.n_particles, 3))
    v = rng.normal(scale=5.0, size=(zone.n_particles, 3))
    return u, v


def test_internal_forces_conserve_linear_and_angular_momentum():
    X = lattice_points([0, 0, 0], [6 * S, 5 * S, 7 * S], S)
    n = X.shape[0]
    weight = np.where(X[:, 0] > 3 * S, 0.999, 1.0)
    zone = SPHZone.build(X, np.full(n, S**3), S, "cubic_spline", concrete(), weight, 1.0,
                         (0.06, 1.5))  # fmt: skip
    u, v = random_state(zone)
    f = forces_at(zone, u, v)
    scale = np.abs(f).sum()
    assert np.abs(f.sum(axis=0)).max() < 1e-13 * scale
    # the energy is invariant under a superposed rotation and the viscous forces are central,
    # so the internal forces carry no torque about any point
    x = X + u
    torque = np.cross(x - x.mean(axis=0), f).sum(axis=0)
    assert np.abs(torque).max() < 1e-13 * scale * 7 * S
    assert np.abs(zone.f_viscous.sum(axis=0)).max() < 1e-13 * np.abs(zone.f_viscous).sum()


def test_internal_forces_are_the_gradient_of_the_stored_energy():
    # exactly quadratic energy: the central difference is exact up to round-off
    zone = block(shape=(5, 4, 6), hourglass=1.0, material=linear_material())
    u, _ = random_state(zone)
    f = forces_at(zone, u)
    rng = np.random.default_rng(7)
    du = rng.normal(size=u.shape)
    d = 1e-3 * S

    def energy(uu):
        forces_at(zone, uu)
        return zone.strain_energy() + zone.hourglass_energy()

    fd = (energy(u + d * du) - energy(u - d * du)) / (2 * d)
    assert abs(fd - np.sum(f * du)) < 1e-9 * np.abs(f * du).sum()
    # and with St Venant-Kirchhoff (small step: the energy is quartic)
    zone = block(shape=(5, 4, 6), hourglass=1.0)
    f = forces_at(zone, u)
    d = 1e-6 * S
    fd = (energy(u + d * du) - energy(u - d * du)) / (2 * d)
    assert abs(fd - np.sum(f * du)) < 1e-7 * np.abs(f * du).sum()


def test_viscosity_dissipates_and_vanishes_for_rigid_rotation():
    zone = block(viscosity=(0.06, 1.5))
    u, v = random_state(zone)
    forces_at(zone, u, v)
    assert zone.viscous_power(v) > 0.0
    # a rigid spin at the current positions: no pair approaches, no viscous force
    x = zone.X + u
    w = np.array([300.0, -200.0, 500.0])
    forces_at(zone, u, np.cross(w, x))
    assert np.abs(zone.f_viscous).max() < 1e-12 * np.abs(np.cross(w, x)).max() * RHO * S**2 * 1e3


def test_results_are_identical_with_one_and_two_threads():
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("needs 2 numba threads")
    zone = block(shape=(9, 8, 7), viscosity=(0.06, 1.5))
    u, v = random_state(zone)
    old = numba.get_num_threads()
    try:
        out = []
        for nt in (1, 2):
            numba.set_num_threads(nt)
            f = forces_at(zone, u, v)
            out.append((f.copy(), zone.F.copy(), zone.hourglass_energy(), zone.strain_energy()))
    finally:
        numba.set_num_threads(old)
    (f1, F1, h1, e1), (f2, F2, h2, e2) = out
    assert np.array_equal(f1, f2) and np.array_equal(F1, F2) and h1 == h2 and e1 == e2


# ------------------------------------------------------------------------ hourglass


def test_checkerboard_is_a_zero_energy_mode_without_hourglass_control():
    zone = block(shape=(8, 8, 8), hourglass=0.0)
    u = 1e-4 * S * checkerboard(zone)[:, None] * np.array([1.0, 0.5, -0.3])
    f = forces_at(zone, u)
    deep = np.all((lattice_index(zone) >= 2) & (lattice_index(zone) <= 5), axis=1)
    # the corrected gradient cannot see the mode: F = I and no force away from the surface
    assert np.abs(zone.deformation_gradient()[deep] - np.eye(3)).max() < 1e-16
    assert np.abs(f[deep]).max() < 1e-12 * E * S * 1e-4 * S
    assert zone.hourglass_energy() == 0.0


def test_hourglass_control_stores_energy_and_restores_the_checkerboard():
    zone = block(shape=(8, 8, 8), hourglass=1.0)
    amp = 1e-4 * S
    u = amp * checkerboard(zone)[:, None] * np.array([1.0, 0.5, -0.3])
    f = forces_at(zone, u)
    deep = np.all((lattice_index(zone) >= 2) & (lattice_index(zone) <= 5), axis=1)
    assert zone.hourglass_energy() > 0.0
    # the force resists the displacement of every particle (f_int . u > 0 each)
    assert np.all(np.sum(f[deep] * u[deep], axis=1) > 0.0)
    # and is the penalty's restoring force 4 sum_{odd d} (k_d + k_d) u_i in the interior:
    # eps_ij = u_j - u_i = -2 u_i for the neighbours of odd parity (H_i = 0)
    np.testing.assert_allclose(f[deep], f[deep][:1] * checkerboard(zone)[deep][:, None]
                               * checkerboard(zone)[deep][0], rtol=1e-12)  # fmt: skip


def leapfrog(zone, u, v, dt, steps, record=None):
    """Central differences; returns the leapfrog energies 1/2 v- M v+ + U(u) at each step."""
    f = np.zeros_like(u)
    zone.internal_forces(u, v, dt, f)
    minv = 1.0 / zone.mass[:, None]
    a = -f * minv
    energies = []
    vm = v - 0.5 * dt * a  # v^{-1/2}
    v = vm.copy()
    for _ in range(steps):
        # at u^n: U(u^n) and v^{n-1/2}, a^n known
        U = zone.strain_energy() + zone.hourglass_energy()
        v_new = v + dt * a
        energies.append(0.5 * np.sum(zone.mass[:, None] * v * v_new) + U)
        v = v_new
        u = u + dt * v
        zone.internal_forces(u, v, dt, f)
        a = -f * minv
        if record is not None:
            record(u)
    return np.array(energies), u


def test_variational_hourglass_control_conserves_energy():
    # linear material: the leapfrog energy 1/2 v- M v+ + U(u) is then an exact invariant
    zone = block(shape=(7, 6, 5), hourglass=1.0, material=linear_material())
    rng = np.random.default_rng(11)
    v = rng.normal(scale=10.0, size=(zone.n_particles, 3))
    u = np.zeros_like(v)
    dt = 0.9 * zone.stable_dt(u, v)
    en, _ = leapfrog(zone, u, v, dt, 300)
    assert np.abs(en - en[0]).max() < 1e-12 * en[0]
    assert zone.hourglass_energy() > 0.1 * en[0]  # the penalty really exchanges energy


def test_hourglass_control_bounds_the_drift_of_a_checkerboard_velocity():
    v0 = 1e-3
    amps = {}
    for c in (0.0, 1.0):
        zone = block(shape=(10, 10, 10), hourglass=c)
        p = checkerboard(zone)
        centre = np.all((lattice_index(zone) >= 4) & (lattice_index(zone) <= 5), axis=1)
        v = v0 * p[:, None] * np.array([1.0, 0.0, 0.0])
        dt = 0.9 * block(hourglass=1.0).stable_dt(None, v)
        hist = []
        leapfrog(zone, np.zeros_like(v), v, dt, 12,
                 record=lambda uu, p=p, centre=centre, hist=hist: hist.append(np.mean(p[centre] * uu[centre, 0])))  # fmt: skip
        amps[c] = np.abs(hist)
        t_end = 12 * dt
    # no control: the centre drifts freely, u = v0 t; with control it oscillates about 0
    assert amps[0.0][-1] > 0.95 * v0 * t_end
    assert amps[1.0].max() < 0.25 * v0 * t_end


# ------------------------------------------------------------------------ dispersion, time step


@pytest.mark.parametrize("hourglass", [0.0, 1.0])
def test_plane_wave_force_matches_lattice_dispersion(hourglass):
    zone = block(shape=(14, 9, 9), hourglass=hourglass, material=linear_material())
    ks = 0.7
    amp = 1e-6 * S
    u = np.zeros((zone.n_particles, 3))
    u[:, 0] = amp * np.sin(ks * zone.X[:, 0] / S)
    f = forces_at(zone, u)
    idx = lattice_index(zone)
    deep = np.all((idx >= 4) & (idx <= np.array([9, 4, 4])), axis=1)
    cph = lattice_dispersion("cubic_spline", 1.0, hourglass, NU, np.array([ks]))[0]
    # f_int = rho V w^2 u with w = c_ph c_d k
    c_d = zone.sound_speed
    w2 = (cph * c_d * ks / S) ** 2
    fmax = np.abs(f[deep, 0]).max()
    # round-off of strains 1e-6 stored as F = I + H: ~1e-10 relative
    np.testing.assert_allclose(f[deep, 0], RHO * S**3 * w2 * u[deep, 0], rtol=0, atol=1e-9 * fmax)
    assert np.abs(f[deep, 1:]).max() < 1e-9 * fmax


def test_stable_dt_is_the_measured_central_difference_limit():
    # a block of another shape, in SI units, must follow the limit measured on the unit cube
    zone = block(shape=(7, 5, 9), hourglass=1.0)
    rng = np.random.default_rng(5)
    v = rng.normal(scale=1e-6, size=(zone.n_particles, 3))
    dt = zone.stable_dt(None, np.zeros_like(v))
    assert abs(dt - zone.dt_factor * zone.h / zone.sound_speed) < 1e-15
    growth = {}
    for safety in (0.98, 1.03):
        with np.errstate(over="ignore", invalid="ignore"):
            en, u = leapfrog(zone, np.zeros_like(v), v, safety * dt, 300)
        growth[safety] = np.abs(u).max() if np.all(np.isfinite(u)) else np.inf
    # below the limit |u| <= |v| t (rigid drift plus bounded vibration); above it, blow-up
    assert growth[0.98] < 2.0 * np.abs(v).max() * 300 * dt
    assert growth[1.03] > 1e6 * growth[0.98]


def test_viscosity_and_speed_lower_the_stable_step():
    zone = block(viscosity=(0.06, 1.5))
    zone0 = block(viscosity=(0.0, 0.0))
    v = np.zeros((zone.n_particles, 3))
    assert zone.stable_dt(None, v) < zone0.stable_dt(None, v)
    v[0, 0] = 300.0
    assert zone.stable_dt(None, v) < zone.stable_dt(None, 0 * v) * zone.sound_speed / (zone.sound_speed + 300)


# ------------------------------------------------------------------------ errors, fracture


def test_particle_with_too_few_neighbours_raises_naming_it():
    X = lattice_points([0, 0, 0], [4 * S, 4 * S, 4 * S], S)
    X = np.vstack([X[:20], [[20 * S, 0.0, 0.0]], X[20:]])
    n = X.shape[0]
    with pytest.raises(SPHError, match=r"particle 20 .* has 0 neighbours"):
        SPHZone.build(X, np.full(n, S**3), S, "cubic_spline", concrete(), np.ones(n), 1.0, (0, 0))


def test_coplanar_particles_raise_a_singular_correction_error():
    X = lattice_points([0, 0, 0], [4 * S, 4 * S, S], S)  # a single layer
    n = X.shape[0]
    with pytest.raises(SPHError, match=r"particle \d+ .* with \d+ neighbours has a singular"):
        SPHZone.build(X, np.full(n, S**3), S, "cubic_spline", concrete(), np.ones(n), 1.0, (0, 0))


def test_removing_the_bonds_across_a_plane_separates_two_free_bodies():
    zone = block(shape=(8, 5, 5), hourglass=1.0)
    nl = zone.neighbours
    left = zone.X[:, 0] < 4 * S
    cross = left[nl.row] != left[nl.idx]
    rows = zone.remove_bonds(cross)
    np.testing.assert_array_equal(rows, np.nonzero(np.abs(zone.X[:, 0] - 4 * S) < S)[0])
    assert not np.any(nl.active[cross])
    # each half moves rigidly and independently: no stress, no force, no hourglass energy
    u = np.where(left[:, None], np.array([-2e-4, 1e-4, 0.0]), np.array([3e-4, 0.0, -1e-4]))
    f = forces_at(zone, u)
    assert np.abs(f).max() < 1e-12 * E * S**2 and zone.hourglass_energy() < 1e-24 * E * S**3
    # and each half still reproduces a linear field exactly (its cut face is a free surface)
    A = np.array([[0.01, 0.002, 0.0], [0.0, -0.003, 0.004], [0.001, 0.0, 0.002]])
    u = zone.X @ A.T
    forces_at(zone, u)
    assert np.abs(zone.deformation_gradient() - (np.eye(3) + A)).max() < 1e-10


def test_particle_without_bonds_carries_no_stress_and_no_force():
    zone = block(shape=(5, 5, 5), hourglass=1.0, viscosity=(0.06, 1.5))
    nl = zone.neighbours
    i = 62  # the centre particle
    zone.remove_bonds((nl.row == i) | (nl.idx == i))
    assert zone.neighbour_counts()[i] == 0
    u, v = random_state(zone)
    f = forces_at(zone, u, v)
    assert np.all(zone.deformation_gradient()[i] == np.eye(3))
    assert np.all(f[i] == 0.0)
    assert np.abs(f.sum(axis=0)).max() < 1e-13 * np.abs(f).sum()


def test_particle_left_with_one_bond_measures_the_bond_stretch():
    zone = block(shape=(3, 3, 3), hourglass=0.0)
    nl = zone.neighbours
    i, j = 13, 14  # centre and its +z neighbour
    zone.remove_bonds((nl.row == i) & (nl.idx != j))
    assert zone.neighbour_counts()[i] == 1
    u = np.zeros((zone.n_particles, 3))
    u[j, 2] = 1e-3 * S  # stretch the bond by 1e-3
    forces_at(zone, u)
    F = zone.deformation_gradient()[i]
    np.testing.assert_allclose(F, np.diag([1.0, 1.0, 1.001]), rtol=0, atol=1e-13)


def test_deck_defaults_are_the_documented_sph_defaults():
    from arlequin.deck.schema import SPHPartSpec, ViscositySpec
    from arlequin.sph import zone

    fields = SPHPartSpec.model_fields
    assert fields["smoothing"].default == zone.DEFAULT_SMOOTHING
    assert fields["hourglass"].default == zone.DEFAULT_HOURGLASS
    assert fields["kernel"].default == zone.DEFAULT_KERNEL
    v = ViscositySpec()
    assert (v.linear, v.quadratic) == zone.DEFAULT_VISCOSITY
