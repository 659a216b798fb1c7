"""What ParaView and meshio read from fields.xdmf: every part, every frame, the tensors labelled
right, the projectile's surface.

ParaView's "XDMF Reader" (and pyvista) is VTK's ``vtkXdmfReader``, read here directly (the ``vtk``
package, extra ``paraview``; the VTK tests skip without it). Two runs: a shortened
decks/bar_mixed.yaml (an FE and an SPH part, 3 frames) and the ogive into the SPH block of
tests/unit/impact_scene.py (a rigid surface and an SPH part, 3 frames). Every value VTK returns
is compared bit for bit with the HDF5 arrays (h5py).
"""

from __future__ import annotations

import importlib.util
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from arlequin.cli import main
from arlequin.results.fields import Block, FieldWriter, read_fields
from tests.unit.impact_scene import ogive_into_block

ROOT = Path(__file__).resolve().parents[2]
VTK_CELL = {"hexahedron": 12, "tetra": 10, "triangle": 5, "points": 2}  # VTK_HEXAHEDRON, _TETRA, ...
MESHIO_CELL = {"hexahedron": "hexahedron", "tetra": "tetra", "triangle": "triangle", "points": "vertex"}
# skip before the runs of the fixtures are made (pytest.importorskip in _vtk_frames as well)
needs_vtk = pytest.mark.skipif(importlib.util.find_spec("vtk") is None, reason="vtk not installed")

IMPACT = ogive_into_block(
    "{model: elastic, density: 2300, young: 30 GPa, poisson: 0.22}",
    "  fields: {every: 5 us, variables: [displacement, velocity, stress, damage]}",
)


def _run(args):
    res = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    assert res.exit_code == 0, res.output


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    out = tmp_path_factory.mktemp("mixed")
    # 2 us: frames at 0, 1 and 2 us (fields every 1 us); 36 steps
    _run(["run", ROOT / "decks" / "bar_mixed.yaml", "-o", out, "-q", "--set", "time.end=2e-6"])
    return out


@pytest.fixture(scope="module")
def tet(tmp_path_factory):
    """decks/bar_mixed.yaml with a tet4 FE part (coupled on its tetrahedra), 2 us, 3 frames."""
    out = tmp_path_factory.mktemp("tet")
    _run(["run", ROOT / "decks" / "bar_mixed.yaml", "-o", out, "-q", "--set", "time.end=2e-6",
          "--set", "parts.bar_fe.element=tet4", "--set", "parts.bar_sph.spacing=0.5mm"])
    return out


@pytest.fixture(scope="module")
def impact(tmp_path_factory):
    out = tmp_path_factory.mktemp("impact")
    deck = out / "impact.yaml"
    # frames at 0, 5 and 10 us; the body translates only (the surface test below reads a translation)
    deck.write_text(IMPACT.replace("end: 20 us", "end: 10 us").replace("    axis: [0, 0, -1]\n",
                                                                     "    axis: [0, 0, -1]\n    rotation: fixed\n"))
    _run(["run", deck, "-o", out / "run", "-q"])
    return out / "run"


def _h5(out: Path):
    """(the fields read back with h5py, the block names in the XDMF's order: the deck's)."""
    series = read_fields(out)
    with h5py.File(out / "fields.h5", "r") as f:
        assert sorted(f["mesh"]) == sorted(series.blocks)
    root = ET.parse(out / "fields.xdmf").getroot()
    order = [g.get("Name") for g in root.find("Domain").findall("Grid")]
    assert sorted(order) == sorted(series.blocks)
    return series, order


