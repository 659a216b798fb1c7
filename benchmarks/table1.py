"""Our Table 1: the bar with a Gaussian initial velocity, FE only and mixed at 5 refinements.

    python benchmarks/table1.py > benchmarks/table1.md

nu = 0 (the 3D bar then has the exact 1D answer: L/c = 9.968 us, 2L/c = 19.936 us, 1.0 m/s).
Mixed: FE of 1 mm on [0, 25 mm], SPH on [23, 36 mm], overlap [23, 25 mm], weights 0.999/0.001,
SPH spacing 1:1 to 1:5 of the FE size, coupling h1 (the default; each row is followed by the
run with time.subcycling and by the paper's l2 form). Safety 0.9 of the smaller zone limit in
every run.
"""

from __future__ import annotations

import sys

import numpy as np

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
from _runs import extrema, pct, run  # noqa: E402

T1 = 0.036 / np.sqrt(30e9 / 2300.0)
PAPER = {  # paper_tables.yaml, table1: (t1, t2, v1, v2)
    "fe": (10.03e-6, 20.06e-6, 0.999, 0.997),
    1: (10.39e-6, 21.15e-6, 0.894, 0.914), 2: (10.25e-6, 20.53e-6, 0.961, 0.964),
    3: (10.21e-6, 20.37e-6, 0.976, 0.974), 4: (10.20e-6, 20.33e-6, 0.981, 0.977),
    5: (10.19e-6, 20.31e-6, 0.985, 0.979),
}


def row(label, s, paper):
    (t1, v1), (t2, v2) = extrema(s)
    return (f"| {label} | {t1 * 1e6:.3f} ({pct(t1, T1)}) | {t2 * 1e6:.3f} ({pct(t2, 2 * T1)}) | {v1:.4f} | {v2:.4f} "
            f"| {paper[0] * 1e6:.2f} / {paper[1] * 1e6:.2f} / {paper[2]:.3f} / {paper[3]:.3f} "
            f"| {s['sizes']['nodes']} / {s['sizes']['particles']} | {s['steps']} | {s['wall_time']:.1f} |")


def main():
    print("| model | t1 (us) | t2 (us) | v1 (m/s) | v2 (m/s) | paper t1 / t2 / v1 / v2 | nodes / particles | steps | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(f"| analytic | {T1 * 1e6:.3f} | {2 * T1 * 1e6:.3f} | 1 | 1 | 9.97 / 19.94 / 1 / 1 | | | |", flush=True)
    for safety in (0.9, 0.5):
        print(row(f"FE 1 mm, safety {safety}", run("bar_fe.yaml", [f"time.safety={safety}"]), PAPER["fe"]), flush=True)
    for k in range(1, 6):
        s = run("bar_mixed.yaml", [f"parts.bar_sph.spacing={1e-3 / k!r}"])
        print(row(f"mixed 1:{k} (SPH {1 / k:.3g} mm)", s, PAPER[k]), flush=True)
        # per-zone steps: the FE bulk at its own step (time.subcycling, benchmarks/subcycling.md)
        s3 = run("bar_mixed.yaml", [f"parts.bar_sph.spacing={1e-3 / k!r}", "time.subcycling=true"])
        m = s3.get("subcycling", {}).get("substeps", 1)
        print(row(f"mixed 1:{k}, subcycling (m = {m})", s3, PAPER[k]), flush=True)
        # the paper's coupling form, for comparison with the default h1
        s2 = run("bar_mixed.yaml", [f"parts.bar_sph.spacing={1e-3 / k!r}", "couplings.0.operator=l2"])
        print(row(f"mixed 1:{k}, coupling l2 (the paper's form)", s2, PAPER[k]), flush=True)
        # the FE zone alone at the same (SPH-limited) step: the dispersion floor of the FE part
        f = run("bar_fe.yaml", [f"time.dt={s['dt']!r}"])
        print(row(f"FE 1 mm at the dt of mixed 1:{k} ({f['safety']:.2f} x stable)", f, PAPER["fe"]), flush=True)


if __name__ == "__main__":
    main()
