"""What the FB hourglass control costs a bent beam, and how close the FE stable step is to the limit.

    python benchmarks/fe_hourglass.py > benchmarks/fe_hourglass.md

1. Clamped 36 x 5 x 5 mm beam (E = 30 GPa), static and linear (the tangent stiffness at u = 0,
   by central differences of f_int, exact for the cubic SVK forces), a tip load spread over the
   free face with the consistent (area) shares; the deflection is the load-weighted mean of the
   tip face's transverse displacements. Sections of n x n elements, 36 n / 5 (rounded) along the
   beam; against Timoshenko's P L^3 / (3 E I) + P L / (k G A), k = 10 (1 + nu) / (12 + 11 nu).
2. The critical step 2 / omega_max (eigenvalues of M^-1 K, lumped masses, free 6 x 4 x 4 cubes)
   over :meth:`arlequin.fe.zone.FEZone.stable_dt` (L_e / c_d).
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import scipy.linalg as sla

from arlequin.fe.mesh import box_mesh
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material

E, RHO = 30e9, 2300.0
L, B = 36e-3, 5e-3


def material(nu):
    return build_material(SimpleNamespace(model="elastic", density=RHO, young=E, poisson=nu))


def stiffness(zone, eps):
    """Dense tangent stiffness at u = 0, (3 nn, 3 nn), by central differences."""
    nd = zone.X.size
    K = np.empty((nd, nd))
    u = np.zeros_like(zone.X)
    fp, fm = np.empty_like(u), np.empty_like(u)
    for col in range(nd):
        u.flat[col] = eps
        zone.internal_forces(u, None, 0.0, fp)
        u.flat[col] = -eps
        zone.internal_forces(u, None, 0.0, fm)
        u.flat[col] = 0.0
        K[:, col] = (fp - fm).ravel() / (2 * eps)
    return 0.5 * (K + K.T)


def face_shares(X, on_face, axes):
    """Consistent shares of a uniform traction over a structured face (the bilinear tributary areas)."""
    w = np.ones(X.shape[0])
    for a in axes:
        c = X[:, a]
        lo, hi = c[on_face].min(), c[on_face].max()
        w *= np.where(np.isclose(c, lo) | np.isclose(c, hi), 0.5, 1.0)
    w[~on_face] = 0.0
    return w / w.sum()


def tip_deflection(n, element, c_hg, nu):
    cells = (int(round(L / B * n)), n, n)
    X, conn = box_mesh([0, 0, 0], [L, B, B], cells)
    zone = FEZone.build(X, conn, element, material(nu), None, c_hg)
    K = stiffness(zone, 1e-9)
    fixed = np.isclose(X[:, 0], 0.0)
    tip = np.isclose(X[:, 0], L)
    share = face_shares(X, tip, (1, 2))
    f = np.zeros_like(X)
    f[:, 2] = -share  # P = 1 N along -z
    free = np.repeat(~fixed, 3)
    u = np.zeros(X.size)
    u[free] = sla.solve(K[np.ix_(free, free)], f.ravel()[free], assume_a="sym")
    return float(-(share * u.reshape(-1, 3)[:, 2]).sum())


def timoshenko(nu):
    inertia = B**4 / 12
    shear = 10 * (1 + nu) / (12 + 11 * nu)
    G = E / (2 * (1 + nu))
    return L**3 / (3 * E * inertia) + L / (shear * G * B * B)


def critical_ratio(element, c_hg, nu):
    X, conn = box_mesh([0, 0, 0], [6e-3, 4e-3, 4e-3], (6, 4, 4))
    zone = FEZone.build(X, conn, element, material(nu), None, c_hg)
    K = stiffness(zone, 1e-9)
    minv = 1.0 / np.sqrt(np.repeat(zone.lumped_mass(), 3))
    w2 = sla.eigvalsh(minv[:, None] * K * minv[None, :])
    return 2.0 / np.sqrt(w2.max()) / zone.stable_dt(None, None)


def main():
    t0 = time.perf_counter()
    print("# FE hourglass control and stable step\n")
    print("Made by `python benchmarks/fe_hourglass.py > benchmarks/fe_hourglass.md` (the script's docstring")
    print("has the set-up). The figures are deterministic.\n")
    print("## Clamped beam under a tip load: deflection against the hourglass coefficient\n")
    print("Tip deflection (hex8_reduced) relative to c_hg = 1e-4, and against Timoshenko.\n")
    print("| nu | section | elements along | c_hg = 0.05 vs 1e-4 | c_hg = 0.01 vs 1e-4 | c_hg = 1e-3 vs 1e-4 "
          "| c_hg = 1e-4 vs Timoshenko | hex8_full vs Timoshenko |")
    print("|---|---|---|---|---|---|---|---|")
    for nu in (0.0, 0.22):
        ref = timoshenko(nu)
        for n in (2, 3, 5):
            d = {c: tip_deflection(n, "hex8_reduced", c, nu) for c in (0.05, 0.01, 1e-3, 1e-4)}
            full = tip_deflection(n, "hex8_full", 0.0, nu)
            low = d[1e-4]
            print(f"| {nu:g} | {n} x {n} | {int(round(L / B * n))} | {100 * (d[0.05] / low - 1):+.2f} % "
                  f"| {100 * (d[0.01] / low - 1):+.2f} % | {100 * (d[1e-3] / low - 1):+.3f} % "
                  f"| {100 * (low / ref - 1):+.2f} % | {100 * (full / ref - 1):+.2f} % |", flush=True)
    print("\n## Critical step over the stable-step estimate L_e / c_d (free 6 x 4 x 4 cubes)\n")
    print("| nu | hex8_reduced, c_hg = 0.05 | hex8_reduced, c_hg = 0 | hex8_full |")
    print("|---|---|---|---|")
    for nu in (0.0, 0.22, 0.3, 0.45):
        r = (critical_ratio("hex8_reduced", 0.05, nu), critical_ratio("hex8_reduced", 0.0, nu),
             critical_ratio("hex8_full", 0.0, nu))
        print(f"| {nu:g} | {r[0]:.4f} | {r[1]:.4f} | {r[2]:.4f} |", flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
