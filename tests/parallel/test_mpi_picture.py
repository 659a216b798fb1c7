"""The picture of a run on 2 ranks is the serial run's, pixel for pixel (arlequin/app/picture.py).

Rank 0 draws ``result.png`` once every rank's field file is closed; ``arlequin plot`` reads the
rank files ``ranks/r<k>/fields.h5`` that the folder's ``fields.xdmf`` joins, puts the pieces back
in the whole zones' order by their ``global_id`` and draws the cut cells in the order of their
reference centres, so the decomposition leaves no trace in the picture. Skipped without
mpi4py/mpiexec (``pip install ".[mpi]"``)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
MPIEXEC = shutil.which("mpiexec")
try:
    import mpi4py  # noqa: F401
except ImportError:  # pragma: no cover - depends on the install
    MPIEXEC = None

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason='needs mpi4py and mpiexec: pip install ".[mpi]"')
matplotlib = pytest.importorskip("matplotlib")
TIMEOUT = 240


def _arlequin(ranks, *args):
    cmd = [sys.executable, "-m", "arlequin", *map(str, args)]
    if ranks > 1:
        cmd = [MPIEXEC, "-n", str(ranks), *cmd]
    env = dict(os.environ, NUMBA_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=TIMEOUT, cwd=ROOT)


from arlequin.app.picture import Plane, draw  # noqa: E402


def _pixels(png):
    from matplotlib.image import imread

    return imread(png)


def test_the_result_png_of_an_impact_on_two_ranks_is_the_serial_one(tmp_path):
    """The ogive into an elastic SPH block (tests/unit/impact_scene.py), damage written: rank 0
    draws result.png from both ranks' files; it equals the serial run's."""
    from tests.unit.impact_scene import ogive_into_block

    output = ("  fields: {every: 10 us, variables: [displacement, velocity, damage]}\n"
              "  crater: {target: slab, face: {plane: {z: \"20 mm\"}}, projectile: projectile}")
    deck = tmp_path / "impact.yaml"
    deck.write_text(ogive_into_block("{model: elastic, density: 2300, young: 30 GPa, poisson: 0.22}", output))
    for name, n in (("one", 1), ("two", 2)):
        proc = _arlequin(n, "run", deck, "-q", "-o", tmp_path / name)
        assert proc.returncode == 0, proc.stderr
        assert "result.png" not in proc.stderr  # no warning that it was not drawn
    assert (tmp_path / "two" / "ranks" / "r1" / "fields.h5").exists() and not (tmp_path / "two" / "fields.h5").exists()
    np.testing.assert_array_equal(_pixels(tmp_path / "two" / "result.png"), _pixels(tmp_path / "one" / "result.png"))
    for field in ("velocity", "damage"):  # particles coloured by a node field, through the shot line
        for name in ("one", "two"):  # `arlequin plot`'s function, in this process
            draw(tmp_path / name, tmp_path / f"{name}_{field}.png", field_name=field, time=10e-6)
        np.testing.assert_array_equal(_pixels(tmp_path / f"two_{field}.png"), _pixels(tmp_path / f"one_{field}.png"))


def test_a_mixed_bar_on_two_ranks_plots_the_serial_picture_of_every_field(tmp_path):
    """bar_mixed shortened, fields on: FE cut cells (a cell field and a node field, the FE nodes
    on the cut written by both ranks) and the SPH layer, in a section along the bar."""
    from tests.regression.shortened import SHORTENED

    sets = [x for s in SHORTENED["bar_mixed"] for x in ("--set", s)]
    for name, n in (("one", 1), ("two", 2)):
        proc = _arlequin(n, "run", ROOT / "decks" / "bar_mixed.yaml", "-q", "-o", tmp_path / name, *sets)
        assert proc.returncode == 0, proc.stderr
        assert not (tmp_path / name / "result.png").exists()  # not an impact deck
    assert (tmp_path / "two" / "ranks" / "r1" / "fields.h5").exists() and not (tmp_path / "two" / "fields.h5").exists()
    for field in ("stress", "velocity"):
        for name in ("one", "two"):
            draw(tmp_path / name, tmp_path / f"{name}_{field}.png", field_name=field, plane=Plane(2, 2.4e-3))
        np.testing.assert_array_equal(_pixels(tmp_path / f"two_{field}.png"), _pixels(tmp_path / f"one_{field}.png"))
