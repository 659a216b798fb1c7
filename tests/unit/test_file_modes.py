"""Result files get the mode of the user's umask (0666 less the umask), like any file a program
creates: the atomic writes (arlequin/results/summary.py) included, whose temporary file used to
keep mkstemp's 0600 through the rename."""

from __future__ import annotations

import os
import stat

import pytest
from click.testing import CliRunner

from arlequin.app.sweep import write_table
from arlequin.cli import main
from arlequin.results.summary import TMP_PREFIX, atomic_write_text, write_summary
from tests.unit.impact_scene import ogive_into_block

posix_only = pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")

# the ogive into the SPH block, 5 us, with every result file: fields (and the per-part XDMFs),
# probes, extrema, energy, crater, summary
IMPACT = ogive_into_block(
    "{model: elastic, density: 2300, young: 30 GPa, poisson: 0.22}",
    "  fields: {every: 2.5 us, variables: [displacement, stress]}\n"
    "  probes:\n"
    "    - {name: tip, point: [0, 0, '20.5 mm'], part: projectile, quantity: velocity, component: z}\n"
    "  extrema:\n"
    "    - {probe: tip, count: 1}\n"
    '  crater: {target: slab, face: {plane: {z: "20 mm"}}, projectile: projectile}',
).replace("end: 20 us", "end: 5 us")


class _umask:
    def __init__(self, mask: int):
        self.mask = mask

    def __enter__(self):
        self.old = os.umask(self.mask)

    def __exit__(self, *exc):
        os.umask(self.old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@posix_only
@pytest.mark.parametrize("mask", [0o022, 0o027])
def test_every_file_of_a_run_has_the_mode_of_the_umask(tmp_path, mask):
    deck = tmp_path / "impact.yaml"
    deck.write_text(IMPACT)
    out = tmp_path / "run"
    with _umask(mask):
        res = CliRunner().invoke(main, ["run", str(deck), "-o", str(out), "-q"], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in out.iterdir())
    for required in ("summary.json", "extrema.csv", "crater.csv", "probes.csv", "energy.csv",
                     "fields.h5", "fields.xdmf", "fields.projectile.xdmf", "fields.slab.xdmf", "result.png"):
        assert required in names
    assert not [n for n in names if n.startswith(TMP_PREFIX)]
    assert {n: _mode(out / n) for n in names} == {n: 0o666 & ~mask for n in names}


@posix_only
@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_atomic_writes_and_sweep_csv_take_the_umask_also_when_replacing_a_file(tmp_path, mask):
    with _umask(mask):
        atomic_write_text(tmp_path / "a.txt", "one")
        write_summary(tmp_path / "summary.json", {"x": 1.0})
        write_table([{"status": "ok", "dt": 1e-8}], ["dt"], tmp_path / "sweep.csv")
    (tmp_path / "b.txt").write_text("old")
    os.chmod(tmp_path / "b.txt", 0o600)
    with _umask(mask):
        atomic_write_text(tmp_path / "b.txt", "new")  # a new file: the umask's mode, not the old
    assert (tmp_path / "b.txt").read_text() == "new"
    for name in ("a.txt", "summary.json", "sweep.csv", "b.txt"):
        assert _mode(tmp_path / name) == 0o666 & ~mask, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt", "summary.json", "sweep.csv"]
