"""Quick 1D-like wave-speed check of the SPH zone alone (METHOD.md section 8, Table 1 bar).

    python benchmarks/sph_bar_quick.py [--spacing 0.5e-3] [--smoothing 1.0] [--kernel cubic_spline]
                                       [--hourglass C] [--viscosity Q1 Q2] [--safety 0.9]

Bar 36 x 5 x 5 mm, free ends, nu = 0, E = 30 GPa, rho = 2300 kg/m^3, initial axial velocity
v_x = exp(-0.025 (x_mm - 18)^2) m/s, zero displacement. The probe is the section-averaged axial
velocity at x = 18 mm (cubic Lagrange interpolation through the four particle planes nearest to
it), sampled at the half steps where central differences define the velocity. Analytic answer:
peaks of 1.0 m/s at L/c = 9.968 us and 2L/c = 19.936 us. Extrema are refined by a parabola through
the three samples around them (DECK.md). This is a throwaway driver, not the project's solver.
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import numpy as np

from arlequin.materials import build_material
from arlequin.sph.particles import lattice_points
from arlequin.sph.zone import (
    DEFAULT_HOURGLASS,
    DEFAULT_KERNEL,
    DEFAULT_SMOOTHING,
    DEFAULT_VISCOSITY,
    SPHZone,
)

L, B = 36e-3, 5e-3
E, RHO = 30e9, 2300.0
T_REF = (L / np.sqrt(E / RHO), 2 * L / np.sqrt(E / RHO))


def peaks(t, y):
    """Local maxima with y >= max(y)/2, refined by a parabola through three samples."""
    out = []
    thr = 0.5 * np.abs(y).max()
    for k in range(1, len(y) - 1):
        if y[k] >= y[k - 1] and y[k] > y[k + 1] and y[k] >= thr:
            y0, y1, y2 = y[k - 1], y[k], y[k + 1]
            den = y0 - 2 * y1 + y2
            d = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            dt = t[k + 1] - t[k]
            out.append((t[k] + d * dt, y1 - 0.25 * (y0 - y2) * d))
    return out


def run(spacing, smoothing, kernel, hourglass, viscosity, safety, t_end=21.5e-6):
    X = lattice_points([0, 0, 0], [L, B, B], spacing)
    n = X.shape[0]
    mat = build_material(SimpleNamespace(model="elastic", density=RHO, young=E, poisson=0.0))
    zone = SPHZone.build(X, np.full(n, spacing**3), smoothing * spacing, kernel, mat,
                         np.ones(n), hourglass, tuple(viscosity))  # fmt: skip
    u = np.zeros((n, 3))
    v = np.zeros((n, 3))
    v[:, 0] = np.exp(-0.025 * (X[:, 0] * 1e3 - 18.0) ** 2)
    a = np.zeros((n, 3))
    f = np.zeros((n, 3))
    minv = (1.0 / zone.mass)[:, None]
    # probe: the four particle planes nearest to x = 18 mm, cubic Lagrange weights
    xs = np.unique(X[:, 0])
    near = xs[np.argsort(np.abs(xs - 18e-3))[:4]]
    lag = np.array([np.prod([(18e-3 - xm) / (xk - xm) for xm in near if xm != xk]) for xk in near])
    planes = [np.nonzero(np.abs(X[:, 0] - xk) < 1e-3 * spacing)[0] for xk in near]
    dt = safety * zone.stable_dt(u, v)
    steps = int(np.ceil(t_end / dt))
    ts, ys = [0.0], [1.0]
    wall = time.perf_counter()
    e0 = 0.5 * np.dot(zone.mass, (v * v).sum(axis=1))
    for k in range(steps):
        v += dt * a  # v^{k+1/2}
        u += dt * v  # u^{k+1}
        ts.append((k + 0.5) * dt)
        ys.append(sum(w * v[idx, 0].mean() for w, idx in zip(lag, planes, strict=True)))
        zone.internal_forces(u, v, dt, f)
        np.multiply(f, -minv, out=a)
    wall = time.perf_counter() - wall
    ek = 0.5 * np.dot(zone.mass, ((v + 0.5 * dt * a) ** 2).sum(axis=1))
    return zone, dt, steps, wall, peaks(np.array(ts), np.array(ys)), e0, ek


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, nargs="+", default=[0.5e-3, 0.25e-3])
    ap.add_argument("--smoothing", type=float, default=DEFAULT_SMOOTHING)
    ap.add_argument("--kernel", default=DEFAULT_KERNEL)
    ap.add_argument("--hourglass", type=float, default=DEFAULT_HOURGLASS)
    ap.add_argument("--viscosity", type=float, nargs=2, default=list(DEFAULT_VISCOSITY))
    ap.add_argument("--safety", type=float, default=0.9)
    args = ap.parse_args(argv)
    for s in args.spacing:
        zone, dt, steps, wall, pk, e0, ek = run(s, args.smoothing, args.kernel, args.hourglass,
                                                args.viscosity, args.safety)  # fmt: skip
        print(f"spacing {s * 1e3:g} mm, h/s {args.smoothing}, {args.kernel}, hourglass "
              f"{args.hourglass}, viscosity {tuple(args.viscosity)}, safety {args.safety}: "
              f"n {zone.n_particles}, dt {dt:.4g} s ({steps} steps, {wall:.1f} s), "
              f"dt factor {zone.dt_factor:.4f}")  # fmt: skip
        for (t, y), tr in zip(pk[:2], T_REF, strict=False):
            print(f"   peak t = {t * 1e6:.4f} us ({(t / tr - 1) * 100:+.3f} %), v = {y:.4f} m/s")
        print(f"   kinetic + strain at end / initial kinetic: "
              f"{(ek + zone.strain_energy() + zone.hourglass_energy()) / e0:.5f}")  # fmt: skip


if __name__ == "__main__":
    main()
