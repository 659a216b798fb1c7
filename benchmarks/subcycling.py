"""Subcycling of the coupled FE zone (time.subcycling): accuracy, balance and stability.

    python benchmarks/subcycling.py > benchmarks/subcycling.md

decks/bar_mixed.yaml (FE 1 mm on [0, 25 mm], SPH on [23, 36 mm], nu = 0; analytic first and
second extrema 9.968 / 19.936 us, 1.0 m/s) at SPH spacings 1:1 to 1:5, without and with
subcycling. m = floor(safety dt_FE / dt) fine steps per coarse FE step; "FE Courant" is the FE
bulk's step over its stable step. The "dt matched" rows lower the fine step to
safety dt_FE / ceil(dt_FE / dt_SPH) (time.dt), so that the FE bulk runs at exactly its own
safety 0.9. Energy error: max |E(t) - E(0)| over the run / peak kinetic energy (leapfrog
measures at the coarse times); momentum: max |p_x(t) - p_x(0)| / p_x(0), and at the end.
"""

from __future__ import annotations

import csv
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _runs import DECKS, extrema, pct  # noqa: E402

T1 = 0.036 / np.sqrt(30e9 / 2300.0)
DT_FE = 1e-3 / math.sqrt(30e9 / 2300.0)  # stable step of the 1 mm cubes (L_e / c_d)


