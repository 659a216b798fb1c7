"""The impact of the paper's Table 3 against the experiment: benchmarks/impact.md.

Runs decks/slab_impact.yaml (a 15 g, 12.6 mm ogive at 664 m/s into a high-strength concrete
slab, quarter model) at three particle spacings (convergence) and, at one spacing, with each
unknown of the scene moved on its own (sensitivity), and tabulates the depth of penetration and
the front-face crater diameter against the experiment (Zhang et al. 2005, mean of two tests:
31.75 mm and 63.5 mm), with the paper's simulation and the modified NDRC formula beside them,
and the wall time of each run.

    python benchmarks/impact.py                              # everything (about 30 min, 2 cores)
    python benchmarks/impact.py --only convergence
    python benchmarks/impact.py --only sensitivity --spacing 2mm -o /tmp/impact.md

Time it on a quiet machine: the wall times are part of the table. The load average is printed
before and after.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DECK = ROOT / "decks" / "slab_impact.yaml"

EXPERIMENT = {"depth_of_penetration": 31.75e-3, "crater_diameter": 63.5e-3}
PAPER = {"depth_of_penetration": 33.0e-3, "crater_diameter": 61.6e-3}
FREE_REAR = ("constraints=[{symmetry: x, where: {plane: {x: 0}}}, "
             "{symmetry: y, where: {plane: {y: 0}}}]")

#: (label, overrides) of the sensitivity runs; each moves one unknown from the deck's value
SENSITIVITY = [
    ("deck as shipped", []),
    ("tau_c 4 us", ["materials.hsc.delay.tau_c=4 us"]),
    ("tau_c 16 us", ["materials.hsc.delay.tau_c=16 us"]),
    ("delay a = 0.5", ["materials.hsc.delay.a=0.5"]),
    ("delay a = 2", ["materials.hsc.delay.a=2.0"]),
    ("critical damage 0.95", ["materials.hsc.critical_damage=0.95"]),
    ("crater damage threshold 0.9", ["output.crater.damage_threshold=0.9"]),
    ("crater damage threshold 0.5", ["output.crater.damage_threshold=0.5"]),
    ("hourglass 0", ["parts.core.hourglass=0.0"]),
    ("hourglass 0.3", ["parts.core.hourglass=0.3"]),
    ("viscosity off", ["parts.core.viscosity={linear: 0.0, quadratic: 0.0}"]),
    ("viscosity x 2", ["parts.core.viscosity={linear: 0.12, quadratic: 3.0}"]),
    ("crh 2 (length 22.7 mm)", ["parts.projectile.shape={ogive: {diameter: 12.6 mm, crh: 2.0, length: 22.7 mm}}"]),
    ("kappa0 x 1.097 (f_t at the dynamic threshold)",
     ["materials.hsc.kappa0=7.0563e-4", "materials.hsc.Bt=1.0e4", "materials.hsc.Bc=201.420"]),
    ("friction 0.2", ["contacts.0.friction=0.2"]),
    ("rear face free", [FREE_REAR]),
]

SPACINGS = ("2 mm", "1.5 mm", "1 mm")

#: (label, overrides) of the stability runs (benchmarks/stability.md, impact section)
STABILITY = [
    *[(f"{v} m/s, 2 mm, safety 0.9", [f"parts.projectile.velocity=[0, 0, -{v}]"]) for v in (200, 664, 1000, 1500)],
    *[(f"664 m/s, 2 mm, safety {s}", [f"time.safety={s}"]) for s in (0.5, 0.7, 1.0)],
    *[(f"1500 m/s, 2 mm, safety {s}", [f"time.safety={s}", "parts.projectile.velocity=[0, 0, -1500]"])
      for s in (0.5, 1.0)],
]


def ndrc_depth(mass: float, diameter: float, speed: float, fc: float, crh: float) -> tuple[float, float]:
    """Modified NDRC penetration depth (m) and nose factor N (Kennedy 1966; SI form as in Li et al.
    2005, Int. J. Impact Eng. 31, 1-25):

        G = 3.8e-5 N M / (d sqrt(f_c)) (V / d)^1.8,   x/d = 2 sqrt(G) (G <= 1),  G + 1 (G > 1),
        N = 0.72 + 0.25 sqrt(crh - 0.25)  (ogive nose factor).
    """
    nose = 0.72 + 0.25 * math.sqrt(crh - 0.25)
    g = 3.8e-5 * nose * mass / (diameter * math.sqrt(fc)) * (speed / diameter) ** 1.8
    ratio = 2.0 * math.sqrt(g) if g <= 1.0 else g + 1.0
    return ratio * diameter, nose


def run(overrides: list[str], tables: tuple[str, ...] = ()) -> dict:
    """Run the deck with ``overrides`` (no field output); return its summary with the wall time
    and, under ``"tables"``, the columns of each result table named in ``tables`` ("probes",
    "energy": {"probes.time": array, ...})."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck

    t0 = time.perf_counter()
    deck = load_deck(DECK, [*overrides, "output.fields=null"])
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        try:
            summary = run_deck(deck, out, quiet=True)
        except Exception as exc:  # an unstable run is a row of the table, not the end of it
            summary = {"finished": False, "error": f"{type(exc).__name__}: {exc}"}
        summary["tables"] = {}
        for name in tables:
            if (out / f"{name}.csv").exists():
                a = np.genfromtxt(out / f"{name}.csv", delimiter=",", names=True)
                summary["tables"].update({f"{name}.{k}": a[k] for k in a.dtype.names})
        # no result file may hold a NaN or an infinity, whether the run finished or stopped
        summary["non_finite_files"] = sorted(
            f.name for f in out.glob("*.csv")
            if any(w in f.read_text().lower() for w in ("nan", "inf"))) if out.exists() else []
    summary["bench_wall_time"] = time.perf_counter() - t0
    return summary


