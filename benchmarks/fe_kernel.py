"""FE zone speed: microseconds per element and explicit step, every element, 1 and 2 threads.

A minimal central-difference loop on the zone API (kick, drift, internal forces, a = -f/m) on a
100 x 20 x 20 box of 1 mm concrete cubes (40 000 elements), with an initial Gaussian velocity
pulse so that the stresses are not zero. Each figure is the median (and min-max spread) of
``--runs`` timed runs of ``--steps`` steps, after a warm-up that compiles the kernels.

    python benchmarks/fe_kernel.py [--cells 100 20 20] [--steps 50] [--runs 7] [--no-whole-step]

``tet4`` runs the same box with every cube split in 6 tetrahedra (240 000 elements on the
default mesh): its row gives the time per tetrahedron-step and, in the last column, per cube
(6 tetrahedra), the figure to set beside a hexahedron's. The load average is printed first: on a
shared machine compare only rows of the same run.

The ``whole step`` rows run benchmarks/decks/fe_box.yaml (the same mesh and pulse, hex8_reduced)
through ``arlequin run`` in a fresh process: the solver's whole step per element, energy balance
sampled every 1 us and the centre probe every 0.1 us, beside the kernel loop above.

Targets (METHOD/ARCHITECTURE issue): hex8_reduced <= 0.15 us per element-step on 2 threads,
hex8_full <= 1 us on 1 thread.
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import numba
import numpy as np
from _whole_step import whole_step

from arlequin.fe.mesh import box_mesh
from arlequin.fe.tet4 import box_tetrahedra
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material


@numba.njit(cache=True, parallel=True)
def kick_drift(dt, a, v, u):
    """v += dt a; u += dt v (per node, no temporaries)."""
    for n in numba.prange(u.shape[0]):
        for i in range(3):
            v[n, i] += dt * a[n, i]
            u[n, i] += dt * v[n, i]


@numba.njit(cache=True, parallel=True)
def accelerations(f, neg_inv_m, a):
    """a = -f / m."""
    for n in numba.prange(f.shape[0]):
        for i in range(3):
            a[n, i] = f[n, i] * neg_inv_m[n]


def explicit_loop(zone: FEZone, n_steps: int, dt: float, u, v, a, f, neg_inv_m) -> None:
    """n_steps of central differences: v += dt a; u += dt v; f = f_int(u); a = -f / m."""
    for _ in range(n_steps):
        kick_drift(dt, a, v, u)
        zone.internal_forces(u, v, dt, f)
        accelerations(f, neg_inv_m, a)


def bench(element: str, cells, n_steps: int, runs: int, threads: int) -> tuple[float, float, float]:
    numba.set_num_threads(threads)
    mat = build_material(SimpleNamespace(model="elastic", density=2300.0, young=30e9, poisson=0.22))
    h = 1e-3
    X, conn = box_mesh([0, 0, 0], np.asarray(cells) * h, cells)
    if element == "tet4":
        conn = box_tetrahedra(conn)
    zone = FEZone.build(X, conn, element, mat, None, 0.05)
    neg_inv_m = -1.0 / zone.lumped_mass()
    dt = 0.9 * zone.stable_dt()
    xm = 0.5 * cells[0] * h
    times = []
    for r in range(runs + 1):
        u = np.zeros_like(X)
        v = np.zeros_like(X)
        v[:, 0] = np.exp(-0.025 * ((X[:, 0] - xm) * 1e3) ** 2)
        a = np.zeros_like(X)
        f = np.zeros_like(X)
        t0 = time.perf_counter()
        explicit_loop(zone, n_steps if r else 2, dt, u, v, a, f, neg_inv_m)
        t1 = time.perf_counter()
        if r:  # run 0 is the warm-up (compilation, first touch)
            times.append((t1 - t0) / (n_steps * zone.n_elements) * 1e6)
    t = np.array(times)
    return float(np.median(t)), float(t.min()), float(t.max())


#: overrides that sample the energy balance and the probe at every step (the deck's default)
EVERY_STEP = ("output.energy.every=null", "output.probes.0.every=null")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--cells", type=int, nargs=3, default=[100, 20, 20])
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--runs", type=int, default=7)
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--elements", nargs="+", default=["hex8_reduced", "hex8_full", "tet4"])
    p.add_argument("--whole-step", action=argparse.BooleanOptionalAction, default=True,
                   help="also time the whole step through `arlequin run` (hex8_reduced deck)")
    p.add_argument("--whole-runs", type=int, default=5)
    args = p.parse_args()
    ne = int(np.prod(args.cells))
    import os

    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (1, 5, 15 min)")
    print(f"mesh {args.cells} = {ne} cubes, {args.steps} steps x {args.runs} runs")
    print(f"{'element':14s} {'threads':>7s} {'median us/el-step':>18s} {'min':>8s} {'max':>8s} {'us/cube-step':>13s}")
    for element in args.elements:
        for th in args.threads:
            if th > numba.config.NUMBA_NUM_THREADS:
                continue
            med, lo, hi = bench(element, args.cells, args.steps, args.runs, th)
            per_cube = med * (6 if element == "tet4" else 1)
            print(f"{element:14s} {th:7d} {med:18.4f} {lo:8.4f} {hi:8.4f} {per_cube:13.4f}")
    if args.whole_step and args.cells == [100, 20, 20]:
        # the same mesh and pulse through `arlequin run` (benchmarks/decks/fe_box.yaml): the
        # whole step of the solver (kick-drift, forces, accelerations, work, balance, probes)
        for label, sets in (("outputs every 1 us", ()), ("outputs every step", EVERY_STEP)):
            for th in args.threads:
                med, lo, hi, phases = whole_step("fe_box.yaml", th, args.whole_runs, "elements", sets)
                print(f"{'whole step':14s} {th:7d} {med:18.4f} {lo:8.4f} {hi:8.4f}   (arlequin run "
                      f"benchmarks/decks/fe_box.yaml, {label}; ms per step: "
                      + ", ".join(f"{k} {v * 1e3:.3f}" for k, v in phases.items()) + ")")


if __name__ == "__main__":
    main()
