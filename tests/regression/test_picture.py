"""A picture without ParaView (``arlequin plot``, ``output.picture``), read back from the PNG: its
size, the colours of known fields at known points, the run's ``result.png`` of an impact deck
and its absence with ``picture: false``, and the command's refusals (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from arlequin.cli import main

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.image import imread  # noqa: E402
from PIL import Image  # noqa: E402 - matplotlib's own dependency

#: a 10 x 2 x 2 mm steel block with the initial velocity v_x = 100 x (m/s, x in m): at t = 0 the
#: velocity is that linear field exactly (no displacement yet, so no force: a = 0)
LINEAR = """title: A block with a linear initial velocity
materials:
  steel: {model: elastic, density: 7800, young: 200 GPa, poisson: 0.3}
parts:
  block:
    kind: fe
    material: steel
    mesh: {box: {min: [0, 0, 0], max: ["10 mm", "2 mm", "2 mm"], cells: [10, 2, 2]}}
initial:
  - velocity: ["100*x", 0, 0]
time: {end: 0.3 us}
output:
  fields: {every: 0.1 us, variables: [velocity, damage, displacement]}
"""


def _cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def linear_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("linear")
    (root / "linear.yaml").write_text(LINEAR)
    res = _cli("run", root / "linear.yaml", "-q", "-o", root / "run")
    assert res.exit_code == 0, res.output
    return root / "run"


def _pixel_map(png):
    """(image (h, w, 4) floats, a function (u mm, v mm) -> (row, column)) from the PNG's
    ``arlequin`` text chunk (the section axes' box in pixels and its limits in mm)."""
    meta = json.loads(Image.open(png).text["arlequin"])
    left, top, right, bottom = meta["axes"]
    (x0, x1), (y0, y1) = meta["xlim"], meta["ylim"]

    def at(u, v):
        return (int(round(top + (y1 - v) / (y1 - y0) * (bottom - top))),
                int(round(left + (u - x0) / (x1 - x0) * (right - left))))

    return imread(png), at, meta


def test_a_linear_node_field_has_the_colour_map_colour_of_its_value_at_every_cell_centre(linear_run, tmp_path):
    png = tmp_path / "v.png"
    res = _cli("plot", linear_run, "--field", "velocity.x", "--time", "0", "--slice", "y=0.5mm",
               "--range", "0,1", "--size", "800x400", "-o", png)
    assert res.exit_code == 0, res.output
    assert "frame 1 of 3 at t = 0 us (the nearest to 0 us)" in res.output  # 2 steps of 0.15 us
    image, at, meta = _pixel_map(png)
    assert image.shape == (400, 800, 4)
    assert meta["field"] == "velocity x (m/s)" and meta["slice"] == {"axis": "y", "position": 0.0005}
    cmap = matplotlib.colormaps["viridis"]
    pixel = (meta["xlim"][1] - meta["xlim"][0]) / (meta["axes"][2] - meta["axes"][0])  # mm
    for x_mm in np.arange(0.5, 10.0, 1.0):
        for z_mm in (0.5, 1.5):
            rgb = image[at(x_mm, z_mm)][:3]
            # v = 100 x: x = 1 mm -> 0.1 m/s. The colour of a value within one pixel of the point (a
            # colour-map entry is 1.8 pixels wide here), to 1.5/255 (8-bit colours, antialiasing)
            near = np.array(cmap(0.1 * (x_mm + pixel * np.linspace(-1.0, 1.0, 21))))[:, :3]
            assert np.abs(near - rgb).max(axis=1).min() <= 1.5 / 255, (x_mm, z_mm, rgb, cmap(0.1 * x_mm))


def test_a_uniform_cell_field_is_the_first_colour_of_the_map_and_the_default_size(linear_run, tmp_path):
    png = tmp_path / "d.png"
    res = _cli("plot", linear_run, "--field", "damage", "-o", png)  # elastic: D = 0 everywhere
    assert res.exit_code == 0, res.output
    image, at, meta = _pixel_map(png)
    assert image.shape == (800, 1200, 4) and meta["range"] == [0.0, 1.0]
    assert meta["slice"]["axis"] == "y"  # the mid-plane across the thinnest extent (y before z)
    first = np.array(matplotlib.colormaps["viridis"](0.0)[:3])
    for x_mm in np.arange(0.5, 10.0, 1.0):
        np.testing.assert_allclose(image[at(x_mm, 0.5)][:3], first, atol=1.5 / 255)
    assert np.allclose(image[at(5.0, 3.0)][:3], 1.0)  # above the block: the white background


@pytest.mark.parametrize("args,message", [
    (["--slice", "w=1"], "--slice 'w=1': write x=VALUE"),
    (["--slice", "y=blue"], "not a length"),
    (["--slice", "y=3 mm"], "the plane crosses no part"),
    (["--time", "1 s"], "is outside the run: its 3 frames span 0 s to"),
    (["--time", "-1e-7"], "is outside the run"),
    (["--field", "temperature"], "the run wrote no 'temperature' field (it wrote damage, displacement, velocity)"),
    (["--field", "damage.x"], "damage has no components"),
    (["--range", "1,0"], "write MIN,MAX with MIN < MAX"),
    (["--size", "10x10"], "each 16 to 10000"),
])
def test_a_request_the_files_cannot_answer_exits_2_with_a_message(linear_run, tmp_path, args, message):
    res = _cli("plot", linear_run, *args, "-o", tmp_path / "x.png")
    assert res.exit_code == 2, res.output
    assert message in res.output and not (tmp_path / "x.png").exists()


def test_a_run_without_fields_has_no_picture_to_draw_exit_2(tmp_path):
    (tmp_path / "linear.yaml").write_text(LINEAR)
    assert _cli("run", tmp_path / "linear.yaml", "-q", "-o", tmp_path / "run", "--set", "output.fields=null").exit_code == 0
    res = _cli("plot", tmp_path / "run", "-o", tmp_path / "x.png")
    assert res.exit_code == 2 and "holds no field frames" in res.output


# ----------------------------------------------------------------------------- the impact's result.png
def _impact_deck(tmp_path, picture=None):
    from tests.unit.impact_scene import ogive_into_block

    output = ("  fields: {every: 10 us, variables: [displacement, damage]}\n"
              "  crater: {target: slab, face: {plane: {z: \"20 mm\"}}, projectile: projectile}"
              + ("" if picture is None else f"\n  picture: {picture}"))
    deck = tmp_path / "impact.yaml"
    deck.write_text(ogive_into_block("{model: elastic, density: 2300, young: 30 GPa, poisson: 0.22}", output))
    return deck


@pytest.fixture(scope="module")
def impact_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("impact")
    res = _cli("run", _impact_deck(root), "-q", "-o", root / "run")
    assert res.exit_code == 0, res.output
    return root / "run"


def test_an_impact_run_ends_with_result_png_through_the_shot_line_with_the_body_and_the_crater(impact_run):
    png = impact_run / "result.png"
    image, at, meta = _pixel_map(png)
    assert image.shape == (800, 1200, 4)
    assert meta["field"] == "damage (-)" and meta["slice"] == {"axis": "y", "position": 0.0}
    assert meta["frame"] == 2 and meta["time"] == pytest.approx(20e-6, rel=0.05)  # the last frame
    summary = json.loads((impact_run / "summary.json").read_text())
    text = Image.open(png).text  # as every result file: the deck, the settings, the version
    assert text["arlequin-deck"] == summary["deck_text"] and text["Software"] == f"arlequin {summary['version']}"
    assert json.loads(text["arlequin-settings"]) == summary["settings"]
    tip = 1e3 * (0.0205 + summary["rigid"]["projectile"]["tip_displacement"][2])  # mm, at the end
    # the ogive's outline: black at the nose tip, at the end of the run
    row, col = at(0.0, tip)
    assert image[row - 1:row + 2, col - 1:col + 2, :3].min() < 0.25
    # an elastic block: D = 0, the first colour of the map at a particle of the layer y = 1 mm
    first = np.array(matplotlib.colormaps["viridis"](0.0)[:3])
    np.testing.assert_allclose(image[at(11.0, 3.0)][:3], first, atol=1.5 / 255)


def test_picture_false_writes_none_and_an_earlier_one_is_removed(impact_run, tmp_path):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(impact_run, out)
    deck = _impact_deck(tmp_path, picture="false")
    res = _cli("run", deck, "-q", "-o", out, "--force")
    assert res.exit_code == 0, res.output
    assert (out / "crater.csv").exists() and not (out / "result.png").exists()


def test_a_picture_that_cannot_be_drawn_is_a_warning_and_the_run_still_succeeds(tmp_path, monkeypatch):
    import arlequin.app.picture as picture

    def broken(*args, **kwargs):
        raise RuntimeError("no ink")

    monkeypatch.setattr(picture, "draw", broken)
    res = CliRunner().invoke(main, ["run", str(_impact_deck(tmp_path)), "-q", "-o", str(tmp_path / "run"),
                                    "--set", "time.end=2us", "--set", "output.fields.every=1us"],
                                   catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert "warning: result.png was not drawn: RuntimeError: no ink" in res.output
    assert (tmp_path / "run" / "crater.csv").exists() and not (tmp_path / "run" / "result.png").exists()


def test_a_deck_that_asks_for_a_picture_without_fields_is_refused(tmp_path):
    res = _cli("validate", _impact_deck(tmp_path, picture="true"), "--no-estimate", "--set", "output.fields=null")
    assert res.exit_code == 2
    assert "output.picture" in res.output and "needs field frames" in res.output


def test_without_a_displacement_field_the_body_is_placed_by_its_probe_and_the_summary(tmp_path):
    """Fields of damage only: the particles in the reference configuration (said so), the body's
    z from its displacement probe at the frame's time, x and y from summary.json's final tip
    displacement at the last frame and in free flight (v_x = v_y = 0) before it."""
    from tests.unit.impact_scene import ogive_into_block

    output = ("  fields: {every: 10 us, variables: [damage]}\n  probes:\n"
              "    - {name: tip_dz, point: [0, 0, \"20.5 mm\"], part: projectile, quantity: displacement, component: z}\n"
              "  crater: {target: slab, face: {plane: {z: \"20 mm\"}}, projectile: projectile}")
    deck = tmp_path / "impact.yaml"
    deck.write_text(ogive_into_block("{model: elastic, density: 2300, young: 30 GPa, poisson: 0.22}", output))
    assert _cli("run", deck, "-q", "-o", tmp_path / "run").exit_code == 0
    res = _cli("plot", tmp_path / "run", "-o", tmp_path / "end.png")
    assert res.exit_code == 0, res.output
    assert "drawn in the reference one (no displacement field written)" in res.output
    assert ("projectile: placed by z from probes.csv tip_dz; xy from summary.json's final tip displacement"
            in res.output)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    image, at, _ = _pixel_map(tmp_path / "end.png")
    row, col = at(0.0, 1e3 * (0.0205 + summary["rigid"]["projectile"]["tip_displacement"][2]))
    assert image[row - 1:row + 2, col - 1:col + 2, :3].min() < 0.25  # the nose tip's outline
    res = _cli("plot", tmp_path / "run", "--time", "10us", "-o", tmp_path / "mid.png")
    assert res.exit_code == 0 and "xy in free flight at the initial velocity" in res.output, res.output
