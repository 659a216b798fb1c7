"""A plane section of the parts (arlequin/analysis/section.py): the polygons of cut hexahedra tile
the section exactly, a node field is interpolated exactly where it is linear, one lattice layer is
picked whatever the plane's position, and a surface's outline is closed and on its surface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arlequin.analysis.section import hexahedron_section, in_plane, particles_near, surface_section
from arlequin.fe.mesh import box_mesh


def _area(polygons, counts) -> np.ndarray:
    """Shoelace area of each padded polygon (the padding repeats the last vertex: no area)."""
    x, y = polygons[..., 0], polygons[..., 1]
    return 0.5 * (x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y).sum(axis=1)


@pytest.fixture(scope="module")
def block():
    """3 x 2 x 4 cells on [0, 3] x [0, 2] x [0, 4] (m)."""
    return box_mesh((0.0, 0.0, 0.0), (3.0, 2.0, 4.0), (3, 2, 4))


@pytest.mark.parametrize("axis,position", [(0, 1.3), (1, 0.25), (2, 3.999), (2, 2.0), (0, 0.0), (1, 2.0)])
def test_cut_cells_tile_the_section_of_a_block_once(block, axis, position):
    """Between node planes and on them (inside: one face from the + side; on a boundary: the
    boundary face) the polygons are counter-clockwise and their areas add up to the block's
    section, each cell counted once."""
    points, cells = block
    cut, polygons, counts, _ = hexahedron_section(points, cells, axis, position)
    u, v = in_plane(axis)
    extent = np.ptp(points, axis=0)
    area = _area(polygons, counts)
    assert np.all(area > 0)  # counter-clockwise, none degenerate
    assert area.sum() == pytest.approx(extent[u] * extent[v], rel=1e-12)
    n_cells_in_plane = round(extent[u] * extent[v])  # unit cells
    assert cut.size == n_cells_in_plane == np.unique(cut).size


def test_a_linear_node_field_is_exact_at_every_polygon_vertex(block):
    points, cells = block
    field = 2.0 + 3.0 * points[:, 0] - 1.5 * points[:, 1] + 0.5 * points[:, 2]
    displacement = 1e-3 * points[:, [0, 2]]
    _, polygons, counts, values = hexahedron_section(points, cells, 1, 0.7,
                                                     np.column_stack([displacement, field]))
    x, z = polygons[..., 0], polygons[..., 1]
    np.testing.assert_allclose(values[..., 2], 2.0 + 3.0 * x - 1.5 * 0.7 + 0.5 * z, rtol=0, atol=1e-12)
    np.testing.assert_allclose(values[..., :2], 1e-3 * polygons, rtol=0, atol=1e-15)


def test_a_sheared_cell_cut_obliquely_gives_the_exact_parallelogram():
    """A cell sheared in x by z (still planar faces): the section y = c is the parallelogram
    of the sheared square, area 1 whatever the shear."""
    points, cells = box_mesh((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (1, 1, 1))
    sheared = points.copy()
    sheared[:, 0] += 0.4 * points[:, 2]
    _, polygons, counts, _ = hexahedron_section(sheared, cells, 1, 0.3)
    assert counts.tolist() == [4]
    assert _area(polygons, counts)[0] == pytest.approx(1.0, rel=1e-12)
    corners = {tuple(np.round(p, 12)) for p in polygons[0, :4]}
    assert corners == {(0.0, 0.0), (1.0, 0.0), (0.4, 1.0), (1.4, 1.0)}


def test_a_plane_outside_the_mesh_cuts_nothing(block):
    points, cells = block
    cut, polygons, counts, values = hexahedron_section(points, cells, 2, 4.5, points[:, 0])
    assert cut.size == 0 and polygons.shape == (0, 20, 2) and values.shape == (0, 20)


@pytest.mark.parametrize("position", [0.0, 0.25, 0.5, 0.5 + 1e-13, 0.75, 1.0, 1.999, 2.0])
def test_one_lattice_layer_is_picked_wherever_the_plane_lies(position):
    """The cell-centred lattice of spacing 0.5 (layers at 0.25, 0.75, ...): the half-open slab
    (-s/2, s/2] holds one layer, also for a plane half-way between two layers (the upper one) or
    on a symmetry plane at 0 (the first layer); on the lattice's far face, where that slab is
    empty, [-s/2, s/2) gives the last layer."""
    s = 0.5
    g = (np.arange(4) + 0.5) * s
    lattice = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    chosen = particles_near(lattice, s, 2, position)
    layers = np.unique(lattice[chosen, 2])
    assert layers.size == 1 and chosen.size == 16
    d = layers[0] - position
    assert (-0.5 * s < d <= 0.5 * s + 1e-12) or (position == 2.0 and d == -0.5 * s)


def test_the_outline_of_a_rigid_sphere_is_closed_and_on_its_surface():
    from arlequin.contact.rigid import Shape

    radius = 0.01
    vertices, triangles = Shape.sphere(radius).surface(np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]))
    centre = np.array([0.0, 0.0, radius])  # the tip (the front pole, nose along -z) is the origin
    segments = surface_section(vertices, triangles, 1, 0.0)
    r = np.linalg.norm(segments - centre[[0, 2]], axis=2)
    # inscribed shell: every end on a triangle's edge, within the chord's sagitta of the sphere
    sagitta = radius * (1.0 - math.cos(math.pi / 12))
    assert np.all(r <= radius * (1 + 1e-12)) and np.all(r >= radius - sagitta)
    ends = np.round(segments.reshape(-1, 2), 12)
    _, count = np.unique(ends, axis=0, return_counts=True)
    assert np.all(count == 2)  # every end is shared by two segments: a closed outline
    assert surface_section(vertices, triangles, 1, 2 * radius).shape == (0, 2, 2)
