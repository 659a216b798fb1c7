"""Regularised Coulomb friction between a rigid body and SPH particles (arlequin/contact/penalty.py)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from arlequin.app.runner import run_deck
from arlequin.contact.penalty import penalty_forces
from arlequin.deck import DeckError, load_deck_text
from arlequin.results.tables import read_numeric_table
from arlequin.stepping.solver import Observer
from tests.unit.impact_scene import run_observed

#: A flat-ended steel cylinder (30 mm across: every particle under it sees the face normal +z),
#: 10 g, pressed by 32 N onto an 8 x 8 x 3 mm soft SPH block (1 mm spacing, bottom layer fixed)
#: while it slides at 5 m/s along x: 120 steps of 8.4 us. The normal force swings 0 .. 63 N;
#: friction slows the body to 3.95 m/s.
SLIDE = """
materials:
  soft: {{model: elastic, density: 2300, young: 30 MPa, poisson: 0.2}}
  steel: {{model: rigid, density: 7850}}
parts:
  slider:
    kind: rigid
    material: steel
    shape: {{cylinder: {{diameter: 30 mm, length: 5 mm}}}}
    mass: 10 g
    tip: [0, 0, "2.5 mm"]
    axis: [0, 0, -1]
    velocity: [5, 0, 0]
    rotation: fixed   # the sliding law on a body that does not tip over (the moment is absorbed)
  block:
    kind: sph
    material: soft
    region: {{box: {{min: ["-4 mm", "-4 mm", "0 mm"], max: ["4 mm", "4 mm", "3 mm"]}}}}
    spacing: 1 mm
constraints:
  - {{fix: all, where: {{box: {{min: ["-5 mm", "-5 mm", "-1 mm"], max: ["5 mm", "5 mm", "0.6 mm"]}}}}, parts: [block]}}
loads:
  - {{force: [0, 0, -32], where: {{sphere: {{centre: [0, 0, "2.5 mm"], radius: "1 mm"}}}}, parts: [slider]}}
contacts:
  - {{parts: [slider, block]{friction}}}
