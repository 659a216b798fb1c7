"""After bonds break, the SPH zone recomputes only the rows whose forces changed
(:meth:`arlequin.sph.zone.SPHZone._forces_rows`); these tests prove it gives the bits of the
full recomputation (``SPHZone._full_refracture``), with and without symmetry planes, on a Mazars
impact with bond breaking and self-contact.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arlequin.app.runner import run_deck
from arlequin.deck import load_deck, load_deck_text
from arlequin.sph import forces
from arlequin.sph.zone import SPHZone
from tests.unit.impact_scene import ogive_into_block

ROOT = Path(__file__).resolve().parents[2]

#: the slab deck's concrete, with a lower strength so that a short run breaks many bonds
MAZARS = ("{model: mazars, density: 2300, young: 30 GPa, poisson: 0.22, tensile_strength: 5 MPa, "
          "At: 1.0, Bt: 2000, Ac: 1.2, Bc: 200, equivalent_strain: dynamic, "
          "delay: {a: 1.0, tau_c: 0.5 us}, critical_damage: 0.99}")


ROWS_PASS = SPHZone._forces_rows


def _run(deck, out: Path, full: bool, monkeypatch) -> tuple[dict, dict, int]:
    """Run ``deck`` into ``out`` with the full (``full``) or the row-wise recomputation; returns
    the result tables' bytes, the SPH zone's final arrays and the number of row-wise passes."""
    monkeypatch.setattr(SPHZone, "_full_refracture", full)
    calls = []
    monkeypatch.setattr(SPHZone, "_forces_rows", lambda self, *a: calls.append(1) or ROWS_PASS(self, *a))
    keep = {}
    summary = run_deck(deck, out, quiet=True, after=lambda p, d, model, s: keep.update(model=model))
    assert summary["finished"]
    files = {f.name: f.read_bytes() for f in sorted(out.iterdir()) if f.suffix == ".csv"}
    zone = next(z for z in keep["model"].zones if isinstance(z.physics, SPHZone))
    sph = zone.physics
    arrays = {"u": zone.u, "v": zone.v, "active": sph.neighbours.active, "state": sph.state,
              "k_hg": sph.k_hg, "k_hg_rev": sph.k_hg_rev, "grad_rev": sph.grad_rev}  # fmt: skip
    # the row-wise hourglass rescale left every pair at the scale of its stencil's particle
    nl, s = sph.neighbours, sph.hg_scale
    assert np.any(s < 1.0)
    np.testing.assert_array_equal(sph.k_hg, s[nl.row] * sph._k_hg0)
    np.testing.assert_array_equal(sph.k_hg_rev, s[sph.source[nl.idx]] * sph._k_hg0_rev)
    return files, {k: a.copy() for k, a in arrays.items()}, len(calls)


def _assert_same_bits(deck_of, tmp_path, monkeypatch):
    a, arr_a, calls = _run(deck_of(tmp_path / "rows"), tmp_path / "rows", False, monkeypatch)
    b, arr_b, none = _run(deck_of(tmp_path / "full"), tmp_path / "full", True, monkeypatch)
    # bonds did break, in many steps (each recomputed row-wise in the first run only)
    assert none == 0 and calls >= 10
    assert np.sum(arr_a["active"] == 0) > 100
    assert set(a) == set(b) and "energy.csv" in a
    for name in a:
        assert a[name] == b[name], name
    for name in arr_a:
        np.testing.assert_array_equal(arr_a[name], arr_b[name], err_msg=name)


def test_row_recomputation_after_bond_breaking_gives_the_bits_of_the_full_one_with_symmetry_planes(
    tmp_path, monkeypatch
):
    """The quarter slab deck (planes x = 0, y = 0: bonds to mirror images break too), coarse,
    short, with a damage delay of 1 us instead of 8 us so that bonds break within 40 us."""

    def deck(_):
        overrides = ["parts.core.spacing=3mm", "time.end=40e-6", "output.fields=null",
                     "materials.hsc.delay.tau_c=1e-6"]  # fmt: skip
        return load_deck(ROOT / "decks" / "slab_impact.yaml", overrides)

    _assert_same_bits(deck, tmp_path, monkeypatch)


def test_row_recomputation_gives_the_bits_of_the_full_one_with_a_strength_surface(tmp_path, monkeypatch):
    """The coarse quarter slab of the first test with the Mazars strength surface: a material
    call at dt = 0 makes no plastic flow, so recomputing only the changed rows is exact."""

    def deck(_):
        overrides = ["parts.core.spacing=3mm", "time.end=40e-6", "output.fields=null",
                     "materials.hsc.delay.tau_c=1e-6",
                     "materials.hsc.strength={compressive_strength: 115 MPa}"]  # fmt: skip
        return load_deck(ROOT / "decks" / "slab_impact.yaml", overrides)

    _assert_same_bits(deck, tmp_path, monkeypatch)


HJC = ("{model: hjc, density: 2300, young: 30 GPa, poisson: 0.22, compressive_strength: 115 MPa, "
       "tensile_strength: 19.3 MPa}")


def test_row_recomputation_gives_the_bits_of_the_full_one_with_hjc_concrete(tmp_path, monkeypatch):
    """The coarse quarter slab with the HJC concrete: its call at dt = 0 does return the changed
    rows onto the surface, and leaves the others as they are, so recomputing only the changed
    rows is exact."""

    def deck(_):
        overrides = ["parts.core.spacing=3mm", "time.end=30e-6", "output.fields=null",
                     f"materials.hsc={HJC}"]  # fmt: skip
        return load_deck(ROOT / "decks" / "slab_impact.yaml", overrides)

    _assert_same_bits(deck, tmp_path, monkeypatch)


def test_row_recomputation_after_bond_breaking_gives_the_bits_of_the_full_one_without_planes(
    tmp_path, monkeypatch
):
    """The ogive into a free SPH block, Mazars with bond breaking and self-contact."""
    text = ogive_into_block(MAZARS).replace(
        "    spacing: 2 mm\n", "    spacing: 2 mm\n    fracture: {criterion: damage}\n"
    ).replace("end: 20 us", "end: 30 us").replace("  - {parts: [projectile, slab]}\n", "  - {parts: [projectile, slab]}\n  - {parts: [slab, slab]}\n")
    assert "fracture" in text and "[slab, slab]" in text

    def deck(base):
        base.mkdir()
        return load_deck_text(text, base)

    _assert_same_bits(deck, tmp_path, monkeypatch)


def test_stable_step_max_speed_kernel_matches_numpy_bit_for_bit():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(1001, 3)) * 100.0
    assert np.sqrt(forces.max_speed_squared(v)) == np.sqrt((v * v).sum(axis=1).max())
    v[17, 1] = np.nan
    assert np.isnan(forces.max_speed_squared(v))
