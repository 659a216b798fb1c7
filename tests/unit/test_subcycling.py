"""Subcycling of coupled FE zones (time.subcycling, arlequin/stepping/subcycling.py).

Small mixed bars (decks/bar_mixed.yaml with a 2 x 2 mm section): FE cubes of 1 mm on
[0, 25 mm], SPH on [23, 36 mm], overlap [23, 25 mm], nu = 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from arlequin.deck import DeckError, load_deck_text
from arlequin.model.builder import build_model
from arlequin.stepping.solver import Observer, run
from arlequin.stepping.subcycling import SubcycledFE

DECK = """
materials:
  concrete: {{model: elastic, density: 2300, young: 30 GPa, poisson: 0.0}}
parts:
  bar_fe:
    kind: fe
    material: concrete
    mesh: {{box: {{min: [0, 0, 0], max: ["25 mm", "2 mm", "2 mm"], cells: [25, 2, 2]}}}}
    element: hex8_reduced
  bar_sph:
    kind: sph
    material: concrete
    region: {{box: {{min: ["23 mm", 0, 0], max: ["36 mm", "2 mm", "2 mm"]}}}}
    spacing: {spacing!r}
    smoothing: 1.0
    hourglass: 1.0
    viscosity: {{linear: 0.0, quadratic: 1.5}}
couplings:
  - parts: [bar_fe, bar_sph]
    overlap: {{box: {{min: ["23 mm", 0, 0], max: ["25 mm", "2 mm", "2 mm"]}}}}
    weights: {{bar_sph: 0.999, bar_fe: 0.001}}
initial:
  - velocity: ["exp(-0.025*(x*1000 - 18)**2)", 0, 0]
{extra}
time: {{end: {end!r}, subcycling: {subcycling}}}
output:
  fields: null
  probes:
    - {{name: centre, point: ["18 mm", "1 mm", "1 mm"], quantity: velocity, component: x}}
