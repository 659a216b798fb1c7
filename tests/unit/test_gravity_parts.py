"""Gravity acts on the parts it names, times its history (docs/deck.md, ``loads``).

Two free SPH blocks far apart, gravity on one of them with a ramp: that block falls with
v(t) = -g t^2 / (2 t_r) while t < t_r (central differences integrate a linear acceleration
exactly) and the other does not move.
"""

from __future__ import annotations

import numpy as np

from arlequin.deck import load_deck_text
from arlequin.model.builder import build_model
from arlequin.stepping.solver import Observer, run

DECK = """
materials:
  m: {model: elastic, density: 2000, young: 1 GPa, poisson: 0.2}
parts:
  a:
    kind: sph
    material: m
    region: {box: {min: [0, 0, 0], max: ["4 mm", "4 mm", "4 mm"]}}
    spacing: 1 mm
  b:
    kind: sph
    material: m
    region: {box: {min: ["20 mm", 0, 0], max: ["24 mm", "4 mm", "4 mm"]}}
    spacing: 1 mm
loads:
  - {gravity: [0, 0, -1000], parts: [a], history: {ramp: 20 us}}
time: {end: 10 us}
output: {fields: null}
"""


class Speeds(Observer):
    """Keeps (t, mean z velocity of a at t^n, largest |v| of b) at every step."""

    def __init__(self):
        self.rows = []

    def sample(self, step, t, model, bal, dt):
        a, b = model.zones
        # the stepper holds v^{n-1/2}; v^n = v^{n-1/2} + dt/2 a^n (as tests/unit/test_rigid_contact.py)
        self.rows.append((t, (a.v[:, 2] + 0.5 * dt * a.a[:, 2]).mean(), np.abs(b.v).max()))


def test_gravity_moves_only_the_parts_it_names_and_follows_its_history(tmp_path):
    model = build_model(load_deck_text(DECK, tmp_path))
    assert [g.zones for g in model.gravity] == [(0,)]
    obs = Speeds()
    run(model, obs)
    t, va, vb = np.array(obs.rows).T
    assert vb.max() == 0.0 and len(t) >= 8
    # a uniform body force leaves the block undeformed, and the leapfrog integrates the ramp's
    # linear acceleration a = -g t / t_r exactly (the trapezoidal rule): v = -g t^2 / (2 t_r)
    exact = -1000.0 * t**2 / (2 * 20e-6)
    np.testing.assert_allclose(va, exact, rtol=1e-10, atol=1e-12)
    assert va[-1] < -2.4e-3  # -2.5 mm/s at 10 us
