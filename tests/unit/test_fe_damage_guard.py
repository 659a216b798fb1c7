"""The fe_damage guard (arlequin/coupling/fe_damage.py): the coupled SPH material's damage
threshold watched in the elastic FE zone, warned once, stopped on, or off."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from click.testing import CliRunner

from arlequin.app.runner import run_deck
from arlequin.cli import main
from arlequin.coupling.fe_damage import GuardStop
from arlequin.deck import load_deck_text
from arlequin.fe.hex8 import gauss_rule, shape_functions
from arlequin.model.builder import build_model
from arlequin.stepping.solver import Observer, run

KAPPA0 = 1.0e-4
#: An FE bar [0, 8] mm glued over [6, 8] mm to an SPH Mazars bar [6, 12] mm, its end x = 0 pulled
#: at {pull} m/s: a tension wave of strain pull / c (c = 3612 m/s) enters the FE zone, which the
#: SPH zone does not cover (drawn too small). At 0.5 m/s the first element passes
#: kappa0 = 1e-4 at the first step (1.25e-4), at 0.3 m/s at a later one; at 0.1 m/s the largest
#: ratio over 8 us is 0.50.
DECK = """
materials:
  glass: {{model: elastic, density: 2300, young: 30 GPa, poisson: 0.0}}
  concrete:
    model: mazars
    density: 2300
    young: 30 GPa
    poisson: {nu}
    kappa0: 1.0e-4
    equivalent_strain: {eq}
    At: 1.0
    Bt: 10000
    Ac: 1.2
    Bc: 1500
parts:
  bar_fe:
    kind: fe
    material: glass
    element: {element}
    mesh:
      box: {{min: [0, 0, 0], max: ["8 mm", "3 mm", "3 mm"], cells: [8, 3, 3]}}
  bar_sph:
    kind: sph
    material: concrete
    region:
      box: {{min: ["6 mm", 0, 0], max: ["12 mm", "3 mm", "3 mm"]}}
    spacing: 1 mm
couplings:
  - parts: [bar_fe, bar_sph]
    overlap: {{box: {{min: ["6 mm", 0, 0], max: ["8 mm", "3 mm", "3 mm"]}}}}
    fe_damage: {mode}
constraints:
  - velocity: [-{pull}, null, null]
    where: {{plane: {{x: 0}}}}
    parts: [bar_fe]
time: {{end: 4 us, safety: 0.9}}
output:
  fields: null
