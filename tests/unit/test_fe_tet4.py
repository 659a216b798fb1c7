"""Physical properties of the tet4 FE zone (4-node tetrahedra, nodally averaged volume change,
arlequin/fe/tet_kernels.py), and its tetrahedral meshes (Kuhn-split boxes, meshio files)."""

from __future__ import annotations

from types import SimpleNamespace

import numba
import numpy as np
import pytest

from arlequin.fe import tet4
from arlequin.fe.mesh import MeshError, box_mesh, orient_tetrahedra
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material
from arlequin.model import geometry

H = 1e-3


def material(nu=0.22, model="elastic"):
    return build_material(SimpleNamespace(model=model, density=2300.0, young=30e9, poisson=nu))


def kuhn_box(cells=(2, 2, 2), amplitude=0.0, seed=1):
    """A box of H-sized cubes, each split in 6 tetrahedra, interior nodes moved by up to
    ``amplitude`` H; returns X, conn, interior mask."""
    X, hexes = box_mesh([0, 0, 0], np.asarray(cells) * H, cells)
    lo, hi = X.min(axis=0), X.max(axis=0)
    interior = np.all((X > lo + 1e-12) & (X < hi - 1e-12), axis=1)
    X = X.copy()
    X[interior] += np.random.default_rng(seed).uniform(-amplitude * H, amplitude * H, (interior.sum(), 3))
    return X, tet4.box_tetrahedra(hexes), interior


def stiffness(zone, eps=1e-9):
    """Tangent stiffness at u = 0 by central differences of f_int (dense, symmetrised)."""
    n = zone.X.size
    K = np.zeros((n, n))
    fp, fm, u = np.zeros_like(zone.X), np.zeros_like(zone.X), np.zeros_like(zone.X)
    for col in range(n):
        u.flat[col] = eps
        zone.internal_forces(u, None, 0.0, fp)
        u.flat[col] = -eps
        zone.internal_forces(u, None, 0.0, fm)
        u.flat[col] = 0.0
        K[:, col] = ((fp - fm) / (2 * eps)).ravel()
    return 0.5 * (K + K.T)


def test_kuhn_split_is_conforming_right_handed_and_fills_the_box():
    X, conn, _ = kuhn_box((3, 2, 2))
    V = tet4.signed_volumes(X, conn)
    assert conn.shape == (72, 4) and np.all(V > 0)
    assert np.isclose(V.sum(), 12 * H**3, rtol=1e-12)
    # conforming: every interior face is shared by exactly two elements (no hanging faces)
    faces = np.sort(conn[:, tet4.FACES].reshape(-1, 3), axis=1)
    _, counts = np.unique(faces, axis=0, return_counts=True)
    assert counts.max() == 2
    assert orient_tetrahedra(X, conn).tolist() == conn.tolist()  # no fold found


@pytest.mark.parametrize("model", ["elastic", "neo_hookean"])
def test_patch_test_affine_field_gives_uniform_deformation_and_no_interior_force(model):
    X, conn, interior = kuhn_box((3, 3, 3), amplitude=0.2)
    zone = FEZone.build(X, conn, "tet4", material(0.3, model))
    A = np.array([[0.05, 0.01, 0.0], [0.004, -0.03, 0.02], [0.0, 0.01, 0.04]])
    f = np.zeros_like(X)
    zone.internal_forces(X @ A.T, None, 0.0, f)
    np.testing.assert_allclose(zone.F, np.broadcast_to(np.eye(3) + A, zone.F.shape), rtol=0, atol=1e-14)
    np.testing.assert_allclose(zone.tet_alpha, 1.0, rtol=0, atol=1e-14)  # J_n = J_e everywhere
    scale = np.abs(zone.P).max() * H**2
    assert np.abs(f[interior]).max() < 1e-12 * scale
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-12 * scale)


def test_forces_are_the_gradient_of_the_averaged_stored_energy_at_finite_strain():
    X, conn, _ = kuhn_box((2, 2, 2), amplitude=0.2)
    zone = FEZone.build(X, conn, "tet4", material(0.45, "neo_hookean"))
    rng = np.random.default_rng(3)
    u = rng.normal(size=X.shape) * 0.05 * H
    d = rng.normal(size=X.shape) * H
    f = np.zeros_like(X)
    zone.internal_forces(u, None, 0.0, f)
    eps = 1e-6
    W = []
    for s in (eps, -eps):
        zone.internal_forces(u + s * d, None, 0.0, np.zeros_like(X))
        W.append(zone.strain_energy())
    assert np.isclose((W[0] - W[1]) / (2 * eps), np.sum(f * d), rtol=1e-7)


def test_rigid_rotation_gives_zero_stress():
    X, conn, _ = kuhn_box((2, 2, 2), amplitude=0.2)
    zone = FEZone.build(X, conn, "tet4", material(0.3, "neo_hookean"))
    t = np.radians(40.0)
    R = np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1.0]])
    f = np.zeros_like(X)
    zone.internal_forces(X @ R.T - X, None, 0.0, f)
    assert np.abs(zone.element_stress()).max() < 1e-13 * 30e9  # round-off of E
    assert np.abs(f).max() < 1e-13 * 30e9 * H**2


