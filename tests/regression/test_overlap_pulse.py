"""A single pulse crossing the FE-SPH overlap: reflected and transmitted amplitudes (issue 4).

Scene and measures: arlequin/validation/pulse.py. A nu = 0 bar of 2 x 2 mm section, hexahedra 1 mm long
with one element across the section (the four corner node lines then carry the same axial
velocity, so the FE probe reads the section-mean wave), SPH at 1:1, 1:2, 1:4, an overlap 2
elements thick and a raised-cosine pulse 10 elements long driven at x = 0. The reflection is
the largest |v_coupled - v_FE reference| at an FE section 8 mm before the overlap, over the
incident peak: the FE reference (the mesh continued, same time step) cancels the mesh's own
dispersion tail, which is as large as the reflection here (2.4-2.8 % of the peak at 1:2 and
1:4). The transmission is the transmitted peak 3 mm beyond the overlap over the FE reference's
peak at the same point.

Targets (issue 4): reflection < 4 % at 1:1 and < 2 % at 1:2 and finer, transmission >= 99 % at
1:2 and finer, with the default coupling form (h1). The paper's l2 form misses them at its
weights 0.999/0.001: those cases are marked xfail (strict) with the measured figure; the causes
are in benchmarks/overlap_pulse.md. A change that meets a target turns its xfail into a failure
that asks for the mark to go.
"""

from __future__ import annotations

import pytest

from arlequin.validation.pulse import PulseScene, measure, pulse_amplitudes

PAPER = (0.999, 0.001)  # (w_sph, w_fe), the paper's weights
HALF = (0.5, 0.5)
R_TARGET = {1: 0.04, 2: 0.02, 4: 0.02}
T_TARGET = 0.99


@pytest.fixture(scope="module")
def measured():
    """Measure each (ratio, weights, operator) once; reference runs shared between them."""
    cache: dict = {}
    done: dict = {}

    def get(ratio, weights, operator=None):
        key = (ratio, weights, operator)
        if key not in done:
            done[key] = measure(PulseScene(ratio=ratio, weights=weights, operator=operator), cache=cache)
        return done[key]

    return get


def _miss(figure: str, cause: str):
    return pytest.mark.xfail(strict=True, raises=AssertionError, reason=f"measured {figure}; {cause}")


_L2 = ("the l2 form makes the overlap's edge node the L2 projection of the SPH field, off by "
       "O(h^2 u''); with 0.999/0.001 that node hands the whole load to the SPH zone "
       "(benchmarks/overlap_pulse.md); the default h1 form meets the target")
# default coupling form (h1, length = the overlap's element size), both weights; the paper's
# l2 form at its weights, kept as the documented reason for the default
_R_CASES = [
    pytest.param(1, PAPER, None, id="1:1-0.999"),
    pytest.param(1, HALF, None, id="1:1-0.5"),
    pytest.param(2, PAPER, None, id="1:2-0.999"),
    pytest.param(2, HALF, None, id="1:2-0.5"),
    pytest.param(4, PAPER, None, id="1:4-0.999"),
    pytest.param(4, HALF, None, id="1:4-0.5"),
    pytest.param(1, PAPER, "l2", marks=_miss("5.07 %", _L2), id="1:1-0.999-l2"),
    pytest.param(2, PAPER, "l2", marks=_miss("3.24 %", _L2), id="1:2-0.999-l2"),
    pytest.param(4, PAPER, "l2", marks=_miss("2.64 %", _L2), id="1:4-0.999-l2"),
    pytest.param(2, HALF, "l2", id="1:2-0.5-l2"),
]

_T_CASES = [
    pytest.param(2, PAPER, None, id="1:2-0.999"),
    pytest.param(2, HALF, None, id="1:2-0.5"),
    pytest.param(4, PAPER, None, id="1:4-0.999"),
    pytest.param(4, HALF, None, id="1:4-0.5"),
    pytest.param(2, PAPER, "l2", marks=_miss("98.88 %", _L2), id="1:2-0.999-l2"),
]


@pytest.mark.parametrize(("ratio", "weights", "operator"), _R_CASES)
def test_overlap_reflects_less_than_target_share_of_the_incident_pulse(measured, ratio, weights, operator):
    r = measured(ratio, weights, operator)
    print(f"1:{ratio} {weights} {operator or 'default'}: R = {r.reflection:.4%} (tail removed {r.mean['tail']:.2%}), "
          f"T = {r.transmission:.4%}, dt = {r.dt:.4g} s")
    assert r.reflection < R_TARGET[ratio]


@pytest.mark.parametrize(("ratio", "weights", "operator"), _T_CASES)
def test_overlap_transmits_at_least_99_percent_of_the_pulse_peak(measured, ratio, weights, operator):
    r = measured(ratio, weights, operator)
    print(f"1:{ratio} {weights} {operator or 'default'}: T = {r.transmission:.4%} (T at overlap end {r.T_entry:.4%})")
    assert r.transmission >= T_TARGET


@pytest.mark.parametrize(("ratio", "weights"), [(1, PAPER), (2, HALF), (4, PAPER)])
def test_coupled_pulse_run_conserves_energy_so_no_amplitude_is_lost_to_drift(measured, ratio, weights):
    # leapfrog energy balance of a linear elastic run with prescribed-velocity work: round-off
    # plus the SVK nonlinearity at strain v0/c ~ 3e-4; the largest measured is 3.1e-5 (1:1)
    assert measured(ratio, weights).energy_error < 1e-4


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="measured 6.78 % (6.97 % with l2; 0.00 % with hex8_full): the overlap feeds the SPH zone's lateral "
                          "breathing into the FE, where it travels as the u_y ~ xi*eta hourglass mode")
def test_overlap_sends_no_lateral_motion_into_the_fe_zone(measured):
    # nu = 0: the exact answer and the FE reference have v_y = 0 (to round-off) everywhere; 1 %
    # of the incident peak is the scale of the reflection targets
    r = measured(2, PAPER)
    print(f"max |v_y| at the FE probe plane = {r.lateral:.2%} of the incident peak")
    assert r.lateral < 0.01


@pytest.mark.xfail(strict=True, raises=AssertionError,
                   reason="measured 13.95 % at the centre node line against 1.34 % for the section mean "
                          "(l2: 15.05 / 2.34 %): FE hourglass modes (l2: 19.9 % with FE hourglass 0, "
                          "8.9 % with 0.2, none with hex8_full)")
def test_overlap_excites_no_fe_hourglass_mode_in_a_two_by_two_element_section():
    # 2 x 2 cubic hex8_reduced elements across the section, 1:2, paper weights: the section
    # centre sees the mean wave plus any hourglass mode (the quarter points filter them out)
    r = measure(PulseScene(ratio=2, weights=PAPER, section_cells=2))
    print(f"R centre = {r.centre['reflection']:.2%}, R mean = {r.reflection:.2%}")
    assert r.centre["reflection"] - r.reflection < 0.005


def test_reflection_of_the_reference_against_itself_is_zero_and_transmission_one():
    import numpy as np

    t = np.linspace(0.0, 20e-6, 401)
    v = np.exp(-(((t - 5e-6) / 1e-6) ** 2))
    m = pulse_amplitudes(t, v, v, v, v, 8e-6, 15e-6, 15e-6)
    assert m["reflection"] == 0.0 and m["transmission"] == 1.0 and m["T_rms"] == 1.0