"""

WARNING = re.compile(
    r"coupling bar_fe\+bar_sph: FE part bar_fe strained past the damage threshold of the coupled SPH "
    r"material concrete: element (\d+)(?: \(point (\d)\))? at X = \[(\S+), (\S+), (\S+)\] m, "
    r"t = (\S+) s, equivalent strain / kappa0 = (\S+); the FE zone stays elastic: the SPH zone was drawn too small")


def deck(mode="warn", pull=0.5, element="hex8_reduced", eq="mazars", nu=0.0):
    return DECK.format(mode=mode, pull=pull, element=element, eq=eq, nu=nu)


def reference_ratio(F, nu, dynamic):
    """eps~ / kappa0 at every point from F (numpy's eigvalsh, not the guard's closed form)."""
    E = 0.5 * (np.einsum("qki,qkj->qij", F, F) - np.eye(3))
    e = np.linalg.eigvalsh(E)
    eps = np.sqrt(np.sum(np.maximum(e, 0.0) ** 2, axis=1))
    if dynamic:
        eps += math.sqrt(2.0) * nu * np.sqrt(np.sum(np.minimum(e, 0.0) ** 2, axis=1))
    return eps / KAPPA0


class _Ratios(Observer):
    """The largest reference ratio in the FE zone at every step (sampled after the guards)."""

    def __init__(self, nu, dynamic):
        self.nu, self.dynamic, self.rows = nu, dynamic, []

    def sample(self, step, t, model, bal, dt):
        self.rows.append((step, float(reference_ratio(model.zones[0].physics.F, self.nu, self.dynamic).max())))


@pytest.mark.parametrize("element, eq, nu", [("hex8_reduced", "mazars", 0.0), ("hex8_full", "dynamic", 0.2),
                                           ("tet4", "mazars", 0.0)])
def test_warning_names_the_first_point_past_kappa0_with_its_position_time_and_ratio(tmp_path, element, eq, nu):
    model = build_model(load_deck_text(deck("stop", 0.5, element, eq, nu), tmp_path))
    with pytest.raises(GuardStop) as stop:
        run(model, _Ratios(nu, eq == "dynamic"))
    assert len(model.warnings) == 1 and model.warnings[0] in stop.value.diagnosis
    m = WARNING.fullmatch(model.warnings[0])
    assert m, model.warnings[0]
    fe = model.zones[0].physics
    # the state the run stopped in is the one the guard read: the worst point, by an independent
    # eigen-solver, is the one named, at the ratio printed (4 digits)
    ratio = reference_ratio(fe.F, nu, eq == "dynamic")
    q = int(np.argmax(ratio))
    nq = fe.F.shape[0] // fe.n_elements
    assert (int(m[1]), int(m[2] or 0)) == divmod(q, nq)
    assert float(m[7]) == pytest.approx(ratio[q], rel=5e-4) and ratio[q] > 1.0
    e, k = divmod(q, nq)
    xq = shape_functions(gauss_rule(2)[0])[k] @ fe.X[fe.conn[e]] if nq > 1 else fe.X[fe.conn[e]].mean(axis=0)
    assert [float(m[i]) for i in (3, 4, 5)] == pytest.approx(xq, rel=1e-5, abs=1e-12)
    assert xq[0] < 1e-3  # in the pulled end element
    assert float(m[6]) == pytest.approx(stop.value.step * model.dt, rel=1e-5) and stop.value.step >= 1


def test_warn_writes_one_warning_at_the_first_step_past_kappa0_and_the_run_goes_on(tmp_path):
    model = build_model(load_deck_text(deck("warn", 0.3), tmp_path, ["time.end=8 us"]))
    ratios = _Ratios(0.0, False)
    run(model, ratios)
    first = next(step for step, r in ratios.rows if r > 1.0)
    assert sum(r > 1.0 for _, r in ratios.rows) > 1  # passed more than once, warned once
    assert len(model.warnings) == 1
    m = WARNING.fullmatch(model.warnings[0])
    assert float(m[6]) == pytest.approx(first * model.dt, rel=1e-5)
    assert float(m[7]) == pytest.approx(dict(ratios.rows)[first], rel=5e-4)
    # through the runner: summary.json warnings and the log (the command line's stderr)
    logged = []
    summary = run_deck(load_deck_text(deck("warn", 0.3), tmp_path, ["time.end=8 us"]), tmp_path / "out",
                       quiet=True, log=logged.append)
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["finished"] and written["warnings"] == model.warnings
    assert logged == [f"warning: {model.warnings[0]}"]


def test_stop_exits_3_and_writes_the_files_as_an_unstable_run_does(tmp_path):
    out = tmp_path / "stop"
    path = tmp_path / "stop.yaml"
    path.write_text(deck("stop"))
    res = CliRunner().invoke(main, ["run", str(path), "-q", "-o", str(out)])
    assert res.exit_code == 3, res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["finished"] is False and summary["steps_taken"] == 1
    assert summary["error"].startswith("stopped by couplings fe_damage: stop at step 1")
    assert len(summary["warnings"]) == 1 and WARNING.fullmatch(summary["warnings"][0])
    assert summary["error"] in res.stderr
    assert f"stopped by the fe_damage guard after 1 of {summary['steps']} steps" in res.stdout
    assert (out / "energy.csv").read_text().count("\n") == 2  # the header and t = 0


def test_off_and_a_load_below_the_threshold_write_no_warning(tmp_path):
    for mode, pull in (("off", 0.5), ("warn", 0.1)):
        text = deck(mode, pull)
        model = build_model(load_deck_text(text, tmp_path, ["time.end=8 us"]))
        assert len(model.guards) == (mode != "off")
        ratios = _Ratios(0.0, False)
        run(model, ratios)
        peak = max(r for _, r in ratios.rows)
        assert (peak > 10.0) if pull == 0.5 else (0.4 < peak < 1.0)  # far past / close below
        assert model.warnings == []
    # a bare YAML off (read as false) is the mode off; an elastic SPH material has no threshold
    assert load_deck_text(deck("off"), tmp_path).couplings[0].fe_damage == "off"
    mazars_keys = re.compile(r"^    (kappa0|equivalent_strain|At|Bt|Ac|Bc):.*\n", re.M)
    elastic = mazars_keys.sub("", deck().replace("model: mazars", "model: elastic"))
    assert build_model(load_deck_text(elastic, tmp_path)).guards == []


HJC_WARNING = re.compile(
    r"coupling bar_fe\+bar_sph: FE part bar_fe strained past the damage threshold of the coupled SPH "
    r"material concrete: element (\d+) at X = \[(\S+), (\S+), (\S+)\] m, t = (\S+) s, "
    r"distance to HJC's onset, max\(q / Y\(P, D = 0\), P / P_crush, -P / T\) = (\S+); "
    r"the FE zone stays elastic: the SPH zone was drawn too small")


def hjc_deck(pull, mode="warn"):
    concrete = re.compile(r"  concrete:\n(    .*\n)+")
    hjc = ("  concrete: {model: hjc, density: 2300, young: 30 GPa, poisson: 0.0, "
           "compressive_strength: 115 MPa, tensile_strength: 19.3 MPa}\n")
    return concrete.sub(hjc, deck(mode, pull))


def hjc_onset(F):
    """max(q / Y(P, 0), -P / T, P / P_c) of an elastic HJC point (E 30 GPa, nu 0), by numpy."""
    E = 0.5 * (F.T @ F - np.eye(3))
    pr = 10e9 * (1.0 / np.linalg.det(F) - 1.0)
    dev = E - np.trace(E) / 3 * np.eye(3)
    q = 2 * 15e9 * math.sqrt(1.5 * np.sum(dev * dev))
    y = 115e6 * (0.79 + 1.60 * (pr / 115e6) ** 0.61) if pr >= 0 else 115e6 * 0.79 * max(1 + pr / 19.3e6, 0.0)
    return max(q / y if y > 0 else 0.0, -pr / 19.3e6, pr / (115e6 / 3))


def test_an_hjc_sph_zone_drawn_too_small_is_warned_at_hjc_s_onset(tmp_path):
    """The pulled bar with HJC concrete in the SPH zone (nu = 0): the uniaxial tension wave of the
    FE bar passes HJC's onset (q / Y(P, 0) = 1 at a strain of 1.15e-3, a pull of 4.2 m/s) at
    6 m/s, not at 1 m/s; the element and ratio named are those of the FE zone's F (numpy)."""
    model = build_model(load_deck_text(hjc_deck(6.0, "stop"), tmp_path, ["time.end=8 us"]))
    assert len(model.guards) == 1
    with pytest.raises(GuardStop):
        run(model, _Ratios(0.0, False))
    m = HJC_WARNING.fullmatch(model.warnings[0])
    assert m, model.warnings[0]
    F = model.zones[0].physics.F
    ratios = [hjc_onset(f) for f in F]
    assert int(m[1]) == int(np.argmax(ratios)) and max(ratios) > 1.0
    assert float(m[6]) == pytest.approx(max(ratios), rel=5e-4)
    quiet = build_model(load_deck_text(hjc_deck(1.0), tmp_path, ["time.end=8 us"]))
    run(quiet, _Ratios(0.0, False))
    assert quiet.warnings == []
