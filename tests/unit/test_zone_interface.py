"""Every zone's physics implements the zone interface (arlequin/model/zone.py), and the subcycled
FE wrapper steps its partition by itself exactly as the two-rate scheme prescribes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from arlequin.contact.rigid import RigidBody, Shape
from arlequin.fe.mesh import box_mesh
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material
from arlequin.model.zone import ZonePhysics
from arlequin.sph.particles import lattice_points
from arlequin.sph.zone import SPHZone
from arlequin.stepping.subcycling import Subcycle, SubcycledFE

H = 1e-3  # element size and particle spacing, m
M = 3  # fine steps per coarse step
DT = 1e-8  # s


def concrete():
    return build_material(SimpleNamespace(model="elastic", density=2300.0, young=30e9, poisson=0.22))


def fe_zone(cells=(6, 1, 1)):
    X, conn = box_mesh([0, 0, 0], np.asarray(cells) * H, cells)
    return FEZone.build(X, conn, "hex8_reduced", concrete())


def subcycled(fe):
    """The partition of a 6 x 1 x 1 bar coupled on its last element: S nodes x >= 4 mm,
    E_small = elements 3, 4, 5 (local ids 0, 1, 2)."""
    part = Subcycle.build(SimpleNamespace(physics=fe, n=fe.n_nodes), np.array([5]), np.zeros(0, np.int64), M)
    return SubcycledFE(fe, part)


def sph_zone():
    X = lattice_points([0, 0, 0], [4 * H, 4 * H, 4 * H], H)
    n = X.shape[0]
    return SPHZone.build(X, np.full(n, H**3), H, "cubic_spline", concrete(), np.ones(n), 1.0, (0.06, 1.5))


def rigid_body():
    return RigidBody(Shape.sphere(2 * H), [0.0, 0.0, -1.0], [0.0, 0.0, 5 * H], 0.1)


def make(kind):
    """(physics, number of points, number of field cells or points)."""
    if kind == "fe":
        z = fe_zone()
        return z, z.n_nodes, z.n_elements
    if kind == "subcycled_fe":
        z = subcycled(fe_zone())
        return z, z.fe.n_nodes, z.fe.n_elements
    if kind == "sph":
        z = sph_zone()
        return z, z.n_particles, z.n_particles
    return rigid_body(), 1, 1


KINDS = ["fe", "subcycled_fe", "sph", "rigid"]
POINT_NAMES = {"fe": "node", "subcycled_fe": "node", "sph": "particle", "rigid": "body"}


@pytest.mark.parametrize("kind", KINDS)
def test_every_zone_physics_answers_the_interface_with_the_documented_shapes(kind):
    z, n, m = make(kind)
    assert isinstance(z, ZonePhysics)
    assert z.point_name == POINT_NAMES[kind]
    rng = np.random.default_rng(3)
    u = 1e-4 * H * rng.standard_normal((n, 3))  # small: no element inverts
    v = rng.standard_normal((n, 3))
    f = np.full((n, 3), np.nan)
    assert z.internal_forces(u, v, DT, f) is None
    assert np.all(np.isfinite(f))  # overwritten, every row
    f_ext = np.ones((n, 3))
    assert z.kick_external(f_ext) is None
    visc = z.viscous_forces()
    assert visc is None or (visc.shape == (n, 3) and visc.dtype == np.float64)
    assert z.health() is None
    dt = z.stable_dt(u, v)
    assert isinstance(dt, float) and dt > 0.0
    assert (dt == math.inf) == (kind == "rigid")
    for energy in (z.strain_energy(), z.hourglass_energy(), z.damage_dissipation()):
        assert isinstance(energy, float) and math.isfinite(energy) and energy >= 0.0
    cells, conn = z.field_mesh()
    if cells == "hexahedron":
        assert conn.shape == (m, 8) and conn.dtype == np.int32
        where = "cell"
    elif cells == "triangle":  # a rigid body's surface, its vertices showing the body's one point
        assert kind == "rigid" and conn.ndim == 2 and conn.shape[1] == 3 and conn.dtype == np.int32
        points, source = z.field_points(np.zeros((n, 3)))
        assert points.shape == (conn.max() + 1, 3) and np.array_equal(source, np.zeros(len(points)))
        where = "node"
    else:
        assert cells == "points" and conn is None and m == n
        where = "node"
    stress, damage = z.field("stress"), z.field("damage")
    assert stress[0] == where and stress[1].shape == (m, 6) and stress[1].dtype == np.float64
    assert damage[0] == where and damage[1].shape == (m,) and damage[1].dtype == np.float64
    assert z.field("no_such_field") is None
    if kind != "rigid":  # a material history field: zeros where the material has none
        plastic = z.field("plastic_strain")
        assert plastic[0] == where and plastic[1].shape == (m,) and not plastic[1].any()
    sizes = z.sizes()
    assert sizes and all(isinstance(k, str) and type(c) is int and c > 0 for k, c in sizes.items())


def test_zone_sizes_count_nodes_elements_particles_bonds_and_bodies():
    fe, sph = fe_zone(), sph_zone()
    assert fe.sizes() == {"nodes": 28, "elements": 6}
    assert subcycled(fe_zone()).sizes() == {"nodes": 28, "elements": 6}
    # 4 x 4 x 4 lattice, h = s (support 2 s): the 26 offsets d of the 3 x 3 x 3 stencil, each
    # pairing prod_i (4 - |d_i|) particles: 6 face, 12 edge and 8 corner offsets
    assert sph.sizes() == {"particles": 64, "neighbours": 6 * 3 * 4 * 4 + 12 * 3 * 3 * 4 + 8 * 3 * 3 * 3}
    assert sph.sizes()["neighbours"] == int(sph.neighbours.counts().sum())
    assert rigid_body().sizes() == {"rigid_bodies": 1}


def test_fe_fields_are_the_element_stress_and_no_damage():
    z = fe_zone()
    u = np.zeros((z.n_nodes, 3))
    u[:, 0] = 1e-3 * z.X[:, 0]  # uniaxial stretch
    z.internal_forces(u, None, DT, np.zeros_like(u))
    np.testing.assert_array_equal(z.field("stress")[1], z.element_stress())
    assert z.field("stress")[1][0, 0] > 0.0
    np.testing.assert_array_equal(z.field("damage")[1], np.zeros(z.n_elements))


def test_sph_viscous_forces_are_the_dissipative_part_of_f_int():
    z = sph_zone()
    n = z.n_particles
    v = np.zeros((n, 3))
    v[:, 0] = -100.0 * (z.X[:, 0] - z.X[:, 0].mean()) / H  # compression: approaching pairs
    f = np.zeros((n, 3))
    z.internal_forces(np.zeros((n, 3)), v, DT, f)
    visc = z.viscous_forces()
    assert visc is z.f_viscous
    # at u = 0 there is no stress or hourglass force: f_int is the viscous force alone
    np.testing.assert_array_equal(f, visc)
    assert float(np.einsum("ij,ij->", visc, v)) > 0.0  # it dissipates


def test_fe_health_names_the_inverted_element():
    z = fe_zone()
    u = np.zeros((z.n_nodes, 3))
    u[np.isclose(z.X[:, 0], 4 * H), 0] = 1.5 * H  # the face x = 4 mm pushed past x = 5 mm
    z.internal_forces(u, None, DT, np.zeros_like(u))
    det, e = z.min_det_F()
    assert e == 4 and det < 0.0
    assert z.health() == f"element 4 inverted (det F = {det:.3g})"


def _reference_kick(fe, part, k, u, f):
    """The kick force of fine step k as the single time loop computed it before the wrapper."""
    if k % M == 0:
        fe.internal_forces(u, None, M * DT, f)
        part.coarse_forces(u, DT, f)
    else:
        part.internal_forces(u, DT, f)


def test_subcycled_fe_alternates_coarse_and_fine_evaluations_and_weights_the_coarse_loads():
    z = subcycled(fe_zone())
    ref = subcycled(fe_zone())  # the same zone and partition, stepped by hand
    part = z.subcycle
    n = z.fe.n_nodes
    rng = np.random.default_rng(7)
    assert z.phase == 0
    for k in range(2 * M + 2):
        u = 1e-4 * H * rng.standard_normal((n, 3))
        f = np.full((n, 3), np.nan)
        f_ref = np.full((n, 3), np.nan)
        z.internal_forces(u, None, DT, f)
        _reference_kick(ref.fe, ref.subcycle, k, u, f_ref)
        np.testing.assert_array_equal(f, f_ref)
        assert z.phase == (k + 1) % M and z.coarse == (k % M == 0)
        f_ext = np.ones((n, 3))
        z.kick_external(f_ext)
        np.testing.assert_array_equal(f_ext[part.small], 1.0)
        np.testing.assert_array_equal(f_ext[part.large], float(M) if k % M == 0 else 0.0)
        # the energies are the whole zone's, as evaluated at the last coarse time
        assert z.strain_energy() == z.fe.strain_energy() == ref.fe.strain_energy()
        assert z.hourglass_energy() == z.fe.hourglass_energy()


def test_subcycled_fe_restarted_from_its_phase_continues_bitwise():
    # with a material without history (the only kind subcycling accepts) the phase is the
    # wrapper's whole state: a checkpoint restores it and the run goes on unchanged
    a = subcycled(fe_zone())
    n = a.fe.n_nodes
    rng = np.random.default_rng(8)
    us = [1e-4 * H * rng.standard_normal((n, 3)) for _ in range(2 * M + 1)]
    f = np.zeros((n, 3))
    for u in us[:M + 1]:
        a.internal_forces(u, None, DT, f)
    b = subcycled(fe_zone())
    b.phase = a.phase
    for u in us[M + 1:]:
        fa, fb = np.zeros((n, 3)), np.zeros((n, 3))
        a.internal_forces(u, None, DT, fa)
        b.internal_forces(u, None, DT, fb)
        np.testing.assert_array_equal(fa, fb)
        assert a.health() == b.health()


def test_subcycled_fe_health_names_the_inverted_element_by_its_index_in_the_whole_zone():
    z = subcycled(fe_zone())
    np.testing.assert_array_equal(z.subcycle.small_elements, [3, 4, 5])
    n = z.fe.n_nodes
    u = np.zeros((n, 3))
    u[np.isclose(z.fe.X[:, 0], 4 * H), 0] = 1.5 * H  # element 4 (local 1 in E_small) inverts
    f = np.zeros((n, 3))
    z.internal_forces(np.zeros((n, 3)), None, DT, f)  # coarse, undeformed
    assert z.health() is None
    z.internal_forces(u, None, DT, f)  # fine step: E_small only
    assert not z.coarse
    det, local = z.subcycle.physics.min_det_F()
    assert local == 1 and det < 0.0
    assert z.health() == f"element 4 inverted (det F = {det:.3g})"
    for _ in range(M - 1):  # up to the next coarse evaluation: the whole zone
        z.internal_forces(u, None, DT, f)
    assert z.coarse
    assert z.health() == f"element 4 inverted (det F = {z.fe.min_det_F()[0]:.3g})"


def test_subcycled_fe_stable_step_is_the_whole_zones_single_rate_limit():
    fe = fe_zone()
    z = subcycled(fe)
    u = np.zeros((fe.n_nodes, 3))
    assert z.stable_dt(u, u) == fe.stable_dt(u, u) == pytest.approx(H / fe.material.dilatational_wave_speed)
    assert z.viscous_forces() is None