time: {{end: 1 ms, safety: 0.9}}
output:
  fields: null
{output}"""

MU = 0.3
V_REG = 1e-3


def slide(friction=f", friction: {MU}, friction_velocity: {V_REG}", output=""):
    return SLIDE.format(friction=friction, output=output)


class _Rows(Observer):
    """At every t^n: the contact forces on the body, the balance, and an independent measure of
    the state (numpy, from the body's signed distance): mu sum_i |f_n,i| |v_t,i| (W) with the
    velocities at t^n, and the bounds on the force ratio (see the test)."""

    def __init__(self):
        self.rows = []

    def state_arrays(self):
        return {}

    def sample(self, step, t, model, bal, dt):
        c, zb, zt = model.contacts[0], model.zones[0], model.zones[1]
        g, n = zb.physics.signed_distance(zt.X + zt.u, zb.X[0] + zb.u[0])
        pen = g < 0.0
        fn = -(c.k_const + c.k_per_mass * zt.mass[pen]) * g[pen]
        w = (zt.v[pen] + 0.5 * dt * zt.a[pen]) - (zb.v[0] + 0.5 * dt * zb.a[0])  # v^n, relative
        vt = np.linalg.norm(w - np.sum(w * n[pen], axis=1)[:, None] * n[pen], axis=1)
        # the force's own velocities are v^{n-1/2}: its slip and the particles' largest speed
        slip = zb.v[0, 0] - np.max(np.abs(zt.v[pen, 0]), initial=0.0)
        across = np.max(np.abs(zt.v[pen, 1]), initial=0.0)
        # the slip below which the damping cap would act: mu |f_n| / (m cap) = 2 mu |f_n| dt_stable / m
        cap_free = MU * np.max(fn, initial=0.0) / (c.cap * np.min(zt.mass)) if c.cap > 0.0 else 0.0
        normal = c.force_on_body - c.friction_force
        self.rows.append([t, np.linalg.norm(normal), np.linalg.norm(c.friction_force), bal.friction, bal.total,
                          MU * np.sum(fn * vt), slip, across, cap_free, zb.v[0, 0], c.friction_force[0],
                          np.count_nonzero(pen), normal[0], normal[1]])


def _run(text, tmp_path, overrides=()):
    return run_observed(_Rows(), text, tmp_path, overrides)


@pytest.fixture(scope="module")
def sliding(tmp_path_factory):
    return _run(slide(), tmp_path_factory.mktemp("slide"))


def test_sliding_body_takes_mu_times_the_normal_force_against_its_slip(sliding):
    model, r = sliding
    on = r[:, 11] > 0
    assert on[1:].all() and r[on, 1].max() > 60.0  # pressed from the first step, up to ~2 x 32 N
    ratio = r[on, 2] / (MU * r[on, 1])
    # per particle |f_t| = mu |f_n| |v_t| / sqrt(|v_t|^2 + v_reg^2), uncapped while |v_t| > 2 mu |f_n| dt / m
    # (asserted: the cap stays out), along -v_t; the sum over particles falls short of
    # mu sum |f_n| by the spread of the slip directions, 1 - cos(theta) <= theta^2 / 2 with
    # tan(theta) <= (largest particle speed across) / (smallest slip), and by v_reg^2 / (2 slip^2)
    slip, across = r[on, 6], r[on, 7]
    assert np.all(r[on, 8] < slip) and slip.min() > 3.5
    bound = 0.5 * (across / slip) ** 2 + 0.5 * (V_REG / slip) ** 2
    assert np.all(ratio <= 1.0 + 1e-12) and np.all(1.0 - ratio <= bound)
    print(f"|F_t| / (mu |F_n|): {ratio.min():.7f} .. {ratio.max():.7f}, bound {bound.max():.2g}")
    # against the slip (-x), and the body slows by it: M dV/dt = -F_t
    assert np.all(r[on, 10] < 0.0) and r[-1, 9] < 4.0
    assert np.abs(r[on, 12:14]).max() < 1e-12 * r[on, 1].max()  # the normal part is along z


def test_energy_balance_closes_with_the_friction_column_and_it_is_the_dissipated_work(sliding):
    model, r = sliding
    t, friction, total, rate = r[:, 0], r[:, 3], r[:, 4], r[:, 5]
    assert np.all(np.diff(friction) >= 0.0) and friction[-1] > 0.04  # 0.047 J of the 0.125 J
    # kinetic + strain + contact + friction - external work: the leapfrog balance with the
    # penalty potential's second-order error only (1.2e-8 J measured, 2.5e-7 of the dissipation)
    assert np.max(np.abs(total - total[0])) < 1e-5 * friction[-1]
    # the solver's trapezoid of the friction power over each step against the trapezoid of
    # mu |F_n| |v_t| at the sampled times t^n: two second-order quadratures of one integral,
    # apart by O((dt / T)^2) = 7e-5 of it, T = 1 ms the span of the force history (measured:
    # 1.2e-5 at most along the run, 1e-7 at the end)
    exact = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    bound = (model.dt / 1e-3) ** 2
    assert np.max(np.abs(friction - exact)) < bound * friction[-1]


def test_no_friction_leaves_the_slip_untouched_and_the_frictionless_kernel_alone(tmp_path):
    model, r = _run(slide(friction=""), tmp_path)
    c, zb, zt = model.contacts[0], model.zones[0], model.zones[1]
    assert c.friction == 0.0 and r[:, 11].max() > 0  # in contact, pressed
    # no tangential force at all: the body's slip speed stays 5 m/s to the bit, nothing dissipated
    assert np.all(r[:, 9] == 5.0) and np.all(r[:, 2] == 0.0) and np.all(r[:, 3] == 0.0)
    # the contact adds exactly the normal penalty forces of the unchanged kernel
    before = zt.f_int.copy()
    zt.f_int[:] = 0.0
    c.apply(model.zones)
    alone = np.zeros_like(zt.f_int)
    n, rb, tip = zt.n, zb.physics, zb.X[0] + zb.u[0]
    centre, radius = rb.bounding_sphere(tip)
    penalty_forces(zt.X, zt.u, zt.mass, tip, rb.axis, rb.perp, rb.shape.code, rb.shape.params, centre,
                   (radius + zt.spacing) ** 2, c.k_const, c.k_per_mass, rb.centre(zb.u[0]), alone, np.zeros(8),
                   np.zeros(3), np.zeros(3), np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, 3)),
                   np.zeros((n, 3)))
    assert np.array_equal(zt.f_int, alone) and np.any(alone != 0.0)
    zt.f_int[:] = before


def test_friction_state_survives_a_restart_bit_for_bit(tmp_path):
    text = slide(output="  checkpoint: {every: 0.35 ms}\n")
    run_deck(load_deck_text(text, tmp_path), tmp_path / "a", quiet=True)
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    summary = run_deck(load_deck_text(text, tmp_path), tmp_path / "b", quiet=True, restart=True)
    assert summary["finished"] and summary["restarts"][-1]["step"] > 60
    assert (tmp_path / "a" / "energy.csv").read_bytes() == (tmp_path / "b" / "energy.csv").read_bytes()
    header, rows = read_numeric_table(tmp_path / "a" / "energy.csv")
    assert "friction" in header and rows[-1][header.index("friction")] > 0.04


def test_friction_velocity_needs_friction(tmp_path):
    with pytest.raises(DeckError) as err:
        load_deck_text(slide(friction=", friction_velocity: 1 mm/s"), tmp_path)
    assert [i.path for i in err.value.issues] == ["contacts.0.friction_velocity"]
