"""Speed of the SPH zone: microseconds per particle-step, whole central-difference step included.

    python benchmarks/sph_kernel.py [--nx 40 --ny 40 --nz 25] [--steps 50] [--runs 7]
                                    [--threads 1,2] [--smoothing 1.0] [--kernel cubic_spline]

A 40 x 40 x 25 lattice (40,000 particles, 1 mm spacing, concrete, St Venant-Kirchhoff) with
hourglass control and artificial viscosity on, a small random initial velocity so that every
branch runs. Each run times ``--steps`` steps of: kick, drift, internal forces (deformation pass,
material, force pass), accelerations. Prints the median and the spread (min-max) of the runs for
each thread count, and the mean neighbour count.
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import numba
import numpy as np
from _whole_step import whole_step

from arlequin.materials import build_material
from arlequin.sph.particles import lattice_points
from arlequin.sph.zone import DEFAULT_HOURGLASS, DEFAULT_VISCOSITY, SPHZone


def make_zone(nx, ny, nz, spacing, smoothing, kernel):
    X = lattice_points([0, 0, 0], [nx * spacing, ny * spacing, nz * spacing], spacing)
    mat = build_material(SimpleNamespace(model="elastic", density=2300.0, young=30e9, poisson=0.22))
    n = X.shape[0]
    return SPHZone.build(
        X, np.full(n, spacing**3), smoothing * spacing, kernel, mat, np.ones(n),
        DEFAULT_HOURGLASS, DEFAULT_VISCOSITY,
    )  # fmt: skip


def run_steps(zone, u, v, a, f, dt, steps):
    """Central differences: v += dt a; u += dt v; f_int(u, v); a = -f_int / m."""
    minv = (1.0 / zone.mass)[:, None]
    for _ in range(steps):
        v += dt * a
        u += dt * v
        zone.internal_forces(u, v, dt, f)
        np.multiply(f, -minv, out=a)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=40)
    ap.add_argument("--ny", type=int, default=40)
    ap.add_argument("--nz", type=int, default=25)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--smoothing", type=float, default=1.0)
    ap.add_argument("--kernel", default="cubic_spline")
    ap.add_argument("--whole-step", action=argparse.BooleanOptionalAction, default=True,
                    help="also time the whole step through `arlequin run` (benchmarks/decks/sph_box.yaml)")
    ap.add_argument("--whole-runs", type=int, default=5)
    args = ap.parse_args(argv)
    s = 1e-3
    t0 = time.perf_counter()
    zone = make_zone(args.nx, args.ny, args.nz, s, args.smoothing, args.kernel)
    t_build = time.perf_counter() - t0
    n = zone.n_particles
    rng = np.random.default_rng(0)
    v0 = rng.normal(scale=1.0, size=(n, 3))
    dt = 0.5 * zone.h / zone.sound_speed
    print(f"particles {n}, mean neighbours {zone.neighbour_counts().mean():.2f}, "
          f"kernel {args.kernel}, h/s {args.smoothing}, hourglass {zone.hourglass}, "
          f"viscosity {zone.viscosity}, build {t_build:.2f} s (incl. compile/cache load)")  # fmt: skip
    for nt in [int(t) for t in args.threads.split(",")]:
        if nt > numba.config.NUMBA_NUM_THREADS:
            print(
                f"threads {nt}: not available (NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS})"
            )
            continue
        numba.set_num_threads(nt)
        u = np.zeros((n, 3))
        v = v0.copy()
        a = np.zeros((n, 3))
        f = np.zeros((n, 3))
        run_steps(zone, u, v, a, f, dt, 3)  # warm-up
        per = []
        for _ in range(args.runs):
            t0 = time.perf_counter()
            run_steps(zone, u, v, a, f, dt, args.steps)
            per.append((time.perf_counter() - t0) / (args.steps * n) * 1e6)
        per = np.array(per)
        print(f"threads {nt}: {np.median(per):.3f} us per particle-step "
              f"(median of {args.runs} runs of {args.steps} steps; min {per.min():.3f}, "
              f"max {per.max():.3f})")  # fmt: skip
    if args.whole_step and (args.nx, args.ny, args.nz) == (40, 40, 25) and args.kernel == "cubic_spline":
        # the same lattice through `arlequin run` (benchmarks/decks/sph_box.yaml): the whole step
        every_step = ("output.energy.every=null", "output.probes.0.every=null")
        for label, sets in (("outputs every 1 us", ()), ("outputs every step", every_step)):
            for nt in [int(t) for t in args.threads.split(",")]:
                med, lo, hi, phases = whole_step("sph_box.yaml", nt, args.whole_runs, "particles", sets)
                print(f"threads {nt}: whole step {med:.3f} us per particle-step (arlequin run "
                      f"benchmarks/decks/sph_box.yaml, {label}, median of {args.whole_runs}; "
                      f"min {lo:.3f}, max {hi:.3f}; ms per step: "
                      + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in phases.items()) + ")")


if __name__ == "__main__":
    main()
