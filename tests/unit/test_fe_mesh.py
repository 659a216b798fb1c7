"""FE meshes: structured boxes, meshio import rules, node-to-element map."""

from __future__ import annotations

import meshio
import numpy as np
import pytest

from arlequin.fe.hex8 import NODE_SIGNS
from arlequin.fe.mesh import (
    MeshError,
    box_mesh,
    corner_jacobians,
    drop_elements,
    node_element_csr,
    orient_hexahedra,
    read_mesh,
)
from arlequin.stepping.solver import Observer


def test_box_mesh_counts_numbering_and_right_handed_vtk_order():
    lo, hi, cells = np.array([0.0, -1.0, 2.0]), np.array([3.0, 1.0, 2.5]), (3, 4, 5)
    X, conn = box_mesh(lo, hi, cells)
    assert X.shape == (4 * 5 * 6, 3) and X.dtype == np.float64
    assert conn.shape == (60, 8) and conn.dtype == np.int32
    h = (hi - lo) / cells
    # node (i, j, k) -> i + (nx+1) (j + (ny+1) k), x fastest
    i, j, k = 2, 3, 4
    np.testing.assert_allclose(X[i + 4 * (j + 5 * k)], lo + h * [i, j, k], rtol=1e-15)
    # every element is a right-handed copy of the reference cube in VTK order
    rel = (X[conn] - X[conn[:, :1]]) / h
    np.testing.assert_allclose(rel, np.broadcast_to((NODE_SIGNS + 1) / 2, rel.shape), atol=1e-12)
    np.testing.assert_allclose(corner_jacobians(X, conn), np.prod(h / 2), rtol=1e-12)
    # element (i, j, k) -> i + nx (j + ny k)
    e = 1 + 3 * (2 + 4 * 3)
    np.testing.assert_allclose(X[conn[e, 0]], lo + h * [1, 2, 3], rtol=1e-15)


def test_box_mesh_rejects_empty_boxes():
    with pytest.raises(MeshError):
        box_mesh([0, 0, 0], [1, 1, 1], [0, 1, 1])
    with pytest.raises(MeshError):
        box_mesh([0, 0, 0], [1, 0, 1], [1, 1, 1])


def test_node_element_csr_lists_every_slot_once_in_increasing_order():
    X, conn = box_mesh([0, 0, 0], [1, 1, 1], [3, 2, 2])
    ptr, slot = node_element_csr(conn, len(X))
    assert ptr.dtype == np.int64 and slot.dtype == np.int64
    assert ptr[0] == 0 and ptr[-1] == conn.size
    np.testing.assert_array_equal(np.sort(slot), np.arange(conn.size))
    for n in range(len(X)):
        s = slot[ptr[n] : ptr[n + 1]]
        assert np.all(np.diff(s) > 0)
        np.testing.assert_array_equal(conn.ravel()[s], n)
    # corner nodes touch 1 element, interior nodes 8
    counts = np.diff(ptr)
    assert counts.min() == 1 and counts.max() == 8


def test_meshio_vtu_round_trip_preserves_nodes_and_elements(tmp_path):
    X, conn = box_mesh([0, 0, 0], [36.0, 5.0, 5.0], [6, 2, 2])  # drawn in mm
    path = tmp_path / "bar.vtu"
    meshio.write(path, meshio.Mesh(X, [("hexahedron", conn)]))
    Xr, connr, sets = read_mesh(path, scale=1e-3)
    np.testing.assert_allclose(Xr, X * 1e-3, rtol=1e-15)
    np.testing.assert_array_equal(connr, conn)
    assert connr.dtype == np.int32 and sets == {}


def test_mirrored_elements_are_reoriented_to_a_positive_jacobian(tmp_path):
    X, conn = box_mesh([0, 0, 0], [2.0, 1.0, 1.0], [2, 1, 1])
    mirrored = conn.copy()
    mirrored[1] = conn[1][[0, 3, 2, 1, 4, 7, 6, 5]]  # left-handed second element
    path = tmp_path / "mirrored.vtu"
    meshio.write(path, meshio.Mesh(X, [("hexahedron", mirrored)]))
    _, connr, _ = read_mesh(path)
    np.testing.assert_array_equal(connr, conn)
    fixed, n = orient_hexahedra(X, mirrored)
    assert n == 1 and np.all(corner_jacobians(X, fixed) > 0)