def test_nodal_averaging_leaves_at_most_one_volume_constraint_per_node():
    """Near incompressibility (nu = 0.4999, bulk / shear = 5000): the stiff (volumetric) modes
    of the plain element number one per element, which locks a Kuhn mesh (48 elements, 81 - 6
    free modes); with the nodal average they number at most the nodes (27)."""
    X, conn, _ = kuhn_box((2, 2, 2))
    zone = FEZone.build(X, conn, "tet4", material(0.4999))
    m = np.repeat(zone.lumped_mass(), 3)
    w2 = np.linalg.eigvalsh(stiffness(zone) / np.sqrt(np.outer(m, m)))
    lam, mu = zone.material.lame
    stiff = int(np.count_nonzero(w2 > 100.0 * w2.max() * mu / (lam + 2 * mu)))
    assert 0 < stiff <= X.shape[0]
    assert np.count_nonzero(w2 < 1e-8 * w2.max()) == 6  # rigid modes only: no spurious mode


@pytest.mark.parametrize("nu", [0.22, 0.45])
@pytest.mark.parametrize("amplitude", [0.0, 0.2])
def test_stable_dt_is_below_the_measured_critical_step(nu, amplitude):
    X, conn, _ = kuhn_box((2, 2, 2), amplitude=amplitude)
    zone = FEZone.build(X, conn, "tet4", material(nu))
    m = np.repeat(zone.lumped_mass(), 3)
    w_max = np.sqrt(np.linalg.eigvalsh(stiffness(zone) / np.sqrt(np.outer(m, m))).max())
    ratio = (2.0 / w_max) / zone.stable_dt()
    assert 1.0 < ratio < 4.0  # measured 1.15-1.3 on cubes, 1.7-2.7 distorted (FEZone.stable_dt)


def test_lumped_mass_is_a_quarter_of_each_elements_weighted_mass():
    X, conn, _ = kuhn_box((2, 2, 2), amplitude=0.2)
    w = np.linspace(0.2, 1.0, conn.shape[0])
    zone = FEZone.build(X, conn, "tet4", material(), elem_weight=w)
    V = tet4.signed_volumes(X, conn)
    assert np.isclose(zone.lumped_mass().sum(), 2300.0 * np.sum(w * V), rtol=1e-13)
    assert np.all(zone.lumped_mass() > 0)
    np.testing.assert_allclose(zone.node_volume.sum(), V.sum(), rtol=1e-13)


def test_results_are_bit_identical_on_one_and_two_threads_and_with_serial_kernels():
    X, conn, _ = kuhn_box((4, 3, 3), amplitude=0.2)
    u = np.random.default_rng(5).normal(size=X.shape) * 0.01 * H
    out = []
    for parallel, threads in ((False, 1), (True, 1), (True, 2)):
        zone = FEZone.build(X, conn, "tet4", material(0.3, "neo_hookean"), parallel=parallel)
        f = np.zeros_like(X)
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        zone.internal_forces(u, None, 0.0, f)
        out.append((f.copy(), zone.P.copy(), zone.tet_pin.copy()))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    for other in out[1:]:
        for a, b in zip(out[0], other):
            assert np.array_equal(a, b)


def test_inverted_element_is_reported_by_the_zone_health():
    X, conn, _ = kuhn_box((2, 2, 2))
    zone = FEZone.build(X, conn, "tet4", material())
    u = np.zeros_like(X)
    centre = np.flatnonzero(np.all(np.isclose(X, H), axis=1))[0]
    u[centre, 2] = -1.6 * H  # the centre node pushed through the bottom face
    zone.internal_forces(u, None, 0.0, np.zeros_like(X))
    assert zone.health() is not None and "inverted" in zone.health()


def test_point_location_interpolates_a_linear_field_exactly():
    X, conn, _ = kuhn_box((3, 2, 2), amplitude=0.2)
    pts = np.random.default_rng(2).uniform([0.1 * H] * 3, [2.9 * H, 1.9 * H, 1.9 * H], (50, 3))
    e, xi = geometry.point_in_elements(pts, X, conn)
    assert np.all(e >= 0)
    N = tet4.shape_functions(xi)
    assert np.all(N > -1e-9)
    field = X @ np.array([1.0, -2.0, 3.0]) + 0.5
    np.testing.assert_allclose(np.einsum("pa,pa->p", N, field[conn[e]]), pts @ [1.0, -2.0, 3.0] + 0.5,
                               rtol=0, atol=1e-15)
    assert geometry.locate_points(np.array([[4 * H, 0, 0]]), X, conn)[0] == -1


def test_collapsed_gauss_rule_integrates_polynomials_on_the_reference_tetrahedron():
    for order in (2, 3, 4):
        p, w = tet4.gauss_rule(order)
        assert np.all(w > 0) and np.isclose(w.sum(), 1 / 6, rtol=1e-14)
        # int xi^a eta^b zeta^c = a! b! c! / (a + b + c + 3)!, exact to degree 2 order - 3
        assert np.isclose(np.sum(w * p[:, 0] * p[:, 1]), 1 / 120, rtol=1e-13) or order < 3
        assert np.isclose(np.sum(w * p[:, 2] ** 2), 2 / 120, rtol=1e-13) or order < 3


def test_build_rejects_a_flat_or_left_handed_element():
    X, conn, _ = kuhn_box((1, 1, 1))
    bad = conn.copy()
    bad[2, [1, 2]] = bad[2, [2, 1]]
    with pytest.raises(MeshError, match=r"non-positive volume.*\[2\]"):
        FEZone.build(X, bad, "tet4", material())
