"""The command line: exit codes, messages without tracebacks, check against references."""

from __future__ import annotations

import json
import re

import click
import pytest
import yaml
from click.testing import CliRunner

from arlequin.cli import main
from tests.conftest import DECKS

SHORT = ["--set", "output.fields=null"]


def _invoke(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


BAD_DECKS = [
    ("materials.concrete.density", "-2300", "materials.concrete.density"),
    ("materials.concrete.poisson", "0.5", "materials.concrete.poisson"),
    ("parts.bar.mesh.box.cells", "[0,5,5]", "parts.bar.mesh.box.cells"),
    ("time.end", "'30 GPa'", "time.end"),
    ("parts.bar.material", "steel", "parts.bar.material"),
    ("initial.0.velocity", "['__import__(\"os\")', 0, 0]", "initial.0.velocity"),
    ("parts.bar.element", "hex20", "parts.bar.element"),
    ("output.extrema.0.probe", "nowhere", "output.extrema.0.probe"),
]


@pytest.mark.parametrize("key,value,path", BAD_DECKS, ids=[b[0] for b in BAD_DECKS])
def test_bad_deck_exits_2_naming_the_key_without_traceback(tmp_path, key, value, path):
    out = tmp_path / "out"
    res = _invoke("run", str(DECKS / "bar_fe.yaml"), "-o", str(out), "--set", f"{key}={value}")
    assert res.exit_code == 2
    assert path in res.output
    assert "Traceback" not in res.output
    assert not out.exists()  # no result folder half-written


def test_bad_deck_in_file_reports_line(tmp_path):
    text = (DECKS / "bar_fe.yaml").read_text().replace("density: 2300", "density: -2300")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    line = 1 + text.splitlines().index("    density: -2300")
    res = _invoke("validate", str(bad))
    assert res.exit_code == 2
    assert re.search(rf"materials\.concrete\.density \(line {line}\)", res.output)


def test_empty_selection_is_a_deck_error(tmp_path):
    res = _invoke("validate", str(DECKS / "bar_fe.yaml"), "--set",
                  "constraints=[{fix: [x], where: {plane: {x: 1.0}}}]")
    assert res.exit_code == 2
    assert "constraints.0.where" in res.output


def test_check_passes_on_the_shipped_reference_and_fails_on_a_shifted_one(tmp_path):
    res = _invoke("check", str(DECKS / "bar_fe.yaml"), "-o", str(tmp_path / "a"), *SHORT)
    assert res.exit_code == 0, res.output
    ref = yaml.safe_load((DECKS / "bar_fe.yaml").read_text())["reference"]["extrema"]["centre"]
    shifted = [{**r, "time": f"{1.05 * float(str(r['time']).split()[0])} us"} for r in ref]
    res = _invoke("check", str(DECKS / "bar_fe.yaml"), "-o", str(tmp_path / "b"), *SHORT,
                  "--set", f"reference.extrema.centre={yaml.safe_dump(shifted, default_flow_style=True).strip()}")
    assert res.exit_code == 1
    assert res.output.count("MISS") == 2


def test_validate_prints_sizes_and_stable_step():
    res = _invoke("validate", str(DECKS / "bar_fe.yaml"), "--no-estimate")
    assert res.exit_code == 0, res.output
    assert "elements" in res.output and "dt stable" in res.output and "steps" in res.output


SPH_BAD = [
    ("parts.bar.spacing=-1e-3", "parts.bar.spacing", "must be > 0"),
    ("parts.bar.smoothing=3", "parts.bar.smoothing", "must be in"),
    ("parts.bar.spacing=0.02", "parts.bar.region", "holds no particle"),
    ("parts.bar.region.box.max=[0.036,0.005,0.00025]", "parts.bar", "singular correction matrix"),
]


@pytest.mark.parametrize("override,path,rule", SPH_BAD, ids=["spacing", "smoothing", "empty_region", "too_few_neighbours"])
def test_bad_sph_part_is_a_deck_error_that_names_it(override, path, rule):
    res = _invoke("validate", str(DECKS / "bar_sph.yaml"), "--set", override)
    assert res.exit_code == 2
    assert path in res.output and rule in res.output
    assert "Traceback" not in res.output


def test_overlap_outside_a_part_is_a_deck_error():
    res = _invoke("validate", str(DECKS / "bar_mixed.yaml"), "--set", "parts.bar_sph.spacing=1e-3",
                  "--set", "couplings.0.overlap.box.min=[0.021,0,0]")
    assert res.exit_code == 2
    assert "couplings.0.overlap" in res.output and "must lie inside both parts" in res.output


def test_singular_mls_point_is_a_deck_error_naming_the_point(monkeypatch):
    import numpy as np

    from arlequin.coupling import arlequin as arl
    from arlequin.coupling.mls import MLSError

    def refuse(*args, **kwargs):
        raise MLSError(point_index=7, point=np.array([0.0235, 0.0005, 0.0005]), neighbour_count=2)

    monkeypatch.setattr(arl.Coupling, "build", staticmethod(refuse))
    res = _invoke("validate", str(DECKS / "bar_mixed.yaml"), "--set", "parts.bar_sph.spacing=1e-3")
    assert res.exit_code == 2
    assert "couplings.0" in res.output and "point 7" in res.output and "2 particle neighbour" in res.output


# ----------------------------------------------------------------------------- first-run messages
def _mesh_file(path, cells, points, scale=1.0):
    import meshio

    meshio.write(path, meshio.Mesh(scale * points, cells))
    return path


def test_tetrahedral_mesh_file_is_a_deck_error_at_the_mesh_file_key(tmp_path):
    import numpy as np

    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float) * 1e-3
    mesh = _mesh_file(tmp_path / "tet.vtu", [("tetra", np.array([[0, 1, 2, 3]]))], pts)
    res = CliRunner().invoke(main, ["run", str(DECKS / "bar_fe.yaml"), "-o", str(tmp_path / "out"),
                                    "--set", f"parts.bar.mesh={{file: '{mesh}'}}"])
    assert res.exit_code == 2, res.output
    assert "parts.bar.mesh.file" in res.output and "tetra" in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert not (tmp_path / "out").exists()


