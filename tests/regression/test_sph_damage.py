"""A damaging SPH run (Mazars with the damage delay, METHOD.md section 7): the energy the damage
dissipates is in the balance, and the balance closes at second order in the time step.

An SPH bar 20 x 2 x 2 mm (0.5 mm spacing) pulled apart by the initial velocity
v_x = 10 m/s (x - 10 mm) / 10 mm (strain rate 1000 /s), high-strength concrete of the paper's
impact case (kappa0 and B_c calibrated for the dynamic equivalent strain, tests/unit/test_mazars.py),
tau_c = 8 us: about half of the initial kinetic energy is dissipated by damage within 30 us.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from arlequin.app.runner import run_deck
from arlequin.deck import load_deck_text

DECK = """
materials:
  hsc: {model: mazars, density: 2300, young: 30 GPa, poisson: 0.22, kappa0: 7.05608e-4,
        At: 1.0, Bt: 1.0e4, Ac: 1.2, Bc: 201.42, delay: {a: 1.0, tau_c: 8 us}}
parts:
  bar:
    kind: sph
    material: hsc
    region: {box: {min: [0, 0, 0], max: ["20 mm", "2 mm", "2 mm"]}}
    spacing: 0.5 mm
initial:
  - velocity: ["10*(x*1000 - 10)/10", 0, 0]
time: {end: 30 us}
output:
  fields: {every: 30 us, variables: [damage]}
  energy: {every: 0.5 us}
"""


def _balance(out):
    with open(out / "energy.csv") as fh:
        rows = list(csv.DictReader(fh))
    total = np.array([float(r["total"]) for r in rows])
    damage = np.array([float(r["damage"]) for r in rows])
    return np.abs(total - total[0]).max() / abs(total[0]), damage / abs(total[0])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("damage")
    out = {}
    for safety in (0.9, 0.45):
        deck = load_deck_text(DECK, root, [f"time.safety={safety}"])
        summary = run_deck(deck, root / str(safety), quiet=True)
        assert summary["finished"]
        out[safety] = root / str(safety)
    return out


def test_damage_dissipation_closes_the_energy_balance_of_a_damaging_sph_bar(runs):
    err, damage = _balance(runs[0.9])
    print(f"energy error {err:.2e} of the initial energy; damage dissipated {damage[-1]:.3f} of it")
    # measured: 0.485 of the initial energy dissipated, balance error 8.5e-4 of it
    assert damage[-1] > 0.3
    assert np.all(np.diff(damage) >= 0.0)  # dissipation never goes back
    assert err < 1.5e-3


def test_damage_balance_error_is_second_order_in_the_time_step(runs):
    # measured 8.5e-4 (safety 0.9) and 2.1e-4 (0.45): ratio 4.1
    coarse, _ = _balance(runs[0.9])
    fine, _ = _balance(runs[0.45])
    assert coarse / fine > 3.0


def test_damage_field_stays_within_zero_and_the_critical_damage(runs):
    import h5py

    with h5py.File(runs[0.9] / "fields.h5", "r") as f:
        group = f["frames/bar/damage"]
        written = np.isfinite(f["frames/time"][()])  # pre-allocated frames not written are NaN
        frames = [group[k][()] for k, w in zip(sorted(group), written, strict=True) if w]
    assert len(frames) == 2  # t = 0 and t = 30 us
    assert np.all(frames[0] == 0.0)  # t = 0: undamaged
    d = frames[-1]
    print(f"damage at the end: max {d.max():.3f}, share of particles above 0.5: {np.mean(d > 0.5):.2f}")
    assert d.min() >= 0.0 and d.max() <= 0.99 and d.max() > 0.5
