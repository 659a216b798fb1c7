"""The cantilever of Table 2 (METHOD.md section 8): beam theory in the linear range, the energy
balance of the 3000 N dead load, and the step-response analysis itself.

Figures and their commands: benchmarks/beam.md.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from arlequin.validation.beam import (
    cantilever_static_tip,
    euler_bernoulli_cantilever_frequency,
    first_period_and_static,
    lobe_maxima,
    timoshenko_cantilever_frequency,
)

GEOM = (36e-3, 5e-3, 5e-3, 30e9)  # L, b, d, E
NU, RHO = 0.22, 2300.0
SHORT = ("output.fields=null",)


def _table(path):
    with open(path) as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {h: data[:, i] for i, h in enumerate(rows[0])}


# ------------------------------------------------------------------------ analysis functions
def test_beam_theory_references_are_those_of_method_md():
    # METHOD.md section 8: 29.9 um (EB) / 30.3 um (Timoshenko), 2251 Hz (EB) / 2219 Hz (Timoshenko)
    assert cantilever_static_tip(3.0, *GEOM, NU, shear=False) == pytest.approx(29.86e-6, rel=1e-3)
    assert cantilever_static_tip(3.0, *GEOM, NU) == pytest.approx(30.28e-6, rel=1e-3)
    assert euler_bernoulli_cantilever_frequency(*GEOM, RHO) == pytest.approx(2250.8, rel=1e-4)
    assert timoshenko_cantilever_frequency(*GEOM, NU, RHO) == pytest.approx(2219.0, rel=1e-4)


def test_step_response_fit_recovers_first_frequency_and_static_value_of_a_two_mode_response():
    # u = s1 (1 - cos w1 t) + s2 (1 - cos w2 t): static s1 + s2, first frequency w1 / 2 pi,
    # sampled at 0.1 us over 1.3 periods (the shape of the FE beam's record)
    f1, f2, s1, s2 = 2200.0, 13500.0, 29.2e-6, 0.9e-6
    t = np.arange(0.0, 600e-6, 1e-7)
    u = s1 * (1 - np.cos(2 * np.pi * f1 * t)) + s2 * (1 - np.cos(2 * np.pi * f2 * t))
    fit = first_period_and_static(t, u)
    assert fit.frequency == pytest.approx(f1, rel=1e-6)
    assert fit.static == pytest.approx(s1 + s2, rel=1e-6)
    assert fit.second_frequency == pytest.approx(f2, rel=1e-5)
    # the one-mode fit is biased by the second mode, but by less than its share
    one = first_period_and_static(t, u, modes=1)
    assert abs(one.static / (s1 + s2) - 1) < s2 / (s1 + s2)


def test_lobe_maxima_take_the_largest_value_of_each_excursion_not_a_ripple():
    # a slow cosine excursion with a fast ripple that makes two local maxima near each peak
    t = np.arange(0.0, 700e-6, 2e-8)
    w = 2 * np.pi / 360e-6
    u = 15e-3 * (1 - np.cos(w * t)) + 0.2e-3 * np.sin(2 * np.pi * t / 30e-6) * (1 - np.cos(w * t)) / 2
    lobes = lobe_maxima(t, u, 2)
    assert len(lobes) == 2
    for lobe, (a, b) in zip(lobes, [(0.0, 360e-6), (360e-6, 700e-6)]):
        k = np.argmax(np.where((t > a) & (t < b), u, -np.inf))
        assert lobe.value == pytest.approx(u[k], rel=1e-6)
        assert lobe.time == pytest.approx(t[k], abs=2e-8)
    # an excursion still open at the end of the record is not a maximum
    assert len(lobe_maxima(t[t < 600e-6], u[t < 600e-6], 2)) == 1


# ------------------------------------------------------------------------ FE beam runs
def test_linear_fe_beam_first_frequency_and_static_deflection_match_timoshenko(run_deck_with, tmp_path):
    # 3 N step: the fit over one period of the first mode (480 us) gives the first bending
    # frequency and the static tip deflection (benchmarks/beam.md: 2235 Hz, 29.88 um with
    # hex8_full 5 x 5 x 72); targets of the issue: 1.5 % and 2 % of Timoshenko
    _, s = run_deck_with("beam_linear_fe.yaml", *SHORT, "time.end=480e-6", out=tmp_path / "lin")
    assert s["finished"]
    p = _table(tmp_path / "lin" / "probes.csv")
    fit = first_period_and_static(p["time"], p["tip"])
    f_t = timoshenko_cantilever_frequency(*GEOM, NU, RHO)
    w_t = cantilever_static_tip(3.0, *GEOM, NU)
    print(f"f1 = {fit.frequency:.1f} Hz ({fit.frequency / f_t - 1:+.2%}), "
          f"static = {fit.static * 1e6:.3f} um ({fit.static / w_t - 1:+.2%})")
    assert abs(fit.frequency / f_t - 1) < 0.015
    assert abs(fit.static / w_t - 1) < 0.02


def test_3000N_fe_beam_balances_energy_with_the_dead_load_work_through_the_first_maximum(run_deck_with, tmp_path):
    # large deflection (F L^2 / EI = 2.5): kinetic + internal - work of the dead load is
    # conserved by central differences to round-off-level drift; the bound is 1 %
    _, s = run_deck_with("beam_fe.yaml", *SHORT, "time.end=230e-6", out=tmp_path / "nl")
    assert s["finished"]
    e = _table(tmp_path / "nl" / "energy.csv")
    w = np.max(np.abs(e["external_work"]))
    balance = np.max(np.abs(e["total"] - e["total"][0])) / w
    print(f"energy balance error / external work = {balance:.2e}")
    assert balance < 1e-2
    assert np.max(e["hourglass"]) == 0.0  # hex8_full has no hourglass modes
    # the first maximum of the tip deflection (benchmarks/beam.md, neo-Hookean: 167.4 us,
    # 30.340 mm) is reached
    p = _table(tmp_path / "nl" / "probes.csv")
    k = int(np.argmax(p["tip"]))
    assert 0 < k < p["tip"].size - 1
    assert p["time"][k] == pytest.approx(167.4e-6, rel=0.02)
    assert p["tip"][k] == pytest.approx(30.34e-3, rel=0.005)


# ------------------------------------------------------------------------ mixed beam (coarse SPH)
#: the mixed deck at 1:2 (SPH spacing 0.5 mm, 10 x 10 particles in the section), the particle
#: lattice shifted by half a spacing as the deck does at 0.25 mm (benchmarks/beam.md)
SPH_1TO2 = ("parts.clamp_sph.spacing=0.5 mm", "parts.clamp_sph.region.box.min=[-0.25 mm, 0, 0]",
            "parts.clamp_sph.region.box.max=[11.75 mm, 5 mm, 5 mm]", "parts.beam_fe.mesh.box.min=[9.75 mm, 0, 0]",
            "couplings.0.overlap.box.min=[9.75 mm, 0, 0]", "couplings.0.overlap.box.max=[11.75 mm, 5 mm, 5 mm]")


def test_3000N_mixed_beam_balances_energy_and_follows_the_fe_beam_to_the_first_maximum(run_deck_with, tmp_path):
    # SPH 1:2 + FE 5 x 5, rigid coupling: the energy balance (dead-load work included) holds as in
    # the FE run, and the first maximum of the tip matches the FE beam's within the aim
    # (0.5 % in amplitude) and the paper's own time difference (+0.9 %); benchmarks/beam.md
    # measured +0.22 % in time and +0.41 % in amplitude at this resolution (neo-Hookean, h1)
    end = "time.end=230e-6"
    run_deck_with("beam_fe.yaml", *SHORT, end, out=tmp_path / "fe")
    _, s = run_deck_with("beam_mixed.yaml", *SHORT, end, *SPH_1TO2, out=tmp_path / "mx")
    assert s["finished"]
    e = _table(tmp_path / "mx" / "energy.csv")
    balance = np.max(np.abs(e["total"] - e["total"][0])) / np.max(np.abs(e["external_work"]))
    print(f"mixed: energy balance error / external work = {balance:.2e}, "
          f"constraint residual {s['max_constraint_residual']:.1e}")
    assert balance < 1e-2
    peaks = []
    for name in ("fe", "mx"):
        p = _table(tmp_path / name / "probes.csv")
        k = int(np.argmax(p["tip"]))
        assert 0 < k < p["tip"].size - 1
        peaks.append((p["time"][k], p["tip"][k]))
    (t_fe, u_fe), (t_mx, u_mx) = peaks
    print(f"first maximum: FE {t_fe * 1e6:.1f} us {u_fe * 1e3:.3f} mm, mixed {t_mx * 1e6:.1f} us {u_mx * 1e3:.3f} mm")
    assert abs(u_mx / u_fe - 1) < 0.005
    assert abs(t_mx / t_fe - 1) < 0.009
