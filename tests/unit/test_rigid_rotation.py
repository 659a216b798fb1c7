"""Rigid bodies that turn (arlequin/contact/attitude.py, arlequin/contact/rigid.py).

* A torque-free body keeps its spatial angular momentum L and its kinetic energy to round-off:
  the drift is the implicit midpoint rule on the body angular momentum with a Cayley attitude
  update, which keeps both quadratic invariants exactly (Austin, Krishnaprasad & Wang 1993).
* Spun about its intermediate principal axis it flips over and back (the tennis-racket or
  Dzhanibekov effect, an instability of Euler's equations), at the times an independent
  integration of Euler's equations (scipy's adaptive Runge-Kutta) gives; about its largest axis
  it does not.
* The shapes' inertia: closed forms for the sphere and the cylinder; the ogive by integration of
  its solid of revolution, against scipy's adaptive quadrature of the same slices and against a
  hemisphere-nosed cylinder's closed form (crh = 1/2).
* An off-centre hit on the flat end of a free cylinder gives the spin of the hand calculation
  omega = I^-1 (r x P), P the linear impulse the body took, r its lever arm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from arlequin.app.runner import run_deck
from arlequin.contact.attitude import FREE, rotation_matrix, rotation_step
from arlequin.contact.rigid import RigidBody, Shape
from arlequin.deck import DeckError, load_deck_text
from arlequin.results.tables import read_numeric_table, read_table

#: an asymmetric body (principal moments 1, 2, 3 kg m^2 along the body axes)
J = np.diag([1.0, 2.0, 3.0])


def _spin(omega0, steps: int, h: float, every: int):
    """Step a torque-free body of inertia J from omega0 (rad/s, body = global axes at t = 0):
    (q, L, iterations, the body angular momentum Pi = R^T L every ``every`` steps)."""
    q = np.array([1.0, 0.0, 0.0, 0.0])
    L = J @ np.asarray(omega0, dtype=np.float64)
    M, e, work, R = np.zeros(3), np.zeros(3), np.zeros(32), np.zeros((3, 3))
    J_inv = np.linalg.inv(J)
    pis, iterations = [], 0
    for n in range(steps):
        if n % every == 0:
            rotation_matrix(q, R)
            pis.append(R.T @ L)
        iterations += rotation_step(q, L, M, J, J_inv, FREE, e, h, h, work)
    return q, L, iterations, np.array(pis)


def _energy(q, L) -> float:
    R = np.zeros((3, 3))
    rotation_matrix(q, R)
    pi = R.T @ L
    return 0.5 * float(pi @ np.linalg.solve(J, pi))


def test_a_torque_free_spinning_body_keeps_its_angular_momentum_and_energy_to_round_off():
    omega0 = np.array([3.0, -1.0, 2.0])  # no principal axis: the body tumbles
    L0 = J @ omega0
    e0 = 0.5 * float(omega0 @ J @ omega0)
    q, L, iterations, pis = _spin(omega0, 100_000, 1e-4, 1000)  # 10 s, h |omega| = 4e-4
    print(f"energy {abs(_energy(q, L) - e0) / e0:.2e}, |Pi| {np.max(np.abs(np.linalg.norm(pis, axis=1) - np.linalg.norm(L0))) / np.linalg.norm(L0):.2e}, "
          f"{iterations / 1e5:.1f} iterations per step")
    assert np.array_equal(L, L0)  # the spatial L, untouched without a moment
    assert abs(_energy(q, L) - e0) <= 1e-12 * e0  # measured 3e-15
    assert np.max(np.abs(np.linalg.norm(pis, axis=1) / np.linalg.norm(L0) - 1.0)) <= 1e-12
    assert abs(np.linalg.norm(q) - 1.0) <= 1e-15
    assert np.ptp(pis[:, 0]) > 1.0  # it did tumble: the body-frame momentum moved


def test_the_attitude_turns_at_the_midpoint_angular_velocity_of_its_momentum():
    """(q^n)* q^{n+1} is the Cayley turn (1, h W / 2) / norm of W = J^-1 (Pi^n + Pi^{n+1}) / 2,
    Pi = R^T L: the attitude's own motion gives back the angular velocity of L (to round-off)."""
    h = 1e-3
    q0, L, _, _ = _spin([3.0, -1.0, 2.0], 500, h, 1000)
    q1 = q0.copy()
    rotation_step(q1, L, np.zeros(3), J, np.linalg.inv(J), FREE, np.zeros(3), h, h, np.zeros(32))
    conj = q0 * np.array([1.0, -1.0, -1.0, -1.0])
    w = conj[0] * q1[0] - conj[1:] @ q1[1:]
    v = conj[0] * q1[1:] + q1[0] * conj[1:] + np.cross(conj[1:], q1[1:])
    omega_body = 2.0 * v / (w * h)
    R0, R1 = np.zeros((3, 3)), np.zeros((3, 3))
    rotation_matrix(q0, R0)
    rotation_matrix(q1, R1)
    expected = np.linalg.solve(J, 0.5 * (R0.T @ L + R1.T @ L))
    assert np.allclose(omega_body, expected, rtol=0.0, atol=1e-11 * np.linalg.norm(expected))
    assert np.linalg.norm(omega_body - np.linalg.solve(J, R0.T @ L)) > 1e-4  # not the start's


