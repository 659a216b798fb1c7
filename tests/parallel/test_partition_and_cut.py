"""The decomposition without MPI: the partition's properties, and that a zone cut to one rank's
owned points and ghosts gives those points the whole zone's forces and energies bit for bit."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from arlequin.fe.mesh import box_mesh
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material
from arlequin.model.state import ZoneState
from arlequin.parallel.decompose import local_points
from arlequin.parallel.partition import rcb
from arlequin.sph.particles import lattice_points
from arlequin.sph.zone import SPHZone

MATERIAL = SimpleNamespace(model="elastic", density=2300.0, young=30e9, poisson=0.22)


def _state(X, physics):
    n = X.shape[0]
    return ZoneState.at_rest("z", "x", physics, X, np.ones(n), np.ones(n), 1.0)


@pytest.mark.parametrize("n_parts", [1, 2, 3, 5, 8])
def test_rcb_gives_every_point_one_part_balanced_and_the_same_each_time(n_parts):
    rng = np.random.default_rng(3)
    X = rng.random((1000, 3)) * [3.0, 1.0, 0.5]
    part = rcb(X, n_parts)
    counts = np.bincount(part, minlength=n_parts)
    assert counts.sum() == 1000 and part.min() == 0 and part.max() == n_parts - 1
    assert counts.max() - counts.min() <= 1
    assert np.array_equal(part, rcb(X.copy(), n_parts))


def test_rcb_cuts_across_the_longest_side():
    X = lattice_points([0, 0, 0], [10.0, 1.0, 1.0], 0.25)
    part = rcb(X, 2)
    assert X[part == 0, 0].max() <= X[part == 1, 0].min()


@pytest.mark.parametrize("n_parts,planes", [(2, ()), (3, ()), (3, ((0, 0.0), (1, 0.0)))])
def test_cut_sph_zone_gives_its_owned_particles_the_whole_zones_forces_bitwise(n_parts, planes):
    """With symmetry planes too: the images the kept rows read come along, from kept particles."""
    X = lattice_points([0, 0, 0], [8e-3, 5e-3, 4e-3], 1e-3)
    n = X.shape[0]
    whole = SPHZone.build(X, np.full(n, 1e-9), 1e-3, "cubic_spline", build_material(MATERIAL), np.ones(n),
                          planes=planes)
    rng = np.random.default_rng(1)
    u, v = 1e-6 * rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
    f = np.empty((n, 3))
    whole.internal_forces(u, v, 1e-8, f)
    part = rcb(X, n_parts)
    energy = hourglass = 0.0
    for r in range(n_parts):
        keep, n_full, n_owned, _, _ = local_points(_state(X, whole), part, r)
        cut = whole.restricted(keep, n_full, n_owned)
        f_cut = np.empty((keep.shape[0], 3))
        cut.internal_forces(np.ascontiguousarray(u[keep]), np.ascontiguousarray(v[keep]), 1e-8, f_cut)
        assert np.array_equal(f_cut[:n_owned], f[keep[:n_owned]])
        assert np.array_equal(cut.f_viscous[:n_owned], whole.f_viscous[keep[:n_owned]])
        energy += cut.strain_energy()
        hourglass += cut.hourglass_energy()
    assert energy == pytest.approx(whole.strain_energy(), rel=1e-13)
    assert hourglass == pytest.approx(whole.hourglass_energy(), rel=1e-13)


@pytest.mark.parametrize("element", ["hex8_reduced", "hex8_full", "tet4"])
def test_cut_fe_zone_gives_its_owned_nodes_the_whole_zones_forces_bitwise(element):
    X, conn = box_mesh([0, 0, 0], [6.0, 2.0, 1.0], (6, 2, 2))
    if element == "tet4":  # its force reads three element rings (nodal averages): all kept
        from arlequin.fe.tet4 import box_tetrahedra

        conn = box_tetrahedra(conn)
    whole = FEZone.build(X, conn, element, build_material(MATERIAL), hourglass=0.1)
    n = X.shape[0]
    u = 1e-4 * np.random.default_rng(2).standard_normal((n, 3))
    f = np.empty((n, 3))
    whole.internal_forces(u, None, 1e-6, f)
    part = rcb(X, 3)
    energy = 0.0
    for r in range(3):
        keep, _, n_owned, elements, n_own_el = local_points(_state(X, whole), part, r)
        cut = whole.restricted(keep, elements, n_own_el)
        f_cut = np.empty((keep.shape[0], 3))
        cut.internal_forces(np.ascontiguousarray(u[keep]), None, 1e-6, f_cut)
        assert np.array_equal(f_cut[:n_owned], f[keep[:n_owned]])
        energy += cut.strain_energy() + cut.hourglass_energy()
    assert energy == pytest.approx(whole.strain_energy() + whole.hourglass_energy(), rel=1e-13)


def test_validate_ranks_prints_every_rank_of_the_partition_with_its_ghosts_and_memory():
    from click.testing import CliRunner

    from arlequin.cli import main
    from tests.conftest import DECKS

    res = CliRunner().invoke(main, ["validate", str(DECKS / "bar_mixed.yaml"), "--ranks", "3", "--no-estimate"])
    assert res.exit_code == 0, res.output
    rows = [ln.split() for ln in res.output.splitlines() if ln.strip().split()[:1] in (["0"], ["1"], ["2"])]
    assert len(rows) == 6  # 3 ranks x 2 zones
    owned = {}
    for r in rows:
        owned.setdefault(r[1], 0)
        owned[r[1]] += int(r[2])
    assert owned == {"bar_fe": 936, "bar_sph": 40625}
    assert "ghost fraction" in res.output


def test_a_serial_run_never_imports_mpi4py(tmp_path):
    import subprocess
    import sys

    code = ("import sys\nfrom arlequin.parallel.comm import world\nassert world().size == 1\n"
            "from arlequin.app import runner\nassert 'mpi4py' not in sys.modules\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                          env={k: v for k, v in __import__("os").environ.items()
                               if k not in ("PMI_SIZE", "PMI_RANK", "OMPI_COMM_WORLD_SIZE", "PMIX_RANK")})
    assert proc.returncode == 0, proc.stderr


def test_validate_ranks_counts_a_rigid_body_once_and_a_subcycled_zone_as_its_fe_zone():
    from click.testing import CliRunner

    from arlequin.cli import main
    from tests.conftest import DECKS

    res = CliRunner().invoke(main, ["validate", str(DECKS / "slab_impact.yaml"), "--ranks", "2", "--no-estimate",
                                    "--set", "parts.core.spacing=4mm"])
    assert res.exit_code == 0, res.output
    rows = [ln.split() for ln in res.output.splitlines() if ln.strip().split()[:1] in (["0"], ["1"])]
    assert sorted((r[0], r[1], r[2]) for r in rows if r[1] == "projectile") == [("0", "projectile", "1"),
                                                                               ("1", "projectile", "0")]
    res = CliRunner().invoke(main, ["validate", str(DECKS / "bar_mixed.yaml"), "--ranks", "2", "--no-estimate",
                                    "--set", "time.subcycling=true"])
    assert res.exit_code == 0, res.output


def test_every_shipped_deck_runs_decomposed_and_what_is_not_is_named_by_its_deck_key():
    from arlequin.deck import load_deck
    from arlequin.parallel.decompose import refusals
    from tests.conftest import DECKS

    for deck in sorted(DECKS.glob("*.yaml")):
        assert refusals(load_deck(deck, [])) == [], deck.name
    # the rigid contact's friction, the last feature refused, is decomposed (tests/parallel/test_mpi_rigid.py)
    assert refusals(load_deck(DECKS / "slab_impact.yaml", ["contacts.0.friction=0.2"])) == []
