"""A fixed rigid wall (``shape: {plane: ...}, fixed: true``, arlequin/contact/rigid.py) stops a
bar of FE nodes or SPH particles with the penalty contact of arlequin/contact/penalty.py.

An elastic bar of length L striking a rigid wall at v0 stays in contact for 2 L / c and leaves at
-v0 (the compression wave runs up and back): its momentum is reversed, the wall's impulse is 2 M
v0, and kinetic + strain + contact (+ viscous) energy is constant. The wall never moves.
"""

from __future__ import annotations

import numpy as np
import pytest

from arlequin.app.runner import run_deck
from arlequin.contact.rigid import PLANE, Shape, profile_distance
from arlequin.deck import DeckError, load_deck_text
from arlequin.results.tables import read_numeric_table, read_table

#: a 2 x 2 x 20 mm bar (rho 1000, E 1 GPa, nu 0: c = 1000 m/s, 2 L / c = 40 us) at 10 m/s
#: towards the wall z = 0, its lowest points 0.1 mm above it; 70 us
WALL = """
materials:
  soft: {{model: elastic, density: 1000, young: 1 GPa, poisson: 0.0}}
parts:
  wall:
    kind: rigid
    shape: {{plane: {{point: [0, 0, 0], normal: [0, 0, 1]}}}}
    fixed: true
  bar:
{bar}
initial:
  - {{velocity: [0, 0, -10]}}
contacts:
  - {{parts: [wall, bar]}}
time: {{end: 70 us, safety: 0.9}}
output:
  fields: null
"""

FE_BAR = """    kind: fe
    material: soft
    mesh: {box: {min: ["-1 mm", "-1 mm", "0.1 mm"], max: ["1 mm", "1 mm", "20.1 mm"], cells: [2, 2, 20]}}
    element: hex8_full"""

#: 1 mm particles whose lowest centres are 0.1 mm above the wall (the contact acts on centres)
SPH_BAR = """    kind: sph
    material: soft
    region: {box: {min: ["-2 mm", "-2 mm", "-0.4 mm"], max: ["2 mm", "2 mm", "19.6 mm"]}}
    spacing: 1 mm"""


def test_the_plane_s_signed_distance_is_the_height_above_it():
    out = np.zeros(3)
    for zeta in (-2.0, 0.0, 3.0):
        profile_distance(zeta, 5.0, PLANE, Shape.plane().params, out)
        assert out[0] == -zeta and (out[1], out[2]) == (-1.0, 0.0)
    from arlequin.contact.rigid import RigidBody

    body = RigidBody(Shape.plane(), [0.0, 0.0, 2.0], [1.0, 2.0, 3.0], 1.0, held=True)
    g, n = body.signed_distance(np.array([[5.0, -7.0, 4.5], [0.0, 0.0, 2.0]]))
    assert g.tolist() == [1.5, -1.0] and n.tolist() == [[0.0, 0.0, 1.0]] * 2
    assert body.bounding_sphere(body.tip0)[1] == np.inf and not body.rotates


@pytest.mark.parametrize("bar, reversal, error", [(FE_BAR, 0.02, 1e-3), (SPH_BAR, 0.02, 5e-3)], ids=["fe", "sph"])
def test_an_elastic_bar_rebounds_from_a_fixed_wall_with_its_momentum_reversed(bar, reversal, error, tmp_path):
    summary = run_deck(load_deck_text(WALL.format(bar=bar), tmp_path), tmp_path / "out", quiet=True)
    assert summary["finished"]
    h, e = read_numeric_table(tmp_path / "out" / "energy.csv")
    col = {k: e[:, i] for i, k in enumerate(h)}
    p0, p1 = col["momentum_z"][0], col["momentum_z"][-1]
    k0 = col["kinetic"][0]
    drift = np.max(np.abs(col["total"] - col["total"][0])) / k0
    print(f"momentum after / before {p1 / p0:.4f}, energy error {drift:.2e} of the initial kinetic energy")
    assert col["contact"].max() > 0.0 and col["contact"][-1] == 0.0  # touched, and left
    assert abs(p1 / p0 + 1.0) < reversal  # measured: fe 0.980, sph 0.994
    assert drift < error  # measured: fe 5.0e-4, sph 1.1e-3 (the viscous work is in the balance)
    hb, rows = read_table(tmp_path / "out" / "bodies.csv")
    b = np.array([[float(x) for x in r[2:]] for r in rows])
    bc = {k: b[:, i] for i, k in enumerate(hb[2:])}
    assert {r[1] for r in rows} == {"wall"}
    for k in ("centre_x", "centre_y", "centre_z", "velocity_z", "angular_velocity_x", "q_x"):
        assert np.all(bc[k] == 0.0), k  # held
    impulse = np.trapezoid(bc["force_z"], col["time"])  # the same sample times as energy.csv
    assert impulse == pytest.approx(p0 - p1, rel=1e-3)  # the bar's change of momentum, on the wall


def test_a_plane_must_be_fixed_and_has_no_tip(tmp_path):
    text = WALL.format(bar=FE_BAR)
    with pytest.raises(DeckError) as err:
        load_deck_text(text.replace("    fixed: true\n", ""), tmp_path)
    assert "parts.wall.fixed" in str(err.value)
    with pytest.raises(DeckError) as err:
        load_deck_text(text.replace("    fixed: true\n", "    fixed: true\n    tip: [0, 0, 0]\n"), tmp_path)
    assert "parts.wall.tip" in str(err.value)


def test_fixed_true_holds_any_rigid_body(tmp_path):
    """A fixed sphere as the target of the bar: neither moves nor turns, and the bar rebounds."""
    text = WALL.format(bar=FE_BAR).replace(
        "    shape: {plane: {point: [0, 0, 0], normal: [0, 0, 1]}}\n",
        "    material: steel\n    shape: {sphere: {radius: 5 mm}}\n    tip: [0, 0, 0]\n    axis: [0, 0, 1]\n",
    ).replace("materials:\n", "materials:\n  steel: {model: rigid, density: 7850}\n")
    deck = load_deck_text(text, tmp_path)
    summary = run_deck(deck, tmp_path / "out", quiet=True)
    hb, rows = read_table(tmp_path / "out" / "bodies.csv")
    b = np.array([[float(x) for x in r[2:]] for r in rows])
    assert np.all(b[:, 0:3] == b[0, 0:3]) and np.all(b[:, 3:9] == 0.0)  # centre, velocity, spin
    assert np.max(np.abs(b[:, 15])) > 0.0  # pushed
    assert summary["rigid"]["wall"]["final_speed"] == 0.0