def test_folded_hexahedron_is_rejected():
    X, conn = box_mesh([0, 0, 0], [1.0, 1.0, 1.0], [1, 1, 1])
    X = X.copy()
    X[conn[0, 6]] = [-0.5, -0.5, -0.5]  # pull the far corner through the element
    with pytest.raises(MeshError, match="folded or degenerate"):
        orient_hexahedra(X, conn)


@pytest.mark.parametrize("cell_type", ["tetra", "wedge"])
def test_non_hexahedral_volume_mesh_is_rejected_naming_the_cell_type(tmp_path, cell_type):
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1]], float)
    cells = [[0, 1, 2, 3]] if cell_type == "tetra" else [[0, 1, 2, 3, 4, 5]]
    path = tmp_path / "mesh.vtu"
    meshio.write(path, meshio.Mesh(pts, [(cell_type, np.array(cells))]))
    with pytest.raises(MeshError, match=rf"only 8-node hexahedra.*1 {cell_type}"):
        read_mesh(path)


def test_abaqus_node_sets_and_element_sets_become_node_sets(tmp_path):
    X, conn = box_mesh([0, 0, 0], [2.0, 1.0, 1.0], [2, 1, 1])
    left = np.flatnonzero(X[:, 0] == 0.0)
    path = tmp_path / "bar.inp"
    meshio.write(
        path,
        meshio.Mesh(
            X,
            [("hexahedron", conn)],
            point_sets={"left": left},
            cell_sets={"second": [np.array([1])]},
        ),
    )
    Xr, connr, sets = read_mesh(path)
    np.testing.assert_allclose(Xr, X, atol=1e-12)
    np.testing.assert_array_equal(sets["left"], left)
    np.testing.assert_array_equal(sets["second"], np.sort(conn[1]))


def test_gmsh_physical_groups_become_node_sets_and_boundary_quads_are_only_tags(tmp_path):
    X, conn = box_mesh([0, 0, 0], [2.0, 1.0, 1.0], [2, 1, 1])
    right = np.flatnonzero(X[:, 0] == 2.0)  # 4 nodes of the x = 2 face
    quad = right[[0, 1, 3, 2]][None, :]
    # an extra geometry point that no hexahedron uses: must be dropped
    Xg = np.vstack([X, [[9.0, 9.0, 9.0]]])
    mesh = meshio.Mesh(
        Xg,
        [("hexahedron", conn), ("quad", quad)],
        cell_data={
            "gmsh:physical": [np.array([1, 1]), np.array([2])],
            "gmsh:geometrical": [np.array([1, 1]), np.array([2])],
        },
        field_data={"body": np.array([1, 3]), "tip": np.array([2, 2])},
    )
    path = tmp_path / "bar.msh"
    mesh.write(path, file_format="gmsh22", binary=False)
    Xr, connr, sets = read_mesh(path)
    assert len(Xr) == len(X) and connr.shape == conn.shape  # quads made no element
    np.testing.assert_array_equal(sets["tip"], right)
    np.testing.assert_array_equal(sets["body"], np.arange(len(X)))


def test_boundary_cells_off_the_hexahedra_are_rejected(tmp_path):
    X, conn = box_mesh([0, 0, 0], [1.0, 1.0, 1.0], [1, 1, 1])
    Xg = np.vstack([X, [[5.0, 0, 0], [6.0, 0, 0]]])
    path = tmp_path / "stray.vtu"
    meshio.write(path, meshio.Mesh(Xg, [("hexahedron", conn), ("line", np.array([[8, 9]]))]))
    with pytest.raises(MeshError, match="boundary tags"):
        read_mesh(path)


def test_unreadable_file_gives_a_mesh_error(tmp_path):
    path = tmp_path / "nothing.vtu"
    path.write_text("not a mesh")
    with pytest.raises(MeshError, match="cannot read"):
        read_mesh(path)