def _vtk_frames(xdmf: Path):
    vtk = pytest.importorskip("vtk")
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXdmfReader()
    reader.SetFileName(str(xdmf))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    frames = []
    for t in times:
        reader.UpdateTimeStep(t)
        mb = reader.GetOutputDataObject(0)
        blocks = {}
        for i in range(mb.GetNumberOfBlocks()):
            ug = mb.GetBlock(i)
            name = mb.GetMetaData(i).Get(vtk.vtkCompositeDataSet.NAME())
            cells = ug.GetCells()
            offsets = vtk_to_numpy(cells.GetOffsetsArray())
            arrays = {}
            for center, data in (("node", ug.GetPointData()), ("cell", ug.GetCellData())):
                for j in range(data.GetNumberOfArrays()):
                    a = data.GetArray(j)
                    arrays[a.GetName()] = (center, vtk_to_numpy(a).copy())
            blocks[name] = {
                "points": vtk_to_numpy(ug.GetPoints().GetData()).copy(),
                "types": {ug.GetCellType(c) for c in range(ug.GetNumberOfCells())},
                "n_cells": ug.GetNumberOfCells(),
                "conn": vtk_to_numpy(cells.GetConnectivityArray()).copy(),
                "sizes": np.diff(offsets),
                "arrays": arrays,
            }
        frames.append(blocks)
    return list(times), frames


def _check_vtk_reads_every_part_and_frame(out: Path):
    series, order = _h5(out)
    times, frames = _vtk_frames(out / "fields.xdmf")
    assert times == series.times.tolist() and len(times) == 3  # bit for bit
    for blocks in frames:
        assert list(blocks) == order  # every part, in the file's order
    for k, blocks in enumerate(frames):
        for name, got in blocks.items():
            bs = series.blocks[name]
            assert np.array_equal(got["points"], bs.points)  # the reference configuration
            assert got["types"] == {VTK_CELL[bs.kind]}
            if bs.kind == "points":
                assert got["n_cells"] == len(bs.points) and np.array_equal(got["conn"], np.arange(len(bs.points)))
            else:
                assert np.array_equal(got["conn"], bs.connectivity.ravel())
            assert set(got["arrays"]) == set(bs.variables)
            for var, frames_h5 in bs.variables.items():
                center, values = got["arrays"][var]
                assert center == bs.centers[var], (name, var)
                assert np.array_equal(values, frames_h5[k]), (k, name, var)
    return series


def _check_stress_is_a_symmetric_tensor_of_nine(series):
    for bs in series.blocks.values():
        s = bs.variables["stress"]
        assert s.shape[2] == 9
        full = s.reshape(*s.shape[:2], 3, 3)
        assert np.array_equal(full, np.swapaxes(full, 2, 3))


@needs_vtk
def test_vtk_xdmf_reader_reads_both_parts_of_a_mixed_bar_every_frame_bit_for_bit(mixed):
    series = _check_vtk_reads_every_part_and_frame(mixed)
    assert {b.kind for b in series.blocks.values()} == {"hexahedron", "points"}
    _check_stress_is_a_symmetric_tensor_of_nine(series)
    # nu = 0 and a wave along x: component 0 (xx) carries it; the others come only from the
    # coupling's and the particles' lateral forces (measured: 1 % of xx in the FE part, 9 % in
    # the SPH part at 2 us), so xx must exceed each by 5x in both
    for name in ("bar_fe", "bar_sph"):
        peak = np.max(np.abs(series.blocks[name].variables["stress"][-1]), axis=0)
        assert peak[0] > 1e6  # Pa; rho c v = 8.3 MPa for the 1 m/s pulse
        assert np.all(peak[1:] < peak[0] / 5), name


@needs_vtk
def test_vtk_xdmf_reader_reads_a_tetrahedral_part_every_frame_bit_for_bit(tet):
    series = _check_vtk_reads_every_part_and_frame(tet)
    assert series.blocks["bar_fe"].kind == "tetra"
    _check_stress_is_a_symmetric_tensor_of_nine(series)
    peak = np.max(np.abs(series.blocks["bar_fe"].variables["stress"][-1]), axis=0)
    assert peak[0] > 1e6  # Pa: the pulse's xx stress (rho c v = 8.3 MPa at 1 m/s) on the tets