def row(label: str, s: dict) -> str:
    c = s.get("crater")
    if not c:
        return f"| {label} | — | — | — | — | — | {s['bench_wall_time']:.0f} | {str(s.get('error'))[:80]} |"
    dop, dia = c["depth_of_penetration"], c["crater_diameter"]
    e_dop = (dop - EXPERIMENT["depth_of_penetration"]) / EXPERIMENT["depth_of_penetration"]
    e_dia = (dia - EXPERIMENT["crater_diameter"]) / EXPERIMENT["crater_diameter"]
    energy = s.get("energy", {})
    err = energy.get("max_total_energy_error_over_peak_kinetic", float("nan"))
    return (f"| {label} | {1e3 * dop:.2f} | {100 * e_dop:+.1f} % | {1e3 * dia:.1f} | {100 * e_dia:+.1f} % "
            f"| {c['residual_velocity']:.0f} | {s['bench_wall_time']:.0f} | steps {s.get('steps_taken')}, "
            f"particles {s.get('sizes', {}).get('particles')}, energy error {err:.2g} |")


def stability_row(label: str, s: dict) -> str:
    energy = s.get("energy") or {}
    err = energy.get("max_total_energy_error_over_peak_kinetic", float("nan"))
    ended = "finished" if s.get("finished") else str(s.get("error"))[:160].replace("|", "/")
    dts = [s.get("dt_min"), s.get("dt_max")]
    dop = (s.get("crater") or {}).get("depth_of_penetration", float("nan"))
    nonfinite = ", ".join(s.get("non_finite_files") or []) or "none"
    dt_text = "—" if dts[0] is None else f"{dts[0]:.3g} / {dts[1]:.3g}"
    return (f"| {label} | {bool(s.get('finished'))} | {ended} | {s.get('steps_taken')} | {dt_text} "
            f"| {err:.2g} | {1e3 * dop:.2f} | {nonfinite} | {s['bench_wall_time']:.0f} |")


HEADER = ("| run | DOP (mm) | vs exp. | crater dia. (mm) | vs exp. | residual v (m/s) | wall (s) | notes |\n"
          "|---|---|---|---|---|---|---|---|")


def run_rows(lines: list[str], cases, make_row=None) -> None:
    """Run each (label, overrides) of ``cases``, append its table row to ``lines`` and print it."""
    for label, ov in cases:
        lines.append((make_row or row)(label, run(ov)))
        print(lines[-1], flush=True)


def preamble(title: str, script: str) -> list[str]:
    """The title and the command line with the load average before the runs (NUMBA_NUM_THREADS
    defaults to 2)."""
    os.environ.setdefault("NUMBA_NUM_THREADS", "2")
    load0 = os.getloadavg()
    return [f"# {title}", "",
            f"`python benchmarks/{script} {' '.join(sys.argv[1:])}`; load average before "
            f"{load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, NUMBA_NUM_THREADS="
            f"{os.environ['NUMBA_NUM_THREADS']}.", ""]


def finish(lines: list[str], output: str) -> int:
    """Append the load average after the runs, write ``lines`` to ``output``; exit status 0."""
    load1 = os.getloadavg()
    lines.append(f"Load average after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}.")
    Path(output).write_text("\n".join(lines) + "\n")
    print(f"wrote {output}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", choices=("convergence", "sensitivity", "stability"), default=None)
    ap.add_argument("--spacing", default="2 mm", help="spacing of the sensitivity runs")
    ap.add_argument("-o", "--output", default=str(ROOT / "benchmarks" / "impact.md"))
    args = ap.parse_args(argv)
    only = set(args.only or ("convergence", "sensitivity", "stability"))
    lines = [*preamble("The impact of Table 3 against the experiment", "impact.py"),
             "Experiment (Zhang et al. 2005, mean of 2 tests): depth of penetration 31.75 mm, "
             "front-face crater diameter 63.5 mm. The paper's simulation: 33.0 mm (+3.9 %), 61.6 mm "
             "(-3.0 %).", ""]
    for crh in (2.0, 3.0):
        x, n = ndrc_depth(0.015, 0.0126, 664.0, 115e6, crh)
        lines.append(f"- modified NDRC formula, crh {crh:g} (nose factor N = {n:.3f}): depth of "
                     f"penetration {1e3 * x:.1f} mm ({100 * (x / 31.75e-3 - 1):+.1f} % vs the experiment)")
    lines.append("")
    if "convergence" in only:
        lines += ["## Convergence (the deck as shipped, three spacings)", "", HEADER]
        run_rows(lines, [(f"spacing {sp}", [f"parts.core.spacing={sp}"]) for sp in SPACINGS])
        lines.append("")
    if "sensitivity" in only:
        lines += [f"## Sensitivity (spacing {args.spacing}; one unknown moved at a time)", "", HEADER]
        run_rows(lines, [(label, [f"parts.core.spacing={args.spacing}", *ov]) for label, ov in SENSITIVITY])
        lines.append("")
    if "stability" in only:
        lines += ["## Stability at the extremes (speed, safety; the spacings are the convergence rows)", "",
                  "| run | finished | how it ended | steps | dt min/max (s) | energy error / peak kinetic "
                  "| DOP (mm) | NaN/inf in a CSV | wall (s) |", "|---|---|---|---|---|---|---|---|---|"]
        run_rows(lines, STABILITY, stability_row)
        lines.append("")
    return finish(lines, args.output)


if __name__ == "__main__":
    sys.exit(main())