def run(overrides: list[str]) -> dict:
    """Run bar_mixed.yaml with overrides; the summary plus the energy table's momentum figures."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck

    d = load_deck(DECKS / "bar_mixed.yaml", [*overrides, "output.fields=null"])
    with tempfile.TemporaryDirectory() as tmp:
        s = run_deck(d, Path(tmp) / "run", quiet=True)
        with open(Path(tmp) / "run" / "energy.csv") as fh:
            rows = list(csv.DictReader(fh))
    p = np.array([float(r["momentum_x"]) for r in rows])
    s["momentum_max"] = float(np.max(np.abs(p - p[0])) / abs(p[0]))
    s["momentum_end"] = float(abs(p[-1] - p[0]) / abs(p[0]))
    return s


def accuracy_row(label, s):
    ex = extrema(s)
    sc = s["subcycling"]
    m = sc["substeps"]
    courant = m * s["dt"] / DT_FE
    if len(ex) < 2 or not s["finished"]:
        return f"| {label} | {m} | {courant:.2f} | {s['steps']} | unstable: {s.get('error')} | | | | | | | |"
    (t1, v1), (t2, v2) = ex[:2]
    e = s["energy"]["max_total_energy_error_over_peak_kinetic"]
    return (f"| {label} | {m} | {courant:.2f} | {s['steps']} | {t1 * 1e6:.3f} ({pct(t1, T1)}) "
            f"| {t2 * 1e6:.3f} ({pct(t2, 2 * T1)}) | {v1:.4f} | {v2:.4f} | {e:.2e} "
            f"| {s['momentum_max']:.1e} / {s['momentum_end']:.1e} | {s['max_constraint_residual']:.1e} "
            f"| {s['loop_time']:.1f} |")


def main():
    print("## Accuracy, spacing 1:1 to 1:5 (safety 0.9)\n")
    print("| run | m | FE Courant | steps | t1 (us) | t2 (us) | v1 (m/s) | v2 (m/s) | energy err / peak K "
          "| momentum max / end | max residual | loop (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(f"| analytic | | | | {T1 * 1e6:.3f} | {2 * T1 * 1e6:.3f} | 1 | 1 | | | | |", flush=True)
    for k in range(1, 6):
        sp = f"parts.bar_sph.spacing={1e-3 / k!r}"
        off = run([sp])
        print(accuracy_row(f"1:{k}, no subcycling", off), flush=True)
        print(accuracy_row(f"1:{k}, subcycling", run([sp, "time.subcycling=true"])), flush=True)
        ratio = DT_FE / off["dt_stable"]
        mm = math.ceil(ratio * (1 - 1e-9))
        if mm > 1:
            dt = float(0.9 * DT_FE / mm)
            print(accuracy_row(f"1:{k}, subcycling, dt matched", run([sp, "time.subcycling=true", f"time.dt={dt!r}"])),
                  flush=True)
    print("\n## Stability with subcycling (22 us, and 220 us)\n")
    print("| run | m | FE Courant | steps | t1 (us) | t2 (us) | v1 (m/s) | v2 (m/s) | energy err / peak K "
          "| momentum max / end | max residual | loop (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for safety in (0.9, 1.0):
        for k in (1, 2, 5):
            s = run([f"parts.bar_sph.spacing={1e-3 / k!r}", "time.subcycling=true", f"time.safety={safety}"])
            print(accuracy_row(f"1:{k}, safety {safety}", s), flush=True)
    for k in (2, 3):
        s = run([f"parts.bar_sph.spacing={1e-3 / k!r}", "time.subcycling=true", "time.end=220e-6"])
        print(accuracy_row(f"1:{k}, 220 us", s), flush=True)


def scan():
    """Ratios m = 2 .. 8 at 1:2, 66 us: fine step dt = 0.98 dt_FE / m, coarse FE Courant 0.98."""
    print("\n## Ratio scan at 1:2, 66 us: time.dt = 0.98 dt_FE / m\n")
    print("| run | m | FE Courant | steps | t1 (us) | t2 (us) | v1 (m/s) | v2 (m/s) | energy err / peak K "
          "| momentum max / end | max residual | loop (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for m in (2, 4, 6, 8):
        s = run(["parts.bar_sph.spacing=5e-4", "time.subcycling=true", "time.end=66e-6",
                 "time.safety=0.98", f"time.dt={float(0.98 * DT_FE / m)!r}"])
        print(accuracy_row(f"1:2, safety 0.98, m = {m}", s), flush=True)


def fe_only():
    """The FE bar alone (bar_fe.yaml, 36 mm) with an artificial small-step patch, dT = 0.9 dt_FE.

    Isolates the two-rate scheme from the coupling: the "overlap" elements are those with a
    centroid in [lo, hi] mm, S and E_small are built around them as for a coupling.
    """
    from arlequin.analysis.extrema import find_extrema
    from arlequin.deck import load_deck
    from arlequin.model.builder import build_model
    from arlequin.results.recorder import probe_value
    from arlequin.stepping.solver import Observer
    from arlequin.stepping.solver import run as solve
    from arlequin.stepping.subcycling import Subcycle

    class Obs(Observer):
        def __init__(self):
            self.t, self.y, self.e, self.k = [], [], [], []

        def sample(self, step, t, model, bal, dt, last=False):
            self.t.append(t)
            self.y.append(probe_value(model.probes[0], model.zones[0], dt))
            self.e.append(bal.total)
            self.k.append(bal.kinetic)

    print("\n## FE bar alone with a small-step patch (no coupling), coarse step 0.9 dt_FE\n")
    print("| patch (mm) | m | fine Courant | t1 | t2 | v1 | v2 | energy err / peak K |")
    print("|---|---|---|---|---|---|---|---|")
    for m, lo, hi in ((1, 0, 0), (3, 0, 0), (3, 23, 25), (3, 10, 12), (5, 23, 25)):
        model = build_model(load_deck(DECKS / "bar_fe.yaml", [f"time.dt={float(0.9 * DT_FE / m)!r}", "output.fields=null"]))
        z = model.zones[0]
        if hi > lo:
            c = z.physics.element_centroids()[:, 0] * 1e3
            z.subcycle = Subcycle.build(z, np.flatnonzero((c > lo) & (c < hi)), np.zeros(0, dtype=np.int64), m)
            model.substeps = m
            model.n_steps = -(-model.n_steps // m) * m
        obs = Obs()
        solve(model, obs)
        (e1, e2) = find_extrema(np.array(obs.t), np.array(obs.y), 2)
        err = np.max(np.abs(np.array(obs.e) - obs.e[0])) / max(obs.k)
        patch = f"[{lo}, {hi}]" if hi > lo else "none (single rate)"
        print(f"| {patch} | {m if hi > lo else 1} | {0.9 / m:.2f} | {pct(e1.time, T1)} | {pct(e2.time, 2 * T1)} "
              f"| {e1.value:.4f} | {e2.value:.4f} | {err:.2e} |", flush=True)


if __name__ == "__main__":
    if sys.argv[1:] == ["--scan"]:
        scan()
    elif sys.argv[1:] == ["--fe-only"]:
        fe_only()
    else:
        main()
        scan()
        fe_only()
