"""Extrema of probe signals: definition of DECK.md (Results) and parabola refinement."""

from __future__ import annotations

import math

import numpy as np
import pytest

from arlequin.analysis.extrema import Extremum, find_extrema, parabola_vertex


def test_parabola_refinement_recovers_the_exact_vertex_of_a_nonuniformly_sampled_parabola():
    # Three samples of a parabola determine it: the vertex is exact up to rounding.
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0.0, 10.0, 40))
    t_star, peak = 4.3217, 2.5
    for sign in (1.0, -1.0):
        y = sign * (peak - 0.05 * (t - t_star) ** 2)  # |y| <= peak on [0, 10]
        (e,) = find_extrema(t, y, 1)
        assert e.kind == ("max" if sign > 0 else "min")
        assert e.time == pytest.approx(t_star, rel=1e-12)
        assert e.value == pytest.approx(sign * peak, rel=1e-12)


def test_parabola_refinement_of_a_cosine_peak_is_third_order_in_time_fourth_in_value():
    # For cos(w s), samples s0-h, s0, s0+h with |s0| <= h/2: leading-order errors are
    # |dt| = w^2 |s0 (h^2/12 - s0^2/3)| <= w^2 h^3 / (18 sqrt 12) and, worst at s0 = h/2,
    # |dy| = 3 (w h)^4 / 128. The bounds hold to 1 % at w h <= 0.13.
    w = 2.0 * math.pi
    worst = {}
    for h in (0.02, 0.01):
        et = ey = 0.0
        for s0 in np.linspace(-0.5, 0.5, 41) * h:
            s = np.array([s0 - h, s0, s0 + h])
            tv, yv = parabola_vertex(*s, *np.cos(w * s))
            et, ey = max(et, abs(tv)), max(ey, abs(yv - 1.0))
        assert et <= 1.01 * w**2 * h**3 / (18.0 * math.sqrt(12.0))
        assert ey <= 1.01 * 3.0 * (w * h) ** 4 / 128.0
        worst[h] = (et, ey)
    assert worst[0.02][0] / worst[0.01][0] == pytest.approx(8.0, rel=0.02)
    assert worst[0.02][1] / worst[0.01][1] == pytest.approx(16.0, rel=0.02)


def test_cosine_extrema_match_the_analytic_peaks_within_the_refinement_error_bounds():
    # y = cos(w t) sampled from t = 0: the first extrema after t = 0 are the min at T/2, the max
    # at T, ... (the t = 0 maximum is excluded); errors within the bounds above.
    w, h = 2.0 * math.pi, 0.013
    t = np.arange(0.0, 3.05, h)
    ext = find_extrema(t, np.cos(w * t), 4)
    assert [e.kind for e in ext] == ["min", "max", "min", "max"]
    assert [e.n for e in ext] == [1, 2, 3, 4]
    for e, k in zip(ext, (1, 2, 3, 4), strict=True):
        assert abs(e.time - k / 2.0) <= w**2 * h**3 / 60.0
        assert abs(abs(e.value) - 1.0) <= 3.0 * (w * h) ** 4 / 120.0


def test_wiggles_below_half_the_largest_magnitude_are_not_extrema():
    t = np.linspace(0.0, 4.0, 4001)
    wiggle = 0.02 * np.sin(2 * math.pi * 40 * t) * (t < 1.0)
    pulse = np.where(t >= 1.0, np.sin(2 * math.pi * (t - 1.0)), 0.0)
    ext = find_extrema(t, wiggle + pulse, 10)
    assert len(ext) == 6  # +-1 peaks at 1.25, 1.75, ..., 3.75 only
    assert all(abs(abs(e.value) - 1.0) < 1e-5 for e in ext)
    assert ext[0].time == pytest.approx(1.25, abs=1e-6)
    # A local max of 0.4 (below 0.5 x 1.0) is ignored, one of 0.6 is kept.
    for bump, kept in ((0.4, False), (0.6, True)):
        y = np.where(t < 2.0, bump * np.sin(math.pi * t / 2.0) ** 2, 0.0) - np.where(
            t >= 2.0, np.sin(math.pi * (t - 2.0) / 2.0) ** 2, 0.0
        )
        ext = find_extrema(t, y, 5)
        assert [e.kind for e in ext] == (["max", "min"] if kept else ["min"])


def test_count_limits_the_extrema_returned_in_time_order():
    t = np.linspace(0.0, 10.0, 2001)
    y = np.sin(2 * math.pi * t)
    ext = find_extrema(t, y, 3)
    assert [(e.n, e.kind) for e in ext] == [(1, "max"), (2, "min"), (3, "max")]
    assert len(find_extrema(t, y, 1000)) == 20
    assert find_extrema(t, y, 0) == []


def test_the_sample_at_t0_and_earlier_samples_are_never_extrema():
    # A maximum exactly at the t = 0 sample (an interior sample here) is excluded, and the large
    # values before t = 0 do not set the threshold.
    t = np.linspace(-1.0, 2.0, 3001)
    y = np.where(t < -0.5, 50.0 * np.sin(2 * math.pi * t), np.cos(2 * math.pi * t))
    ext = find_extrema(t, y, 3)
    assert ext[0].kind == "min"
    assert ext[0].time == pytest.approx(0.5, abs=1e-7)
    assert all(e.time > 0 for e in ext)
    assert len(ext) == 3
    # Starting at t = 0 on a maximum: same.
    t0 = np.linspace(0.0, 1.2, 1201)
    assert find_extrema(t0, np.cos(2 * math.pi * t0), 1)[0].kind == "min"


def test_the_last_sample_is_never_an_extremum():
    t = np.linspace(0.0, 1.0, 101)
    assert find_extrema(t, t**2, 5) == []  # rising to the end


def test_flat_top_gives_the_plateau_value_at_its_mid_time_and_a_step_is_no_extremum():
    h = 0.01
    t = math.pi / 2 + h * np.arange(-150, 151)  # symmetric about the peak of sin
    y = np.minimum(np.sin(t), 0.8)
    (e,) = find_extrema(t, y, 5)
    assert e.kind == "max" and e.value == 0.8
    assert e.time == pytest.approx(math.pi / 2, abs=1e-12)
    stairs = np.floor(np.linspace(0.0, 5.0, 200))
    assert find_extrema(np.linspace(0.0, 1.0, 200), stairs, 5) == []


def test_invalid_samples_are_rejected():
    with pytest.raises(ValueError):
        find_extrema(np.array([0.0, 1.0, 1.0, 2.0]), np.zeros(4), 1)
    with pytest.raises(ValueError):
        find_extrema(np.arange(3.0), np.array([0.0, np.nan, 0.0]), 1)
    with pytest.raises(ValueError):
        find_extrema(np.arange(3.0), np.zeros(4), 1)
    assert find_extrema(np.arange(5.0), np.zeros(5), 3) == []
    assert isinstance(find_extrema(np.arange(3.0), np.array([0.0, 1.0, 0.0]), 1)[0], Extremum)
