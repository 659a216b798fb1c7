"""Beam checks from a step response: first period, static deflection, beam-theory references.

Step response of an undamped linear structure at rest, loaded by a constant force from t = 0:

    u(t) = sum_k s_k (1 - cos w_k t),      sum_k s_k = u_static

(modal superposition; s_k is mode k's share of the static deflection at the probe). The first
bending mode of a cantilever carries about 97 % of the tip deflection and the next one is 6.3
times faster, so over whole periods of the first mode the signal is

    u(t) ~ A + B cos(w t) + C sin(w t) + (faster terms, nearly orthogonal to the first three)

with A = u_static (the time average of the response: every mode oscillates about its static
share) and w = w_1. :func:`first_period_and_static` fits A, B, C by linear least squares for each
trial w and takes the w of least residual (variable projection); the fit window is then cut to a
whole number of the fitted periods (where the record holds at least one) and the fit repeated.
By default the dominant faster term of the residual (the second mode) is then fitted as well,
both frequencies free. No I/O here.

Beam theory for a cantilever of length L, rectangular section b x d, force F at the free end
(Timoshenko & Gere; Timoshenko shear coefficient k of a rectangle, Cowper 1966):

    EB static        w = F L^3 / (3 E I)
    Timoshenko       w = F L^3 / (3 E I) + F L / (k G A),   k = 10 (1 + nu) / (12 + 11 nu)
    EB frequency     f = (1.8751)^2 / (2 pi L^2) sqrt(E I / (rho A))
    Timoshenko freq  first root of the Timoshenko clamped-free frequency equation (with rotary
                     inertia and shear), see :func:`timoshenko_cantilever_frequency`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize, minimize_scalar


@dataclass(frozen=True)
class StepFit:
    """Result of :func:`first_period_and_static`.

    period (s), frequency (Hz): first mode; static (probe unit): the mean A; amplitude: the first
    mode's sqrt(B1^2 + C1^2); second_frequency (Hz, nan for ``modes=1``); window (s): the fitted
    time span; periods_in_window: of the first mode; rms_residual (probe unit).
    """

    period: float
    frequency: float
    static: float
    amplitude: float
    second_frequency: float
    window: float
    periods_in_window: float
    rms_residual: float


def _fit_at(t: np.ndarray, u: np.ndarray, ws) -> tuple[np.ndarray, float]:
    """Least-squares A + sum_k (B_k cos w_k t + C_k sin w_k t); (coefficients, residual sum of squares)."""
    cols = [np.ones_like(t)]
    for w in ws:
        cols += [np.cos(w * t), np.sin(w * t)]
    G = np.stack(cols, axis=1)
    coef, *_ = np.linalg.lstsq(G, u, rcond=None)
    r = u - G @ coef
    return coef, float(r @ r)


def _first_peak_time(t: np.ndarray, u: np.ndarray) -> float:
    """Time of the first local extremum of |u - u(0)| that reaches half its largest value."""
    y = np.abs(u - u[0])
    big = 0.5 * y.max()
    for i in range(1, y.size - 1):
        if y[i] >= big and y[i] >= y[i - 1] and y[i] >= y[i + 1]:
            return float(t[i])
    raise ValueError("the signal has no first extremum before the end of the record")


def _dominant_frequency(t: np.ndarray, r: np.ndarray) -> float:
    """Angular frequency of the largest peak of the (Hann-windowed, 8x zero-padded) spectrum of r."""
    n = 8 * r.size
    spec = np.abs(np.fft.rfft((r - r.mean()) * np.hanning(r.size), n))
    spec[0] = 0.0
    freq = np.fft.rfftfreq(n, float(np.mean(np.diff(t))))
    return 2.0 * np.pi * float(freq[int(np.argmax(spec))])


def first_period_and_static(t, u, t_max: float | None = None, modes: int = 2) -> StepFit:
    """First period and static value of a step response ``u(t)`` (see the module docstring).

    Parameters
    ----------
    t : (m,) s, increasing, from 0.   u : (m,) the probe signal (u(0) = 0 for a start at rest).
    t_max : optional end of the record to use (s).
    modes : 1 fits A + B cos w1 t + C sin w1 t; 2 (default) adds the dominant faster term of the
        residual (the second bending mode for a cantilever tip) with its own fitted frequency,
        which makes the result independent of the window: on the 5 x 5 FE beam the one-mode fit
        moves by 0.2 % between one and three periods, the two-mode fit by 0.02 %.

    The record must reach past the first extremum (half a period); one whole period or more is
    best. Raises ValueError on a record without a first extremum.
    """
    t = np.asarray(t, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    if t_max is not None:
        keep = t <= t_max
        t, u = t[keep], u[keep]
    if modes not in (1, 2):
        raise ValueError("modes must be 1 or 2")
    t1 = _first_peak_time(t, u)
    w = np.pi / t1  # the first extremum of s (1 - cos w t) is at half a period
    sel = np.ones(t.size, dtype=bool)
    for _ in range(3):
        ts, us = t[sel], u[sel]
        res = minimize_scalar(lambda ww, ts=ts, us=us: _fit_at(ts, us, [ww])[1], bounds=(0.7 * w, 1.3 * w),
                              method="bounded", options={"xatol": 1e-10 * w})
        w = float(res.x)
        period = 2.0 * np.pi / w
        n_per = np.floor((t[-1] - t[0]) / period)
        new = t <= t[0] + n_per * period + 1e-12 * period if n_per >= 1 else np.ones(t.size, dtype=bool)
        if np.array_equal(new, sel):
            break
        sel = new
    ts, us = t[sel], u[sel]
    ws = [w]
    if modes == 2:
        coef, _ = _fit_at(ts, us, ws)
        resid = us - (coef[0] + coef[1] * np.cos(w * ts) + coef[2] * np.sin(w * ts))
        w2 = _dominant_frequency(ts, resid)
        scale = float(us @ us)
        opt = minimize(lambda x: _fit_at(ts, us, [x[0] * w, x[1] * w2])[1] / scale, [1.0, 1.0],
                       method="Nelder-Mead", options={"xatol": 1e-11, "fatol": 1e-18, "maxiter": 4000})
        ws = [float(opt.x[0]) * w, float(opt.x[1]) * w2]
    coef, ss = _fit_at(ts, us, ws)
    window = float(ts[-1] - ts[0])
    return StepFit(period=2.0 * np.pi / ws[0], frequency=ws[0] / (2.0 * np.pi), static=float(coef[0]),
                   amplitude=float(np.hypot(coef[1], coef[2])),
                   second_frequency=ws[1] / (2.0 * np.pi) if modes == 2 else float("nan"),
                   window=window, periods_in_window=window * ws[0] / (2.0 * np.pi),
                   rms_residual=float(np.sqrt(ss / max(ts.size, 1))))


# --------------------------------------------------------------------------- beam theory
def shear_coefficient_rectangle(nu: float) -> float:
    """Timoshenko shear coefficient of a rectangular section, k = 10 (1 + nu) / (12 + 11 nu) (Cowper 1966)."""
    return 10.0 * (1.0 + nu) / (12.0 + 11.0 * nu)


def cantilever_static_tip(F, L, b, d, E, nu, shear: bool = True) -> float:
    """Static tip deflection (m) of a cantilever under an end force F (N), section b x d (m).

    Euler-Bernoulli F L^3 / (3 E I), plus F L / (k G A) for Timoshenko (``shear=True``).
    """
    I = b * d**3 / 12.0
    w = F * L**3 / (3.0 * E * I)
    if shear:
        G = E / (2.0 * (1.0 + nu))
        w += F * L / (shear_coefficient_rectangle(nu) * G * b * d)
    return w


def euler_bernoulli_cantilever_frequency(L, b, d, E, rho) -> float:
    """First bending frequency (Hz) of an Euler-Bernoulli cantilever: (beta1 L)^2 = 1.87510^2."""
    beta1 = 1.8751040687119611
    I, A = b * d**3 / 12.0, b * d
    return beta1**2 / (2.0 * np.pi * L**2) * np.sqrt(E * I / (rho * A))


def _timoshenko_determinant(w, L, E, G, k, rho, A, I):
    """Clamped-free Timoshenko beam: determinant of the boundary conditions at angular frequency w.

    Fields W (deflection) and Psi (rotation) of the form exp(s x); the characteristic equation
    E I k G A s^4 + rho I w^2 (... ) is solved for s^2, then W = sum c_j exp(s_j x) and
    Psi from the shear equation; conditions: W(0) = Psi(0) = 0, M(L) = E I Psi'(L) = 0,
    Q(L) = k G A (W'(L) - Psi(L)) = 0. A real sign change of the (real) determinant marks a root.
    """
    # k G A (W'' - Psi') + rho A w^2 W = 0 ;  E I Psi'' + k G A (W' - Psi) + rho I w^2 Psi = 0
    a4 = E * I * k * G * A
    a2 = rho * A * w**2 * E * I + rho * I * w**2 * k * G * A
    a0 = rho * A * w**2 * (rho * I * w**2 - k * G * A)
    roots_s2 = np.roots([a4, a2, a0])
    s = np.concatenate([np.sqrt(roots_s2.astype(complex)), -np.sqrt(roots_s2.astype(complex))])
    # Psi = p W with p from the first equation: k G A (s^2 - s p) + rho A w^2 = 0
    p = (k * G * A * s**2 + rho * A * w**2) / (k * G * A * s)
    M = np.empty((4, 4), dtype=complex)
    eL = np.exp(s * L)
    M[0] = 1.0
    M[1] = p
    M[2] = p * s * eL
    M[3] = (s - p) * eL
    return np.linalg.det(M)


def timoshenko_cantilever_frequency(L, b, d, E, nu, rho) -> float:
    """First bending frequency (Hz) of a Timoshenko cantilever (shear and rotary inertia).

    The root of the clamped-free determinant next to the Euler-Bernoulli frequency.
    """
    G = E / (2.0 * (1.0 + nu))
    k = shear_coefficient_rectangle(nu)
    A, I = b * d, b * d**3 / 12.0
    f_eb = euler_bernoulli_cantilever_frequency(L, b, d, E, rho)

    def g(f):
        det = _timoshenko_determinant(2.0 * np.pi * f, L, E, G, k, rho, A, I)
        # the determinant is real up to a constant complex phase: take its dominant part
        return det.real if abs(det.real) >= abs(det.imag) else det.imag

    fs = np.linspace(0.8 * f_eb, 1.02 * f_eb, 221)
    vals = np.array([g(f) for f in fs])
    for i in range(fs.size - 1):
        if np.sign(vals[i]) != np.sign(vals[i + 1]):
            return float(brentq(g, fs[i], fs[i + 1], xtol=1e-9))
    raise ValueError("no Timoshenko root found near the Euler-Bernoulli frequency")


# --------------------------------------------------------------------------- large deflection
@dataclass(frozen=True)
class Lobe:
    """The largest value of one excursion of a signal above a level: ``n`` from 1, ``time`` (s),
    ``value``, and the excursion's start and end times (s, the level crossings)."""

    n: int
    time: float
    value: float
    start: float
    end: float


def lobe_maxima(t, u, count: int, level: float = 0.5) -> list[Lobe]:
    """The maxima of the first ``count`` excursions of u above ``level`` x max(u).

    The tip of the 3000 N cantilever vibrates in its first mode with faster modes riding on it:
    near each peak they make a plateau with ripples, so a local-extremum list (``extrema.csv``)
    can hold a ripple maximum and minimum a few microseconds apart. The maximum of each whole
    excursion (between two crossings of ``level`` x the record maximum) is the unambiguous
    "displacement extremum"; its time and value are refined by the parabola through the sample
    maximum and its two neighbours (:func:`arlequin.extrema.parabola_vertex`). An excursion still
    open at the end of the record is not counted. Returns at most ``count`` lobes.
    """
    from arlequin.analysis.extrema import parabola_vertex

    t = np.asarray(t, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    thr = level * float(u.max())
    above = u > thr
    lobes: list[Lobe] = []
    i = 0
    n = u.size
    while i < n and len(lobes) < count:
        if not above[i]:
            i += 1
            continue
        j = i
        while j < n and above[j]:
            j += 1
        if j >= n or i == 0:  # open at the end of the record, or above the level from the start
            break
        k = i + int(np.argmax(u[i:j]))
        if 0 < k < n - 1:
            tk, vk = parabola_vertex(t[k - 1], t[k], t[k + 1], u[k - 1], u[k], u[k + 1])
        else:
            tk, vk = float(t[k]), float(u[k])
        lobes.append(Lobe(len(lobes) + 1, float(tk), float(vk), float(t[i]), float(t[j])))
        i = j
    return lobes
