"""The figures behind the SPH zone's defaults and its stable step (arlequin/sph/zone.py docstring).

    python benchmarks/sph_defaults.py > benchmarks/sph_defaults.md

1. Stencil of a cubic lattice (spacing s) for several h / s: neighbours of an interior and of a
   corner particle, smallest eigenvalue of the moment matrix M_i there (cubic spline).
2. The measured stable-step factor dt = factor h / c_d (:func:`arlequin.sph.spectrum.dt_spectrum`,
   no viscosity), and what the default viscosity (0.06, 1.5) takes off it at rest and at 664 m/s.
3. Lattice spectrum and dispersion (:func:`arlequin.sph.spectrum.lattice_dispersion`): the top of
   the elastic spectrum, the checkerboard frequency with the hourglass penalty, and the long-wave
   phase velocity 1 - C (ks)^2 along a lattice axis.
4. The Table 1 bar (nu = 0) with the throwaway driver benchmarks/sph_bar_quick.py: timing of the
   first peak for several kernels and h / s, and the damping of the linear viscosity.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from arlequin.materials import build_material
from arlequin.sph.particles import lattice_points
from arlequin.sph.spectrum import dt_spectrum, lattice_dispersion
from arlequin.sph.zone import SPHZone, check_particles

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sph_bar_quick  # noqa: E402

E, RHO = 30e9, 2300.0


def stencil_table():
    print("## 1. Lattice stencil (cubic spline)\n")
    print("| h / s | interior neighbours | corner neighbours | min eig M_i interior | min eig M_i corner |")
    print("|---|---|---|---|---|")
    for ratio in (0.75, 1.0, 1.3, 2.0):
        side = 2 * int(np.ceil(2 * ratio)) + 3
        X = lattice_points([0, 0, 0], [side] * 3, 1.0)
        _, M, counts, *_ = check_particles(X, np.ones(X.shape[0]), ratio)
        idx = np.rint(X - 0.5).astype(int)
        centre = int(np.flatnonzero(np.all(idx == side // 2, axis=1))[0])
        corner = int(np.flatnonzero(np.all(idx == 0, axis=1))[0])
        eig = np.linalg.eigvalsh(M[[centre, corner]])[:, 0]
        print(f"| {ratio:g} | {counts[centre]} | {counts[corner]} | {eig[0]:.3f} | {eig[1]:.3f} |", flush=True)


def factor(kernel, ratio, c_hg, nu):
    w_hat, _ = dt_spectrum(SPHZone, kernel, ratio, c_hg, nu)
    return float(2.0 / w_hat.max())


def factor_table():
    print("\n## 2. Stable-step factor dt = factor h / c_d (no viscosity)\n")
    print("| kernel | h / s | c_hg | nu = 0 | nu = 0.22 |")
    print("|---|---|---|---|---|")
    rows = [("cubic_spline", 1.0, c) for c in (0.0, 0.5, 1.0, 2.0, 3.0)]
    rows += [("cubic_spline", 1.3, c) for c in (0.0, 0.3, 1.0)]
    rows += [("wendland_c2", 1.0, c) for c in (0.0, 1.0)]
    for kernel, ratio, c in rows:
        print(f"| {kernel} | {ratio:g} | {c:g} | {factor(kernel, ratio, c, 0.0):.3f} "
              f"| {factor(kernel, ratio, c, 0.22):.3f} |", flush=True)
    print("\nThe default viscosity (q1, q2) = (0.06, 1.5) on the step (c_hg = 1, concrete E = 30 GPa, "
          "rho = 2300 kg/m^3), beyond the c_d + |v| denominator:\n")
    print("| h / s | nu | at rest | at 664 m/s |")
    print("|---|---|---|---|")
    for ratio in (1.0, 1.3):
        for nu in (0.0, 0.22):
            mat = build_material(SimpleNamespace(model="elastic", density=RHO, young=E, poisson=nu))
            X = lattice_points([0, 0, 0], [6e-3] * 3, 1e-3)
            n = X.shape[0]
            zv, z0 = (SPHZone.build(X, np.full(n, 1e-9), ratio * 1e-3, "cubic_spline", mat, np.ones(n), 1.0, q)
                      for q in ((0.06, 1.5), (0.0, 0.0)))
            out = []
            for speed in (0.0, 664.0):
                v = np.zeros((n, 3))
                v[0, 0] = speed
                out.append(zv.stable_dt(None, v) / z0.stable_dt(None, v) - 1.0)
            print(f"| {ratio:g} | {nu:g} | {100 * out[0]:+.1f} % | {100 * out[1]:+.1f} % |", flush=True)


def spectrum_facts():
    print("\n## 3. Lattice spectrum and dispersion (cubic spline, h = s)\n")
    for nu in (0.0, 0.22):
        w_top = 2.0 / factor("cubic_spline", 1.0, 0.0, nu)
        lam = nu / ((1 + nu) * (1 - 2 * nu))
        mu = 1 / (2 * (1 + nu))
        # the checkerboard k = (pi, pi, pi) / s: the corrected gradient sees nothing (gamma = 0),
        # only the penalty acts; lattice_dispersion returns w / (c_d k) with E = rho = 1
        kk = np.pi * np.sqrt(3.0)
        cb = lattice_dispersion("cubic_spline", 1.0, 1.0, nu, np.array([kk]), (1.0, 1.0, 1.0))[0]
        w_cb = cb * kk * np.sqrt(lam + 2 * mu)  # in sqrt(c_hg E / rho) / s
        ks = 0.05
        c0 = (1 - lattice_dispersion("cubic_spline", 1.0, 0.0, nu, np.array([ks]))[0]) / ks**2
        c1 = (1 - lattice_dispersion("cubic_spline", 1.0, 1.0, nu, np.array([ks]))[0]) / ks**2
        print(f"- nu = {nu:g}: top of the elastic spectrum (c_hg = 0, free block) {w_top:.3f} c_d / s; "
              f"checkerboard mode with the penalty {w_cb:.3f} sqrt(c_hg E / rho) / s; long-wave phase "
              f"velocity along an axis 1 - {c0:.4f} (ks)^2 for c_hg = 0, 1 - {c1:.4f} (ks)^2 for c_hg = 1.",
              flush=True)


def bar_runs():
    print("\n## 4. Table 1 bar, SPH alone (nu = 0, 36 x 5 x 5 mm, safety 0.9)\n")
    print("`python benchmarks/sph_bar_quick.py --spacing S --kernel K --smoothing R --hourglass C "
          "--viscosity Q1 Q2`; peaks against L/c = 9.968 us and 2L/c = 19.936 us.\n")
    print("| spacing (mm) | kernel | h / s | c_hg | viscosity | t1 error | v1 | t2 error | v2 | dt factor | particles | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    cases = [
        (0.5e-3, "cubic_spline", 1.0, 0.0, (0.0, 0.0)),
        (0.5e-3, "cubic_spline", 1.3, 0.0, (0.0, 0.0)),
        (0.5e-3, "wendland_c2", 1.0, 0.0, (0.0, 0.0)),
        (0.5e-3, "cubic_spline", 1.0, 1.0, (0.0, 0.0)),
        (0.5e-3, "cubic_spline", 1.0, 1.0, (0.06, 0.0)),
        (0.25e-3, "cubic_spline", 1.0, 1.0, (0.0, 0.0)),
        (0.25e-3, "cubic_spline", 1.0, 1.0, (0.06, 0.0)),
    ]
    for s, kernel, ratio, c, q in cases:
        zone, _, _, wall, pk, _, _ = sph_bar_quick.run(s, ratio, kernel, c, q, 0.9)
        (t1, v1), (t2, v2) = pk[:2]
        r1, r2 = sph_bar_quick.T_REF
        print(f"| {s * 1e3:g} | {kernel} | {ratio:g} | {c:g} | {q[0]:g} / {q[1]:g} | {100 * (t1 / r1 - 1):+.3f} % "
              f"| {v1:.4f} | {100 * (t2 / r2 - 1):+.3f} % | {v2:.4f} | {zone.dt_factor:.4f} | {zone.n_particles} "
              f"| {wall:.1f} |", flush=True)


def main():
    t0 = time.perf_counter()
    print("# SPH defaults: stencil, stable step, dispersion, bar timing\n")
    print("Made by `python benchmarks/sph_defaults.py > benchmarks/sph_defaults.md` (the script's docstring "
          "has the set-ups); everything but the wall times is deterministic.\n")
    stencil_table()
    factor_table()
    spectrum_facts()
    bar_runs()
    print(f"\n({time.perf_counter() - t0:.0f} s in all)")


if __name__ == "__main__":
    main()