@needs_vtk
def test_vtk_xdmf_reader_reads_the_projectile_surface_entering_the_block(impact):
    series = _check_vtk_reads_every_part_and_frame(impact)
    _check_stress_is_a_symmetric_tensor_of_nine(series)
    body, slab = series.blocks["projectile"], series.blocks["slab"]
    assert body.kind == "triangle" and slab.kind == "points"
    # a rigid translation: every vertex shows the body's displacement, which summary.json reports
    u = body.variables["displacement"]
    assert np.array_equal(u, np.repeat(u[:, :1], u.shape[1], axis=1))
    summary = json.loads((impact / "summary.json").read_text())
    assert u[-1, 0].tolist() == summary["rigid"]["projectile"]["tip_displacement"]
    # the warped surface at t = 0 stands off the face (z = 20 mm), at 10 us its nose is inside
    z_face = 20e-3
    assert np.min(body.points[:, 2] + u[0, :, 2]) == pytest.approx(20.5e-3, abs=1e-12)
    assert np.min(body.points[:, 2] + u[-1, :, 2]) < z_face - 5e-3  # 664 m/s x 10 us = 6.6 mm
    assert not body.variables["stress"].any()
    assert np.max(np.abs(slab.variables["stress"][-1])) > 1e8  # the struck block is loaded


@needs_vtk
def test_vtk_xdmf_reader_labels_symmetric_tensor_components_right(tmp_path):
    # xx yy zz xy yz xz = 1..6 at every point: VTK's row-major 3x3 must be
    # [[xx xy xz] [yx yy yz] [zx zy zz]] = [[1 4 6] [4 2 5] [6 5 3]]
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                    [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], dtype=np.float64)
    blocks = [Block("fe", "hexahedron", pts, np.arange(8).reshape(1, 8), {"stress": ("cell", 6)}),
              Block("sph", "points", pts + 2.0, None, {"stress": ("node", 6)})]
    sym = np.arange(1.0, 7.0)
    with FieldWriter(tmp_path, blocks, {}, fsync=False) as w:
        w.write_frame(0.0, {"fe": {"stress": sym[None]}, "sph": {"stress": np.tile(sym, (8, 1))}})
    _, (frame,) = _vtk_frames(tmp_path / "fields.xdmf")
    expect = [1, 4, 6, 4, 2, 5, 6, 5, 3]
    assert frame["fe"]["arrays"]["stress"][1].tolist() == [expect]
    assert frame["sph"]["arrays"]["stress"][1].tolist() == [expect] * 8


@pytest.mark.parametrize("run", ["mixed", "impact", "tet"])
def test_meshio_reads_every_part_from_its_own_xdmf_every_frame_bit_for_bit(run, request):
    meshio = pytest.importorskip("meshio")
    out = request.getfixturevalue(run)
    series, order = _h5(out)
    assert sorted(p.name for p in out.glob("*.xdmf")) == sorted(
        ["fields.xdmf", *(f"fields.{name}.xdmf" for name in order)])
    for name in order:
        bs = series.blocks[name]
        with meshio.xdmf.TimeSeriesReader(out / f"fields.{name}.xdmf") as reader:
            points, cells = reader.read_points_cells()
            assert np.array_equal(points, bs.points)
            assert [c.type for c in cells] == [MESHIO_CELL[bs.kind]]
            assert np.array_equal(cells[0].data, bs.connectivity)
            assert reader.num_steps == len(series.times)
            for k in range(reader.num_steps):
                t, point_data, cell_data = reader.read_data(k)
                assert t == series.times[k]
                assert set(point_data) | set(cell_data) == set(bs.variables)
                for var, frames_h5 in bs.variables.items():
                    got = point_data[var] if bs.centers[var] == "node" else cell_data[var][0]
                    assert np.array_equal(got, frames_h5[k]), (name, var, k)
