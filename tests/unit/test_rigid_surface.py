"""The display shell of a rigid body (arlequin/contact/rigid.py ``Shape.surface``): a closed,
outward-oriented triangulation of the exact surface, and the field block it makes."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from arlequin.contact.rigid import RigidBody, Shape, perpendicular
from arlequin.model.zone import SurfaceFields
from arlequin.results.fields import Block
from arlequin.results.recorder import field_blocks, field_sources, zone_fields

SHAPES = {
    "sphere": Shape.sphere(5e-3),
    "cylinder": Shape.cylinder(12.6e-3, 26e-3),
    "ogive": Shape.ogive(12.6e-3, 3.0, 26e-3),
    "ogive_no_shank": Shape.ogive(10e-3, 0.5, 10e-3 * math.sqrt(0.25)),  # hemisphere, L = L_n
}
AXIS = np.array([1.0, -2.0, 2.0]) / 3.0  # oblique, so no axis-aligned accident hides an error


def _shell(kind, around=32, along=12):
    s = SHAPES[kind]
    v, t = s.surface(AXIS, perpendicular(AXIS), around, along)
    return s, v, t


def _volume(v, t):
    """Enclosed volume by the divergence theorem: sum of det[a, b, c] / 6 (> 0 when every
    triangle is counter-clockwise seen from outside)."""
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.sum(np.einsum("ij,ij->i", a, np.cross(b, c)))) / 6.0


@pytest.mark.parametrize("kind", SHAPES)
def test_shell_is_closed_and_consistently_oriented_every_edge_in_two_opposite_triangles(kind):
    _, v, t = _shell(kind)
    assert t.dtype == np.int32 and t.min() == 0 and t.max() == len(v) - 1
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    as_set = {tuple(e) for e in directed.tolist()}
    assert len(as_set) == len(directed)  # no directed edge twice: consistent orientation
    assert all((b, a) in as_set for a, b in as_set)  # each edge's twin: closed, no boundary
    edges = len(directed) // 2
    assert len(v) - edges + len(t) == 2  # Euler characteristic of a sphere-like shell


# (not the shankless ogive: the signed-distance kernel divides by its zero-length shank)
@pytest.mark.parametrize("kind", ["sphere", "cylinder", "ogive"])
def test_vertices_lie_on_the_exact_surface_and_normals_point_outward(kind):
    s, v, t = _shell(kind)
    body = RigidBody(s, AXIS, [0.1, 0.2, 0.3], 1.0)
    g, n = body.signed_distance(v + body.tip0)
    assert np.max(np.abs(g)) < 1e-12 * s.length  # on the profile to round-off
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    face_n = np.cross(b - a, c - a)
    assert np.all(np.linalg.norm(face_n, axis=1) > 0.0)  # no degenerate triangle
    # the exact outward normal at the face centroid (just inside the inscribed shell)
    _, n_c = body.signed_distance((a + b + c) / 3.0 + body.tip0)
    assert np.all(np.einsum("ij,ij->i", face_n, n_c) > 0.0)


def test_cylinder_shell_encloses_exactly_the_inscribed_prism():
    # the polygon of `around` sides inscribed in the radius a, times the length: no other error
    s, v, t = _shell("cylinder", around=24)
    a, length = s.radius, s.length
    prism = length * 0.5 * 24 * a * a * math.sin(2 * math.pi / 24)
    assert _volume(v, t) == pytest.approx(prism, rel=1e-13)


@pytest.mark.parametrize("kind", ["sphere", "ogive"])
def test_curved_shells_are_inscribed_and_converge_to_the_volume_at_second_order(kind):
    s = SHAPES[kind]
    errors = []
    for k in (1, 2, 4):
        _, v, t = _shell(kind, around=16 * k, along=6 * k)
        vol = _volume(v, t)
        assert vol < s.volume  # the chords cut inside a convex profile
        errors.append(1.0 - vol / s.volume)
    assert errors[0] < 0.05
    # halving every chord divides the error by ~4 (second order), 3.6 .. 4.4 allowed
    for e_coarse, e_fine in zip(errors, errors[1:]):
        assert 3.6 < e_coarse / e_fine < 4.4


def test_the_default_shell_counts_and_nose_tip_at_the_origin():
    s, v, t = _shell("ogive")
    rings = 12 + 1  # the nose arc and the base rim
    assert v.shape == (2 + 32 * rings, 3) and t.shape == (2 * 32 * rings, 3)
    assert np.array_equal(v[0], [0.0, 0.0, 0.0])  # the tip
    assert np.allclose(v[-1], -s.length * AXIS, rtol=0, atol=1e-15)  # the base centre


def test_rigid_zone_field_block_is_its_surface_moving_with_the_body():
    body = RigidBody(SHAPES["ogive"], [0.0, 0.0, -1.0], [0.0, 0.0, 20.5e-3], 0.015)
    assert isinstance(body, SurfaceFields)
    X = body.tip0[None, :].copy()
    zone = SimpleNamespace(
        name="projectile", physics=body, X=X, u=np.array([[1e-4, -2e-4, -3e-3]]),
        v=np.array([[0.0, 0.0, -660.0]]), a=np.array([[0.0, 0.0, -4e6]]), n=1,
    )
    kind, tris = body.field_mesh()
    verts, src = body.field_points(X)
    assert kind == "triangle" and tris is body.surface()[1]
    assert np.array_equal(verts, X[0] + body.surface()[0]) and np.array_equal(src, np.zeros(len(verts)))
    (block,) = field_blocks(SimpleNamespace(zones=[zone]), ["displacement", "velocity", "stress", "damage"])
    assert isinstance(block, Block) and block.kind == "triangle"
    assert np.array_equal(block.points, verts) and np.array_equal(block.cells, tris)
    assert block.variables == {"displacement": ("node", 3), "velocity": ("node", 3),
                               "stress": ("node", 6), "damage": ("node", 1)}
    dt = 1e-8
    data = zone_fields(zone, list(block.variables), dt, field_sources(zone))
    nv = len(verts)
    assert np.array_equal(data["displacement"], np.repeat(zone.u, nv, axis=0))  # a translation
    assert np.array_equal(data["velocity"], np.repeat(zone.v + 0.5 * dt * zone.a, nv, axis=0))
    assert data["stress"].shape == (nv, 6) and not data["stress"].any()
    assert data["damage"].shape == (nv,) and not data["damage"].any()
    assert all(data[v].shape == block.shape(v) for v in block.variables)