# ----------------------------------------------------------------------------- holes in a box
def test_drop_elements_removes_a_hole_and_only_the_nodes_no_element_uses():
    X, conn = box_mesh([0, 0, 0], [4, 4, 4], [4, 4, 4])
    centroids = X[conn].mean(axis=1)
    hole = np.all((centroids > 1) & (centroids < 3), axis=1)  # the central 2 x 2 x 2 elements
    X2, conn2, new_id = drop_elements(X, conn, ~hole)
    assert conn2.shape == (64 - 8, 8) and conn2.dtype == np.int32
    # of the 27 nodes of the hole only its centre belongs to no remaining element
    assert X2.shape == (125 - 1, 3)
    assert new_id[62] == -1 and np.array_equal(X[62], [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(np.unique(conn2), np.arange(len(X2)))  # no orphan node
    # same elements, same corner positions, same order
    np.testing.assert_array_equal(X2[conn2], X[conn[~hole]])
    assert np.all(corner_jacobians(X2, conn2) > 0)


HOLED = """
materials:
  steel: {{model: elastic, density: 7800, young: 200 GPa, poisson: 0.3}}
parts:
  plate:
    kind: fe
    material: steel
    mesh:
      box: {{min: [0, 0, 0], max: ["4 mm", "4 mm", "2 mm"], cells: [4, 4, 2]}}
      without:
        - box: {{min: ["1 mm", "1 mm", "-1 mm"], max: ["3 mm", "3 mm", "3 mm"]}}
        {more}
initial:
  - velocity: ["1 m/s", 0, 0]
time: {{end: 2 us}}
output: {{fields: null}}
"""


def test_a_box_mesh_with_a_hole_builds_and_translates_rigidly():
    from pathlib import Path

    from arlequin.deck import load_deck_text
    from arlequin.model.builder import build_model
    from arlequin.stepping.solver import run

    model = build_model(load_deck_text(HOLED.format(more=""), Path("."), []))
    zone = model.zones[0]
    # 4 x 4 x 2 elements less the 2 x 2 x 2 through-hole; 5 x 5 x 3 nodes less the 3 interior
    # nodes of the hole's axis line (x = y = 2 mm), which no remaining element uses
    assert zone.physics.conn.shape[0] == 32 - 8 and zone.n == 75 - 3
    np.testing.assert_array_equal(np.unique(zone.physics.conn), np.arange(zone.n))
    # lumped masses sum to the holed plate's mass: rho (16 - 4) x 2 mm^3
    np.testing.assert_allclose(zone.mass.sum(), 7800 * 24e-9, rtol=1e-12)

    class _Last(Observer):
        def due(self, step, t, model, dt):
            return step == model.n_steps

        def sample(self, step, t, model, bal, dt, last=False):
            self.t = t

    obs = _Last()
    run(model, obs)
    # a uniform velocity is a rigid motion: no strain, every node moved by v t
    assert model.n_steps > 5
    np.testing.assert_allclose(zone.u[:, 0], 1.0 * obs.t, rtol=1e-12)
    np.testing.assert_allclose(zone.u[:, 1:], 0.0, atol=1e-18)


def test_a_hole_that_removes_every_element_is_a_deck_error():
    from pathlib import Path

    from arlequin.deck import DeckError, load_deck_text
    from arlequin.model.builder import build_model

    everything = '- sphere: {centre: ["2 mm", "2 mm", "1 mm"], radius: "5 mm"}'
    with pytest.raises(DeckError, match=r"parts\.plate\.mesh\.without.*removes all 32 elements"):
        build_model(load_deck_text(HOLED.format(more=everything), Path("."), []))


def test_without_is_only_for_box_meshes(tmp_path):
    from arlequin.deck import DeckError, load_deck_text

    meshio.write_points_cells(tmp_path / "m.vtu", *box_mesh([0, 0, 0], [1, 1, 1], [1, 1, 1])[:1],
                              [("hexahedron", box_mesh([0, 0, 0], [1, 1, 1], [1, 1, 1])[1])])
    text = HOLED.format(more="").replace(
        'box: {min: [0, 0, 0], max: ["4 mm", "4 mm", "2 mm"], cells: [4, 4, 2]}', "file: m.vtu")
    with pytest.raises(DeckError, match=r"without.*only with box"):
        load_deck_text(text, tmp_path, [])