def test_mesh_in_millimetres_warns_on_stderr_naming_the_scale(tmp_path):
    """The bar's 36 x 5 x 5 mesh written in mm and read as m: 1 m elements, a stable step
    1000 x too long, one step for the 22 us of the deck."""
    from arlequin.fe.mesh import box_mesh

    X, conn = box_mesh([0, 0, 0], [0.036, 0.005, 0.005], [36, 5, 5])
    mesh = _mesh_file(tmp_path / "bar_mm.vtu", [("hexahedron", conn)], X, scale=1e3)
    args = [str(DECKS / "bar_fe.yaml"), "--set", f"parts.bar.mesh={{file: '{mesh}'}}"]
    res = CliRunner().invoke(main, ["validate", *args, "--no-estimate"])
    assert res.exit_code == 0, res.output
    assert re.search(r"warning: the run has only 1 step\(s\).*parts\.bar\.mesh\.scale = 1\b", res.stderr)
    assert "warning" not in res.stdout
    res = CliRunner().invoke(main, ["run", *args, "-q", "-o", str(tmp_path / "run"), "--set", "output.fields=null"])
    assert res.exit_code in (0, 3), res.output  # one step: whether it passes the balance checks is not the point
    assert res.stderr.startswith("warning: ") and "scale: 0.001" in res.stderr  # before the run
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert any("only 1 step" in w for w in summary["warnings"])
    # with scale: 1e-3 the same file is the shipped bar: no warning
    res = CliRunner().invoke(main, ["validate", *args[:-1], f"parts.bar.mesh={{file: '{mesh}', scale: 1e-3}}",
                                    "--no-estimate"])
    assert res.exit_code == 0 and "warning" not in res.output and "steps        89" in res.stdout


def test_unstable_run_reports_the_steps_it_took_not_the_planned_count(tmp_path):
    res = CliRunner().invoke(main, ["run", str(DECKS / "bar_fe.yaml"), "-q", "-o", str(tmp_path / "r"),
                                    "--set", "time.safety=3.0", *SHORT])
    assert res.exit_code == 3, res.output
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["finished"] is False
    assert 0 < summary["steps_taken"] < summary["steps"]
    assert f"unstable after {summary['steps_taken']} of {summary['steps']} steps" in res.stdout
    assert f"step {summary['steps_taken']}" in summary["error"]  # the diagnosis names the same step


def _commands():
    return sorted(main.commands.items())


@pytest.mark.parametrize("name,cmd", _commands(), ids=[n for n, _ in _commands()])
def test_every_option_has_plain_help_text(name, cmd):
    for p in cmd.params:
        if isinstance(p, click.Option) and p.name != "help":
            assert p.help and p.help.strip(), f"{name} {p.opts} has no help"
    text = CliRunner().invoke(main, [name, "--help"]).output
    for markup in ("``", ":func:", ":class:", ":mod:", ":data:"):
        assert markup not in text, (name, markup)
