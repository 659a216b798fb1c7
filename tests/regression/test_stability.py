"""Stability at the extremes: the time-step safety factor, the Arlequin weights, the SPH/FE size
ratio, a very coarse mesh and a long run (the map of these cases is benchmarks/stability.md).

The bar has nu = 0 and a mesh of cubes, so the FE stable step estimate L_e / c_d is the exact
critical step 2 / omega_max (arlequin/fe/zone.py): safety 1.0 is stable, anything above grows.
"""

from __future__ import annotations

import json
import math
import re

import h5py
import numpy as np
import pytest

from tests.conftest import DECKS

NO_FIELDS = "output.fields=null"
MIXED_1TO1 = ("parts.bar_sph.spacing=1e-3",)


@pytest.fixture(autouse=True)
def _no_cost_estimate(monkeypatch, tmp_path):
    """These runs do not measure the machine's cost calibration (arlequin.app.calibration)."""
    from arlequin.app import calibration
    monkeypatch.setenv(calibration.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setenv(calibration.NO_COST_ENV, "1")


def _table(path):
    return np.atleast_1d(np.genfromtxt(path, delimiter=",", names=True))


def _no_nan_anywhere(out):
    """No NaN or infinity in any CSV, the summary or a completed field frame."""
    for name in ("probes.csv", "energy.csv", "extrema.csv"):
        text = (out / name).read_text()
        assert not re.search(r"\b(nan|inf)\b", text, flags=re.IGNORECASE), name

    def refuse(const):
        raise AssertionError(f"summary.json holds {const}")

    json.loads((out / "summary.json").read_text(), parse_constant=refuse)
    if (out / "fields.h5").exists():
        with h5py.File(out / "fields.h5", "r") as f:
            done = np.isfinite(f["frames/time"][()])
            for block in f["frames"]:
                if block == "time":
                    continue
                for var in f["frames"][block]:
                    for k, ds in f["frames"][block][var].items():
                        if int(k) < done.size and done[int(k)]:
                            assert np.all(np.isfinite(ds[()])), f"{block}/{var}/{k}"


def _stopped_before_anything_unphysical(out):
    """A mode past the stable limit flips sign every step, so the leapfrog kinetic measure
    1/2 v^{n-1/2}.m v^{n+1/2} goes negative while K + U stays an invariant of the linear
    recurrence: the run must stop there, before a probe or an energy row leaves physics."""
    p = _table(out / "probes.csv")
    e = _table(out / "energy.csv")
    e0 = e["total"][0]
    assert np.max(np.abs(p["centre"])) < 1.05  # the exact centre velocity peaks at 1.0 m/s
    assert np.max(np.abs(e["total"] - e0)) < 0.10 * e0  # the solver's own 10 % bound
    assert e["kinetic"].min() > -1e-3 * e0  # no negative leapfrog kinetic energy was written


def _energy_error_over_peak(out):
    e = _table(out / "energy.csv")
    return float(np.max(np.abs(e["total"] - e["total"][0])) / e["kinetic"].max())


# ----------------------------------------------------------------------------- FE only
@pytest.mark.parametrize("safety", [0.5, 0.75, 0.9, 1.0])
def test_fe_bar_is_stable_and_accurate_for_safety_up_to_the_exact_critical_step(run_deck_with, tmp_path, safety):
    d, s = run_deck_with("bar_fe.yaml", NO_FIELDS, f"time.safety={safety}", out=tmp_path / "r")
    assert s["finished"], s["error"]
    # central differences conserve the leapfrog energy to round-off in a linear-elastic run;
    # SVK at 1e-4 strain adds ~1e-10
    assert _energy_error_over_peak(tmp_path / "r") < 1e-8
    from arlequin.analysis.reference import compare_reference

    rows = compare_reference(d, s["extrema"])
    assert rows and all(r["ok"] for r in rows), rows  # the deck's 0.5 % tolerance


@pytest.mark.parametrize("safety", [1.1, 1.5, 3.0])
def test_fe_step_above_the_stable_limit_stops_naming_dt_and_the_stable_estimate_without_nan(
        run_deck_with, tmp_path, safety):
    out = tmp_path / "u"
    _, s = run_deck_with("bar_fe.yaml", f"time.safety={safety}", "output.fields.every=1e-6", out=out)
    assert s["finished"] is False
    diag = s["error"]
    m = re.search(r"dt = ([0-9.e+-]+) s is ([0-9.]+) x the stable estimate ([0-9.e+-]+) s", diag)
    assert m, diag
    assert float(m.group(1)) == pytest.approx(s["dt"], rel=1e-3)
    assert float(m.group(3)) == pytest.approx(s["dt_stable"], rel=1e-3)
    assert float(m.group(2)) == pytest.approx(safety, rel=1e-2)
    assert "time.safety" in diag  # says what to change
    assert s["steps"] > 0 and len(_table(out / "energy.csv")) < s["steps"]  # it stopped early
    _no_nan_anywhere(out)


@pytest.mark.parametrize("safety", [1.02, 1.05, 1.1, 1.5, 3.0])
def test_fe_instability_is_stopped_before_unphysical_results_are_written(run_deck_with, tmp_path, safety):
    out = tmp_path / "u"
    _, s = run_deck_with("bar_fe.yaml", NO_FIELDS, f"time.safety={safety}", out=out)
    assert s["finished"] is False
    _stopped_before_anything_unphysical(out)


def test_fe_mesh_two_elements_through_the_section_is_stable(run_deck_with, tmp_path):
    d, s = run_deck_with("bar_fe.yaml", NO_FIELDS, "parts.bar.mesh.box.cells=[9,2,2]", out=tmp_path / "c")
    assert s["finished"], s["error"]
    assert s["sizes"]["elements"] == 36
    assert _energy_error_over_peak(tmp_path / "c") < 1e-6
    # 4 mm elements resolve the 2 mm-wide pulse badly (17 % low), but nothing grows
    p = _table(tmp_path / "c" / "probes.csv")
    assert np.max(np.abs(p["centre"])) <= 1.0


def test_fe_run_ten_times_as_long_keeps_energy_and_the_pulse(run_deck_with, tmp_path):
    _, s = run_deck_with("bar_fe.yaml", NO_FIELDS, "time.end=220e-6", "output.extrema.0.count=20",
                         out=tmp_path / "long")
    assert s["finished"], s["error"]
    assert s["steps"] >= 880
    assert _energy_error_over_peak(tmp_path / "long") < 1e-8
    # every return of the pulse halves to the centre is a maximum at k L/c: the mesh's phase
    # velocity error (0.12 % on 1 mm cubes) shifts each by the same share, and dispersion
    # broadens the pulse, so the peak slowly decays (1.1 % after 20 transits) but never grows
    maxima = [r for r in s["extrema"] if r["kind"] == "max"]
    assert len(maxima) >= 20
    lc = 0.036 / math.sqrt(30e9 / 2300)
    values = [r["value"] for r in maxima[:20]]
    for k, r in enumerate(maxima[:20], start=1):
        assert r["time"] == pytest.approx(k * lc, rel=2e-3)
    assert all(0.985 < v <= 1.0 for v in values)
    assert all(b <= a for a, b in zip(values, values[1:]))


# ----------------------------------------------------------------------------- SPH only
sph = pytest.mark.skipif(not (DECKS / "bar_sph.yaml").exists(), reason="decks/bar_sph.yaml not there yet")
SPH_1MM = ("parts.bar.spacing=1e-3", "time.end=8e-6")


@sph
@pytest.mark.parametrize("safety", [0.9, 1.0])
def test_sph_bar_is_stable_for_safety_up_to_one(run_deck_with, tmp_path, safety):
    out = tmp_path / "s"
    _, s = run_deck_with("bar_sph.yaml", NO_FIELDS, *SPH_1MM, f"time.safety={safety}", out=out)
    assert s["finished"], s["error"]
    assert _energy_error_over_peak(out) < 1e-6  # viscous work included; measured 2e-9
    assert np.max(np.abs(_table(out / "probes.csv")["centre"])) < 1.0


@sph
@pytest.mark.parametrize("safety", [1.1, 1.5, 3.0])
def test_sph_step_above_the_stable_limit_stops_naming_dt_without_nan(run_deck_with, tmp_path, safety):
    out = tmp_path / "u"
    _, s = run_deck_with("bar_sph.yaml", NO_FIELDS, *SPH_1MM, f"time.safety={safety}", out=out)
    assert s["finished"] is False
    assert re.search(r"dt = [0-9.e+-]+ s is [0-9.]+ x the stable estimate", s["error"]), s["error"]
    _no_nan_anywhere(out)
    _stopped_before_anything_unphysical(out)


# ----------------------------------------------------------------------------- mixed FE + SPH
mixed = pytest.mark.skipif(not (DECKS / "bar_mixed.yaml").exists(), reason="decks/bar_mixed.yaml not there yet")


@mixed
@pytest.mark.parametrize("w_sph,w_fe", [(0.5, 0.5), (0.9, 0.1), (0.999, 0.001), (0.999999, 1e-6)])
def test_mixed_bar_is_stable_for_extreme_weights(run_deck_with, tmp_path, w_sph, w_fe):
    out = tmp_path / "w"
    _, s = run_deck_with("bar_mixed.yaml", NO_FIELDS, *MIXED_1TO1, "time.end=8e-6",
                         f"couplings.0.weights={{bar_sph: {w_sph!r}, bar_fe: {w_fe!r}}}", out=out)
    assert s["finished"], s["error"]
    # energy (with the coupling work) closes to 2e-7 of the peak kinetic energy at every weight
    assert _energy_error_over_peak(out) < 1e-5
    assert np.max(np.abs(_table(out / "probes.csv")["centre"])) < 1.05
    _no_nan_anywhere(out)


@mixed
@pytest.mark.parametrize("ratio", [1, 2])
def test_mixed_bar_is_stable_for_sph_finer_than_fe(run_deck_with, tmp_path, ratio):
    out = tmp_path / "r"
    _, s = run_deck_with("bar_mixed.yaml", NO_FIELDS, f"parts.bar_sph.spacing={1e-3 / ratio!r}", "time.end=8e-6",
                         out=out)
    assert s["finished"], s["error"]
    assert _energy_error_over_peak(out) < 1e-5
    assert np.max(np.abs(_table(out / "probes.csv")["centre"])) < 1.05


@mixed
@pytest.mark.parametrize("safety", [1.1, 1.5, 3.0])
def test_mixed_step_above_the_stable_limit_stops_naming_dt_without_nan(run_deck_with, tmp_path, safety):
    out = tmp_path / "u"
    _, s = run_deck_with("bar_mixed.yaml", NO_FIELDS, *MIXED_1TO1, f"time.safety={safety}", out=out)
    assert s["finished"] is False
    assert "x the stable estimate" in s["error"] and "dt = " in s["error"], s["error"]
    _no_nan_anywhere(out)
    _stopped_before_anything_unphysical(out)