"""


def _model(ratio, subcycling, end=22e-6, extra="", overrides=()):
    text = DECK.format(spacing=1e-3 / ratio, end=end, subcycling="true" if subcycling else "false", extra=extra)
    return build_model(load_deck_text(text, Path("."), list(overrides)))


class _Rows(Observer):
    """Observer keeping the balance and the probe at every sample."""

    def __init__(self):
        self.steps, self.rows = [], []

    def sample(self, step, t, model, bal, dt, last=False):
        from arlequin.results.recorder import probe_value

        self.steps.append(step)
        self.rows.append([t, bal.kinetic, bal.internal, bal.hourglass, bal.total, *bal.momentum, bal.residual,
                          probe_value(model.probes[0], model.zones[model.probes[0].zone], dt)])

    def array(self):
        return np.array(self.rows)


def test_subcycling_with_ratio_one_reproduces_the_single_step_run_bitwise():
    # at 1:1 the FE zone limits the step (dt = 0.9 dt_FE), so m = floor(0.9 dt_FE / dt) = 1: the
    # subcycled path (partition, E_small, kick weights) must then be the single-step scheme
    runs = []
    for sc in (False, True):
        model = _model(1, sc, end=6e-6)
        obs = _Rows()
        run(model, obs)
        runs.append((model, obs))
    (m0, o0), (m1, o1) = runs
    assert m1.substeps == 1 and isinstance(m1.zones[0].physics, SubcycledFE)
    assert m1.zones[0].physics.subcycle.small.size > 0 and m1.n_steps == m0.n_steps
    assert o0.steps == o1.steps
    np.testing.assert_array_equal(o0.array(), o1.array())
    for z0, z1 in zip(m0.zones, m1.zones):
        np.testing.assert_array_equal(z0.u, z1.u)
        np.testing.assert_array_equal(z0.v, z1.v)
        np.testing.assert_array_equal(z0.a, z1.a)


def test_partition_puts_overlap_buffer_and_prescribed_nodes_on_the_small_step():
    extra = "constraints:\n  - {velocity: [0.1, null, null], where: {plane: {x: 0}}, parts: [bar_fe]}"
    model = _model(3, True, extra=extra)
    assert model.substeps == 2
    z = model.zones[0]
    sc = z.physics.subcycle
    conn = z.physics.fe.conn
    assert np.intersect1d(sc.small, sc.large).size == 0 and sc.small.size + sc.large.size == z.n
    x = np.round(z.X[:, 0] * 1e3, 9)
    # overlap nodes (x = 23..25 mm), the buffer layer (x = 22 mm) and the prescribed end (x = 0)
    expected = np.flatnonzero((x >= 22) | (x == 0))
    np.testing.assert_array_equal(sc.small, expected)
    # the coupling and the prescribed motion touch only S nodes
    assert np.isin(model.couplings[0].operator.fe_nodes, sc.small).all()
    assert np.isin(model.prescribed[0].index, sc.small).all()
    # every element of an S node is evaluated on the small step: its force there is complete
    in_s = np.zeros(z.n, dtype=bool)
    in_s[sc.small] = True
    np.testing.assert_array_equal(sc.small_elements, np.flatnonzero(in_s[conn].any(axis=1)))
    # the n_steps is a whole number of coarse steps
    assert model.n_steps % model.substeps == 0


def test_small_step_elements_give_the_whole_internal_force_on_small_nodes_bitwise():
    model = _model(3, True)
    z = model.zones[0]
    sc = z.physics.subcycle
    rng = np.random.default_rng(0)
    u = 1e-6 * rng.standard_normal((z.n, 3))
    full = np.zeros((z.n, 3))
    z.physics.fe.internal_forces(u, None, 1e-8, full)
    small = np.full((z.n, 3), np.nan)
    sc.internal_forces(u, 1e-8, small)
    np.testing.assert_array_equal(small[sc.small], full[sc.small])
    # the E_small impulse acts on E_small's nodes only and sums to zero over them (momentum)
    interior = np.setdiff1d(sc.large, sc.sub_nodes)
    assert interior.size > 0 and np.all(small[interior] == 0.0)
    assert np.abs(small.sum(axis=0)).max() <= 1e-12 * np.abs(small).sum(axis=0).max()


def test_coarse_kick_force_is_small_plus_m_times_large():
    # f_kick = f_small + m f_large with f_large = f_full - f_small: the S rows are f_small exactly
    model = _model(4, True)  # m = 3
    z, m = model.zones[0], model.substeps
    sc = z.physics.subcycle
    rng = np.random.default_rng(1)
    u = 1e-6 * rng.standard_normal((z.n, 3))
    full = np.zeros((z.n, 3))
    z.physics.fe.internal_forces(u, None, 1e-8, full)
    small = np.zeros((z.n, 3))
    sc.internal_forces(u, 1e-8, small)
    kick = full.copy()
    sc.coarse_forces(u, 1e-8, kick)
    np.testing.assert_array_equal(kick[sc.small], small[sc.small])
    np.testing.assert_allclose(kick, small + m * (full - small), rtol=0, atol=1e-12 * np.abs(full).max())


def test_large_step_nodes_hold_their_velocity_between_coarse_times_and_move_linearly():
    model = _model(4, True, end=2e-6)  # 1:4: m = 3
    m = model.substeps
    assert m == 3
    z = model.zones[0]
    # the L nodes of E_large only (those on E_small also get its fine impulses)
    large = np.setdiff1d(z.physics.subcycle.large, z.physics.subcycle.sub_nodes)

    class Fine(Observer):
        def __init__(self):
            self.v, self.u = [], []

        def sample(self, step, t, model, bal, dt, last=False):
            self.v.append(z.v[large].copy())
            self.u.append(z.u[large].copy())

    obs = Fine()
    run(model, obs)
    assert len(obs.v) == model.n_steps // m + 1  # sampled at the coarse times only
    # between coarse times T and T + m dt the L nodes moved by m dt v^{T+dT/2}, the held velocity
    for k in range(1, len(obs.v)):
        np.testing.assert_allclose(obs.u[k] - obs.u[k - 1], m * model.dt * obs.v[k], rtol=1e-12, atol=1e-22)


@pytest.mark.parametrize("ratio", [3, 5])
def test_subcycled_mixed_bar_keeps_the_constraint_to_roundoff_and_a_bounded_energy_error(ratio):
    model = _model(ratio, True)
    obs = _Rows()
    run(model, obs)
    r = obs.array()
    m = model.substeps
    assert m == {3: 2, 5: 4}[ratio]
    # the residual sampled is the largest over every fine step since the previous sample
    assert r[:, 8].max() < 1e-12
    peak = r[:, 1].max()
    err = np.abs(r[:, 4] - r[0, 4]) / peak
    p = r[:, 5]
    dp = np.abs(p - p[0]) / abs(p[0])
    back = (r[:, 0] > 19e-6) & (r[:, 0] < 21e-6)  # both half pulses back at x = 18 mm, t = 2 L/c
    print(f"1:{ratio} m = {m}: energy error max {err.max():.3e} end {err[-1]:.3e} at 2L/c {err[back].min():.3e}; "
          f"momentum max {dp.max():.3e} end {dp[-1]:.3e}")
    # measured 9.0e-4 (m = 2) and 2.2e-3 (m = 4): the leapfrog balance is not an exact invariant
    # of the two-rate scheme; the error is O(dT^2), returns near zero when the pulse is back in
    # the FE bulk (t = 2 L/c) and does not drift
    assert err.max() < {3: 1.2e-3, 5: 2.7e-3}[ratio]
    assert err[back].min() < 0.1 * err.max()
    # every element's impulse sums to zero over its nodes: momentum to round-off (measured 3e-15)
    assert dp.max() < 1e-12
    assert np.abs(r[:, 6:8]).max() < 1e-12 * abs(p[0])


def test_subcycling_flag_accepts_only_booleans():
    with pytest.raises(DeckError, match="true or false"):
        _model(1, False, overrides=["time.subcycling=1"])
    text = DECK.format(spacing=1e-3, end=1e-6, subcycling="false", extra="")
    assert load_deck_text(text.replace(", subcycling: false", ""), Path(".")).time.subcycling is False