def _flips(t, y):
    """The times (s) at which y changes sign (linear interpolation)."""
    i = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def test_a_body_spun_near_its_intermediate_axis_flips_at_the_times_euler_s_equations_give():
    omega0 = np.array([0.01, 10.0, 0.01])  # about the intermediate axis (I = 2), nudged
    h, every, steps = 2e-4, 5, 30_000  # 6 s
    q, L, _, pis = _spin(omega0, steps, h, every)
    t = np.arange(pis.shape[0]) * every * h
    flips = _flips(t, pis[:, 1])  # the body's y axis turns over: Pi_y = L . (R e_y) changes sign
    assert np.array_equal(L, J @ omega0)
    assert abs(_energy(q, L) - 0.5 * omega0 @ J @ omega0) <= 1e-12 * (0.5 * omega0 @ J @ omega0)
    assert np.min(pis[:, 1]) < -0.99 * np.linalg.norm(L)  # upside down, L unchanged in space

    def euler(_, p):  # body frame: Pi' = Pi x J^-1 Pi
        return np.cross(p, np.linalg.solve(J, p))

    ref = solve_ivp(euler, (0.0, t[-1]), J @ omega0, t_eval=t, rtol=1e-11, atol=1e-12, method="DOP853")
    expected = _flips(ref.t, ref.y[1])
    print("flips", flips, "Euler's equations", expected)
    assert len(flips) == len(expected) >= 2  # over and back
    assert np.max(np.abs(flips - expected)) < 1e-5 * t[-1]  # measured 3e-7 s of 6 s

    _, _, _, stable = _spin([0.01, 0.01, 10.0], steps // 3, h, every)  # about the largest axis
    assert np.min(stable[:, 2]) > 0.99 * np.linalg.norm(stable[0])


def test_the_shapes_inertia_from_closed_forms_and_from_a_quadrature_of_the_ogive():
    m = 2.0
    assert Shape.sphere(0.1).principal_inertia(m) == pytest.approx((0.4 * m * 0.01,) * 2, rel=1e-15)
    a, length = 0.05, 0.3
    assert Shape.cylinder(2 * a, length).principal_inertia(m) == pytest.approx(
        (0.5 * m * a * a, m * (a * a / 4 + length * length / 12)), rel=1e-14)
    # crh 1/2: a hemisphere of radius a on a cylinder of length s = L - a
    s = length - a
    hemi = Shape.ogive(2 * a, 0.5, length)
    rho = m / (math.pi * a * a * s + 2.0 / 3.0 * math.pi * a**3)
    mh, mc = rho * 2.0 / 3.0 * math.pi * a**3, rho * math.pi * a * a * s
    zh, zc = a - 3.0 * a / 8.0, a + s / 2.0  # centroids behind the tip
    z0 = (mh * zh + mc * zc) / m
    i_a = 0.4 * mh * a * a + 0.5 * mc * a * a
    i_t = (0.4 * mh * a * a - mh * (3 * a / 8) ** 2 + mh * (zh - z0) ** 2
           + mc * (a * a / 4 + s * s / 12) + mc * (zc - z0) ** 2)
    assert hemi.centroid_depth == pytest.approx(z0, rel=1e-13)
    assert hemi.principal_inertia(m) == pytest.approx((i_a, i_t), rel=1e-12)
    # the Table 3 ogive (crh 3): scipy's adaptive quadrature of the slices
    ogive = Shape.ogive(12.6e-3, 3.0, 26e-3)
    vol, zc = ogive.volume, ogive.centroid_depth
    r = lambda z: float(ogive.profile_radius(np.array([z]))[0])  # noqa: E731
    pts = [ogive.nose_length]
    ia = quad(lambda z: math.pi * r(z) ** 4 / 2, 0.0, ogive.length, points=pts, epsabs=0, epsrel=1e-13)[0]
    it = quad(lambda z: math.pi * r(z) ** 4 / 4 + math.pi * r(z) ** 2 * (z - zc) ** 2, 0.0, ogive.length,
              points=pts, epsabs=0, epsrel=1e-13)[0]
    assert ogive.principal_inertia(0.015) == pytest.approx((0.015 / vol * ia, 0.015 / vol * it), rel=1e-11)


def test_a_body_built_from_the_deck_carries_the_shape_s_tensor_along_its_axis():
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    body = RigidBody(Shape.cylinder(0.1, 0.3), axis, [0.0, 0.0, 0.0], 2.0, angular_velocity=[0.0, 0.0, 5.0],
                     rotation="free")
    i_a, i_t = body.shape.principal_inertia(2.0)
    assert body.J @ axis == pytest.approx(i_a * axis, rel=1e-14)
    assert body.L == pytest.approx(body.J @ [0.0, 0.0, 5.0])
    assert body.centre0 == pytest.approx(-0.15 * axis)  # the centroid behind the tip
    assert body.rotates


#: a free steel cylinder (diameter 20 mm, length 10 mm, 50 g) lying still with its flat end up,
#: struck off-centre (6 mm from the axis) by a 4 x 4 x 4 mm SPH block at 20 m/s (its lowest
#: particle centres 0.1 mm above the face), 25 us at safety 0.45: the energy error is the
#: penalty's onset error of the step, O(dt^2) (measured max over the run 1.2e-2, 1.9e-3, 7.3e-4
#: of the initial kinetic energy at safety 0.9, 0.45, 0.225; the same with the rotation held)
HIT = """
materials:
  soft: {model: elastic, density: 2000, young: 2 GPa, poisson: 0.2}
  steel: {model: rigid, density: 7850}
parts:
  drum:
    kind: rigid
    material: steel
    shape: {cylinder: {diameter: 20 mm, length: 10 mm}}
    mass: 50 g
    tip: [0, 0, 0]
    axis: [0, 0, 1]
  pellet:
    kind: sph
    material: soft
    region: {box: {min: ["4 mm", "-2 mm", "-0.4 mm"], max: ["8 mm", "2 mm", "3.6 mm"]}}
    spacing: 1 mm
initial:
  - {velocity: [0, 0, -20], parts: [pellet]}
contacts:
  - {parts: [drum, pellet]}
time: {end: 25 us, safety: 0.45}
output:
  fields: null
"""


def test_an_off_centre_hit_gives_the_spin_of_the_angular_impulse_r_x_p(tmp_path):
    summary = run_deck(load_deck_text(HIT, tmp_path), tmp_path / "out", quiet=True)
    assert summary["finished"]
    h, rows = read_table(tmp_path / "out" / "bodies.csv")
    b = np.array([[float(x) for x in r[2:]] for r in rows])
    col = {k: b[:, i] for i, k in enumerate(h[2:])}
    _, e = read_numeric_table(tmp_path / "out" / "energy.csv")
    he = read_table(tmp_path / "out" / "energy.csv")[0]
    energy = {k: e[:, i] for i, k in enumerate(he)}
    mass, t = 0.05, energy["time"]
    impulse = mass * col["velocity_z"][-1]  # P, the body's momentum now (it started at rest)
    assert impulse < 0.0 and energy["contact"].max() > 0.0
    # the block's centroid line x = 6 mm, y = 0; the lever arm from the centre (0, 0, -5 mm)
    r = np.array([6e-3, 0.0, 5e-3])
    i_t = mass * (0.01**2 / 4 + 0.01**2 / 12)
    expected = np.cross(r, [0.0, 0.0, impulse]) / i_t
    omega = np.array([col[f"angular_velocity_{k}"][-1] for k in "xyz"])
    print("omega", omega, "hand", expected)
    assert omega[1] == pytest.approx(expected[1], rel=1e-3)  # measured 1.4e-4 (safety 0.9)
    assert abs(omega[0]) < 1e-6 * abs(omega[1]) and abs(omega[2]) < 1e-6 * abs(omega[1])
    # the moment integrates to the angular momentum the body took
    assert np.trapezoid(col["moment_y"], t) == pytest.approx(i_t * omega[1], rel=0.02)
    drift = np.max(np.abs(energy["total"] - energy["total"][0])) / energy["kinetic"][0]
    print(f"energy error {drift:.2e}")
    assert drift < 3e-3  # measured 1.9e-3


def test_a_symmetry_plane_holds_the_rotations_it_would_break(tmp_path):
    from arlequin.contact.attitude import ABOUT_AXIS, HELD
    from arlequin.model.builder import build_model

    half = HIT.replace("time: {", "constraints:\n  - {symmetry: y, where: {plane: {y: 0}}, parts: [drum]}\ntime: {")
    model = build_model(load_deck_text(half, tmp_path))
    body = model.zones[0].physics
    assert body.mode == ABOUT_AXIS and body.spin_axis.tolist() == [0.0, 1.0, 0.0]
    assert model.zones[0].mass[0] == 0.025 and np.allclose(body.J, 0.5 * body.full_inertia)
    assert any("leaves the body only its rotation about y" in w for w in model.warnings)
    quarter = half.replace("  - {symmetry: y,", "  - {symmetry: x, where: {plane: {x: 0}}, parts: [drum]}\n  - {symmetry: y,")
    model = build_model(load_deck_text(quarter, tmp_path))
    assert model.zones[0].physics.mode == HELD and model.rotating == ()
    assert any("allow the body no rotation" in w for w in model.warnings)
    with pytest.raises(DeckError) as err:
        build_model(load_deck_text(half.replace("    axis: [0, 0, 1]\n", "    axis: [0, 0, 1]\n"
                                                "    angular_velocity: [0, 0, 100]\n"), tmp_path))
    assert "parts.drum.angular_velocity" in str(err.value) and "only a rotation about y" in str(err.value)


def test_rotation_keys_are_validated(tmp_path):
    for extra, key in (("    rotation: fixed\n    angular_velocity: [1, 0, 0]\n", "angular_velocity"),
                       ("    inertia: [1, 1, 3]\n", "inertia"), ("    inertia: [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]\n", "inertia"),
                       ("    fixed: true\n    velocity: [1, 0, 0]\n", "velocity")):
        with pytest.raises(DeckError) as err:
            load_deck_text(HIT.replace("    axis: [0, 0, 1]\n", "    axis: [0, 0, 1]\n" + extra), tmp_path)
        assert f"parts.drum.{key}" in str(err.value), extra
    deck = load_deck_text(HIT.replace("    axis: [0, 0, 1]\n", "    axis: [0, 0, 1]\n    inertia: [1 g*cm^2, 2 g*cm^2, 2.5 g*cm^2]\n"
                                      "    angular_velocity: [60 rpm, 0, 0]\n"), tmp_path)
    assert deck.parts["drum"].inertia == pytest.approx((1e-7, 2e-7, 2.5e-7))
    assert deck.parts["drum"].angular_velocity[0] == pytest.approx(2 * math.pi)


def test_a_turning_body_s_surface_moves_with_its_attitude_in_the_fields():
    from types import SimpleNamespace

    body = RigidBody(Shape.cylinder(0.02, 0.01), [0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 0.05, rotation="free")
    zone = SimpleNamespace(u=np.array([[1e-3, 0.0, 0.0]]), v=np.array([[0.0, 0.0, 0.0]]), a=np.zeros((1, 3)))
    body.q[:] = [math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]  # a quarter turn about y
    body.L[:] = body.J @ [0.0, 10.0, 0.0]
    vertices = body.tip0 + body.surface()[0]
    moved = vertices + body.surface_motion("displacement", zone, 1e-6)
    d = vertices - body.centre0
    expected = body.centre0 + zone.u[0] + np.column_stack([d[:, 2], d[:, 1], -d[:, 0]])
    assert np.allclose(moved, expected, rtol=0.0, atol=1e-15)
    speed = body.surface_motion("velocity", zone, 1e-6)
    assert np.allclose(speed, np.cross([0.0, 10.0, 0.0], expected - body.centre0 - zone.u[0]), atol=1e-12)
    body.restrict(0)  # held: every vertex shows the body's point, as before rotation existed
    assert np.array_equal(body.surface_motion("displacement", zone, 1e-6), np.repeat(zone.u, len(d), axis=0))
