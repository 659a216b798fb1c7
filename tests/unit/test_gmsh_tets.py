"""Tetrahedral meshes from files (meshio writes them here as Gmsh 2.2 / 4.1 and VTU, the way Gmsh
would: ``gmsh:physical`` cell data and named groups in ``field_data``): physical groups become
node sets that ``where: {set: NAME}`` selects, a physical volume is a part, and bad meshes exit 2."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np
import pytest
from click.testing import CliRunner

from arlequin.cli import main
from arlequin.deck import DeckError, load_deck_text
from arlequin.fe import tet4
from arlequin.fe.mesh import MeshError, box_mesh, read_mesh
from arlequin.model.builder import build_model

L = 0.012  # m, the bar's length: 12 x 2 x 2 cells of 1 mm


def write_bar(path: Path, fmt: str = "gmsh22", flip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A 12 x 2 x 2 mm bar of Kuhn tetrahedra written as Gmsh would: physical volumes "ring"
    (x < 6 mm) and "core", physical surfaces "left" (x = 0) and "right" (x = L) of triangles,
    plus an unused geometry point. Returns X, conn (before ``flip``: element ids whose two
    nodes 1, 2 are swapped)."""
    X, hexes = box_mesh([0, 0, 0], [L, 0.002, 0.002], [12, 2, 2])
    conn = tet4.box_tetrahedra(hexes).astype(np.int64)
    written = conn.copy()
    if flip is not None:
        written[np.ix_(flip, [1, 2])] = written[np.ix_(flip, [2, 1])]
    faces = np.sort(conn[:, tet4.FACES].reshape(-1, 3), axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    boundary = uniq[counts == 1]
    left = boundary[np.all(np.isclose(X[boundary][:, :, 0], 0.0), axis=1)]
    right = boundary[np.all(np.isclose(X[boundary][:, :, 0], L), axis=1)]
    centroid_x = X[conn].mean(axis=1)[:, 0]
    vol_tag = np.where(centroid_x < L / 2, 1, 2)
    points = np.vstack([X, [[1.0, 1.0, 1.0]]])
    mesh = meshio.Mesh(
        points,
        [("triangle", np.vstack([left, right])), ("tetra", written)],
        cell_data={"gmsh:physical": [np.r_[np.full(len(left), 3), np.full(len(right), 4)], vol_tag],
                   "gmsh:geometrical": [np.r_[np.full(len(left), 1), np.full(len(right), 2)], vol_tag]},
        field_data={"ring": np.array([1, 3]), "core": np.array([2, 3]), "left": np.array([3, 2]),
                    "right": np.array([4, 2])},
    )
    mesh.write(path, file_format=fmt, binary=False)
    return X, conn


DECK = """
materials:
  steel: {{model: elastic, density: 7850, young: 200 GPa, poisson: 0.3}}
parts:
  bar:
    kind: fe
    material: steel
    mesh: {{file: {file}{volume}}}
    element: tet4
constraints:
  - {{fix: [x, y, z], where: {{set: {fixed}}}}}
loads:
  - {{force: [0, 0, -100], where: {{set: right}}, parts: [bar]}}
time: {{end: 1 us}}
output:
  probes:
    - {{name: tip, where: {{set: right}}, quantity: displacement, component: z}}
"""


def test_gmsh_physical_groups_become_node_sets_and_a_physical_volume_is_a_part(tmp_path):
    X, conn = write_bar(tmp_path / "bar.msh")
    Xr, connr, sets = read_mesh(tmp_path / "bar.msh", cell="tetra")
    assert Xr.shape == X.shape and connr.shape == conn.shape  # the geometry point is dropped
    np.testing.assert_array_equal(sets["left"], np.flatnonzero(np.isclose(X[:, 0], 0.0)))
    np.testing.assert_array_equal(sets["right"], np.flatnonzero(np.isclose(X[:, 0], L)))
    Xc, connc, setsc = read_mesh(tmp_path / "bar.msh", cell="tetra", volume="core")
    assert connc.shape[0] == conn.shape[0] // 2 and np.all(Xc[:, 0] >= L / 2 - 1e-12)
    assert setsc["right"].size == 9 and setsc.get("left", np.zeros(0)).size == 0  # not in the core
    assert np.all(tet4.signed_volumes(Xc, connc) > 0)


def test_a_deck_part_of_a_physical_volume_runs_with_its_physical_surfaces_as_sets(tmp_path):
    write_bar(tmp_path / "bar.msh")
    deck = tmp_path / "bar.yaml"
    deck.write_text(DECK.format(file="bar.msh", volume=", volume: ring", fixed="left")
                    .replace("where: {set: right}, parts", "where: {plane: {x: 6 mm}}, parts")
                    .replace("{name: tip, where: {set: right}", "{name: tip, where: {plane: {x: 6 mm}}"))
    res = CliRunner().invoke(main, ["run", str(deck), "-q", "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    tip = np.genfromtxt(tmp_path / "out" / "probes.csv", delimiter=",", names=True)["tip"]
    assert tip[-1] < 0.0  # pushed down by the load


def test_a_set_that_does_not_exist_is_exit_2_listing_the_sets_there_are(tmp_path):
    write_bar(tmp_path / "bar.msh")
    deck = tmp_path / "bar.yaml"
    deck.write_text(DECK.format(file="bar.msh", volume="", fixed="lft"))
    res = CliRunner().invoke(main, ["validate", str(deck)])
    assert res.exit_code == 2
    assert "constraints.0.where.set" in res.output and "'lft' does not exist" in res.output
    assert "core, left, right, ring" in res.output


def test_a_physical_volume_that_does_not_exist_is_exit_2_listing_the_groups(tmp_path):
    write_bar(tmp_path / "bar.msh")
    text = DECK.format(file="bar.msh", volume=", volume: left", fixed="left")
    with pytest.raises(DeckError, match=r"parts\.bar\.mesh\.volume.*'left' is not a physical volume.*"
                                        r"core \(volume\), left \(surface\), right \(surface\), ring \(volume\)"):
        build_model(load_deck_text(text, tmp_path, []))


def test_volume_is_only_for_a_mesh_file():
    text = DECK.format(file="x", volume="", fixed="left").replace(
        "mesh: {file: x}", "mesh: {box: {min: [0, 0, 0], max: [1, 1, 1], cells: [1, 1, 1]}, volume: ring}")
    with pytest.raises(DeckError, match=r"volume.*only with file"):
        load_deck_text(text, Path("."), [])


def test_inverted_tetrahedra_are_exit_2_with_their_element_ids(tmp_path):
    write_bar(tmp_path / "bar.msh", flip=np.array([5, 17, 40]))
    text = DECK.format(file="bar.msh", volume="", fixed="left")
    with pytest.raises(DeckError, match=r"3 of 288 tetrahedra are inverted.*\[5, 17, 40\]"):
        build_model(load_deck_text(text, tmp_path, []))


def test_a_mirrored_mesh_is_reoriented(tmp_path):
    X, conn = write_bar(tmp_path / "bar.msh", flip=np.arange(288))
    Xr, connr, _ = read_mesh(tmp_path / "bar.msh", cell="tetra")
    assert np.all(tet4.signed_volumes(Xr, connr) > 0)


def test_degenerate_and_folded_tetrahedra_are_rejected_with_their_ids(tmp_path):
    X, hexes = box_mesh([0, 0, 0], [2.0, 1.0, 1.0], [2, 1, 1])
    conn = tet4.box_tetrahedra(hexes)
    flat = np.vstack([conn, [[0, 1, 2, 3]]])  # nodes 0, 1, 2, 3 of the grid lie on z = 0: no volume
    path = tmp_path / "flat.vtu"
    meshio.write(path, meshio.Mesh(X, [("tetra", flat)]))
    with pytest.raises(MeshError, match=r"1 tetrahedra are degenerate.*\[12\]"):
        read_mesh(path, cell="tetra")
    Xf = X.copy()
    Xf[4, 0] = 2.6  # node (2, 1, 0) pulled past its neighbour plane: positive volumes, overlapping
    folded = tmp_path / "folded.vtu"
    meshio.write(folded, meshio.Mesh(Xf, [("tetra", conn)]))
    with pytest.raises(MeshError, match=r"(overlap a neighbour|inverted)"):
        read_mesh(folded, cell="tetra")


def test_mixed_hexahedra_and_tetrahedra_are_refused_naming_both(tmp_path):
    X, hexes = box_mesh([0, 0, 0], [2.0, 1.0, 1.0], [2, 1, 1])
    path = tmp_path / "mixed.vtu"
    meshio.write(path, meshio.Mesh(X, [("hexahedron", hexes[:1]), ("tetra", tet4.box_tetrahedra(hexes[1:]))]))
    with pytest.raises(MeshError, match=r"found 1 hexahedron \(a zone of mixed hexahedra and tetrahedra"):
        read_mesh(path, cell="tetra")
    with pytest.raises(MeshError, match=r"found 6 tetra.*element: tet4 takes a tetrahedral mesh"):
        read_mesh(path)


def test_particles_against_a_tet4_surface_are_refused_naming_the_contact():
    from tests.unit.test_surface_contact import hammer_deck

    text = hammer_deck().replace("element: hex8_reduced", "element: tet4")
    with pytest.raises(DeckError, match=r"contacts\.0\.parts.*needs a part of hexahedra: hammer has element tet4"):
        build_model(load_deck_text(text, Path("."), []))
