"""Particles against an FE zone's surface (arlequin/contact/surface.py): the boundary, the
closest point, and a steel block that strikes a block of particles and rebounds."""

from __future__ import annotations

import numpy as np
import pytest

from arlequin.contact.surface import _closest_on_triangle, boundary_quads
from arlequin.fe.mesh import box_mesh

#: a 2 mm steel cube (1 mm hexahedra) at 200 m/s into a block of rock particles 0.3 mm ahead
HAMMER = """
materials:
  steel: {{model: elastic, density: 7850, young: 200 GPa, poisson: 0.3}}
  rock: {{model: elastic, density: 2300, young: 30 GPa, poisson: 0.2}}
parts:
  hammer:
    kind: fe
    material: steel
    mesh: {{box: {{min: [0, 0, 0], max: ["2 mm", "2 mm", "2 mm"], cells: [2, 2, 2]}}}}
    element: hex8_reduced
  block:
    kind: sph
    material: rock
    region: {{box: {{min: ["2.3 mm", "-0.5 mm", "-0.5 mm"], max: ["4.3 mm", "2.5 mm", "2.5 mm"]}}}}
    spacing: 0.5 mm
contacts:
  - {{parts: [hammer, block]}}
initial:
  - {{velocity: [200, 0, 0], parts: [hammer]}}
{constraints}
time: {{end: 6 us, safety: {safety}}}
output:
  fields: null
  probes:
    - {{name: hammer_vx, point: ["1 mm", "1 mm", "1 mm"], part: hammer, quantity: velocity, component: x}}
    - {{name: block_vx, point: ["3.3 mm", "1 mm", "1 mm"], part: block, quantity: velocity, component: x}}
"""


def hammer_deck(safety: float = 0.9, constraints: str = "") -> str:
    return HAMMER.format(safety=safety, constraints=constraints)


def test_the_boundary_of_a_box_mesh_is_its_outer_faces_each_pointing_out():
    X, conn = box_mesh([0, 0, 0], [3.0, 2.0, 1.0], (3, 2, 1))
    quads = boundary_quads(conn)
    assert quads.shape == (2 * (3 * 2 + 2 * 1 + 1 * 3), 4)
    a, b, d = (X[quads[:, k]] for k in (0, 1, 3))
    n = np.cross(b - a, d - a)
    out = X[quads].mean(axis=1) - np.array([1.5, 1.0, 0.5])  # from the box centre
    assert np.all(np.einsum("ij,ij->i", n, out) > 0)
    on_x0 = boundary_quads(conn, lambda f: np.all(X[f, 0] == 0.0, axis=1))
    assert on_x0.shape[0] == quads.shape[0] - 2  # the two faces on x = 0 dropped


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_closest_point_of_a_triangle_is_nearer_than_any_point_of_it(seed):
    rng = np.random.default_rng(seed)
    a, b, c = rng.normal(size=(3, 3))
    s, t = rng.random((2, 20000))
    s, t = np.where(s + t > 1, 1 - s, s), np.where(s + t > 1, 1 - t, t)
    cloud = a + s[:, None] * (b - a) + t[:, None] * (c - a)  # the triangle, sampled
    q, w = np.empty(3), np.empty(3)
    for p in rng.normal(scale=2.0, size=(200, 3)):  # points in every Voronoi region
        _closest_on_triangle(p, a, b, c, q, w)
        assert np.all(w >= -1e-12) and abs(w.sum() - 1) < 1e-12
        np.testing.assert_allclose(q, w[0] * a + w[1] * b + w[2] * c, atol=1e-14)
        assert np.linalg.norm(p - q) <= np.min(np.linalg.norm(cloud - p, axis=1)) + 1e-12


def _run(tmp_path, text, name):
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck_text

    deck = load_deck_text(text, tmp_path)
    summary = run_deck(deck, tmp_path / name, quiet=True)
    energy = np.genfromtxt(tmp_path / name / "energy.csv", delimiter=",", names=True)
    probes = np.genfromtxt(tmp_path / name / "probes.csv", delimiter=",", names=True)
    return summary, energy, probes


def test_a_block_struck_by_an_fe_hammer_conserves_momentum_and_energy_to_second_order(tmp_path):
    """The hammer stops against the particles and comes back slower; the reactions on its
    surface nodes equal and oppose the particles' forces (momentum to round-off), and the
    energy balance closes to an error that falls as dt^2 (the penalty spring's onset)."""
    errors = {}
    for safety in (0.9, 0.45):
        s, e, p = _run(tmp_path, hammer_deck(safety), f"s{safety}")
        assert s["finished"]
        c = s["contacts"][0]
        assert c["name"] == "hammer+block" and c["peak_force"] > 0
        assert np.max(np.abs(e["momentum_x"] - e["momentum_x"][0])) < 1e-12 * abs(e["momentum_x"][0])
        assert np.max(np.abs(e["contact"])) > 0.01 * e["kinetic"][0]
        assert p["hammer_vx"][-1] < 0.8 * 200.0 and p["block_vx"].max() > 10.0  # the blow is passed on
        errors[safety] = s["energy"]["max_total_energy_error_over_peak_kinetic"]
    assert errors[0.9] < 5e-3
    assert errors[0.9] / errors[0.45] > 3.0  # second order: 4 for an exact dt^2 law


def test_the_faces_on_a_symmetry_plane_of_the_fe_part_are_not_its_surface(tmp_path):
    from arlequin.deck import load_deck_text
    from arlequin.model.builder import build_model

    plain = build_model(load_deck_text(hammer_deck(), tmp_path))
    half = build_model(load_deck_text(hammer_deck(constraints=(
        "constraints:\n  - {symmetry: y, where: {plane: {y: 0}}, parts: [hammer]}")), tmp_path))
    assert plain.contacts[0].quads.shape[0] == 24
    assert half.contacts[0].quads.shape[0] == 20  # the 4 faces on y = 0 are not a surface
