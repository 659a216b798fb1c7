"""The beam of Table 2: runs the cantilever cases and prints the tables of benchmarks/beam.md.

    python benchmarks/beam.py [--cases NAME ...] [--out DIR] [--threads N] [--reuse] [--list]

Each case is one ``arlequin run DECK -o DIR/NAME -q --set ...`` in a subprocess (so that its wall
time and thread count are its own); ``--reuse`` reads the result folders of an earlier call
instead of running again. Tables (markdown):

1. the 3000 N extremum table: the maxima of the first two excursions of the tip displacement
   (:func:`arlequin.beam_analysis.lobe_maxima`), against the paper's Table 2 and against the
   converged FE reference, with the energy balance (work of the dead load included) and the
   hourglass share;
2. the linear (3 N) check: first bending frequency and static tip deflection from the step
   response (:func:`arlequin.beam_analysis.first_period_and_static`) against Timoshenko.

Results are written under ``--out`` (default /tmp/arlequin_beam), never into the repository.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from arlequin.validation.beam import (  # noqa: E402
    Lobe,
    cantilever_static_tip,
    euler_bernoulli_cantilever_frequency,
    first_period_and_static,
    lobe_maxima,
    timoshenko_cantilever_frequency,
)

NOFIELDS = ["output.fields=null"]
#: the 1:2 mixed model: spacing 0.5 mm, the lattice shifted by half its spacing as in the decks
SPH2 = ["parts.clamp_sph.spacing=0.5 mm", "parts.clamp_sph.region.box.min=[-0.25 mm, 0, 0]",
        "parts.clamp_sph.region.box.max=[11.75 mm, 5 mm, 5 mm]", "parts.beam_fe.mesh.box.min=[9.75 mm, 0, 0]",
        "couplings.0.overlap.box.min=[9.75 mm, 0, 0]", "couplings.0.overlap.box.max=[11.75 mm, 5 mm, 5 mm]"]
#: the brief's literal geometry: SPH on [0, 12 mm], FE on [10, 36 mm], overlap [10, 12 mm]; the clamp
#: is then a box selection of the first particle layer, which lies at x = s/2 (see beam.md)
_LIT = ["parts.clamp_sph.region.box.min=[0, 0, 0]", "parts.clamp_sph.region.box.max=[12 mm, 5 mm, 5 mm]",
        "parts.beam_fe.mesh.box.min=[10 mm, 0, 0]", "couplings.0.overlap.box.min=[10 mm, 0, 0]",
        "couplings.0.overlap.box.max=[12 mm, 5 mm, 5 mm]"]
SPH4_LITERAL = _LIT + ["constraints.0.where={box: {min: [0, 0, 0], max: [0.25 mm, 5 mm, 5 mm]}}"]
SPH2_LITERAL = _LIT + ["parts.clamp_sph.spacing=0.5 mm",
                       "constraints.0.where={box: {min: [0, 0, 0], max: [0.5 mm, 5 mm, 5 mm]}}"]
#: the earlier material: St Venant-Kirchhoff (the decks now use the compressible neo-Hookean law)
SVK = ["materials.concrete.model=elastic"]
_R5 = ["parts.beam.element=hex8_reduced", "parts.beam.mesh.box.cells=[36,5,5]"]
_R10 = ["parts.beam.element=hex8_reduced", "parts.beam.mesh.box.cells=[72,10,10]"]
_R20 = ["parts.beam.element=hex8_reduced", "parts.beam.mesh.box.cells=[144,20,20]"]
_F10 = ["parts.beam.mesh.box.cells=[144,10,10]"]
#: case name -> (deck, overrides, label). The 3000 N cases first, then the linear ones; ``svk_`` cases
#: rerun the earlier St Venant-Kirchhoff results (beam.md keeps their table).
CASES = {
    "fe5_full": ("beam_fe.yaml", [], "FE 5x5 hex8_full, 72 along x (beam_fe.yaml)"),
    "fe5_reduced": ("beam_fe.yaml", _R5, "FE 5x5 hex8_reduced, 36 along x"),
    "fe10_full": ("beam_fe.yaml", _F10, "FE 10x10 hex8_full, 144 along x"),
    "fe10_reduced": ("beam_fe.yaml", _R10, "FE 10x10 hex8_reduced, 72 along x"),
    "fe20_reduced": ("beam_fe.yaml", _R20, "FE 20x20 hex8_reduced, 144 along x (converged reference)"),
    "mixed_1to2": ("beam_mixed.yaml", SPH2, "mixed, SPH 10x10 (1:2) + FE 5x5"),
    "mixed_1to2_hg0": ("beam_mixed.yaml", SPH2 + ["parts.clamp_sph.hourglass=0"],
                       "mixed 1:2, SPH hourglass off (c_hg = 0)"),
    "mixed_1to2_hg05": ("beam_mixed.yaml", SPH2 + ["parts.clamp_sph.hourglass=0.5"],
                        "mixed 1:2, SPH hourglass c_hg = 0.5"),
    "mixed_1to2_hg2": ("beam_mixed.yaml", SPH2 + ["parts.clamp_sph.hourglass=2"],
                       "mixed 1:2, SPH hourglass c_hg = 2"),
    "mixed_1to4": ("beam_mixed.yaml", [], "mixed, SPH 20x20 (1:4) + FE 5x5 (beam_mixed.yaml)"),
    "mixed_1to2_l2": ("beam_mixed.yaml", SPH2 + ["couplings.0.operator=l2"],
                      "mixed 1:2, coupling l2 (the paper's form)"),
    "mixed_1to4_l2": ("beam_mixed.yaml", ["couplings.0.operator=l2"],
                      "mixed 1:4, coupling l2 (the paper's form)"),
    "fe5_full_safety09": ("beam_fe.yaml", ["time.safety=0.9"], "FE 5x5 hex8_full, 72 along x, safety 0.9"),
    "fe10_reduced_safety09": ("beam_fe.yaml", _R10 + ["time.safety=0.9"], "FE 10x10 hex8_reduced, 72 along x, safety 0.9"),
    "fe5_full_safety075": ("beam_fe.yaml", ["time.safety=0.75"], "FE 5x5 hex8_full, 72 along x, safety 0.75"),
    "fe10_reduced_safety075": ("beam_fe.yaml", _R10 + ["time.safety=0.75"],
                               "FE 10x10 hex8_reduced, 72 along x, safety 0.75"),
    "svk_fe5_full": ("beam_fe.yaml", SVK, "SVK: FE 5x5 hex8_full, 72 along x"),
    "svk_fe10_full": ("beam_fe.yaml", SVK + _F10, "SVK: FE 10x10 hex8_full, 144 along x"),
    "svk_fe20_reduced": ("beam_fe.yaml", SVK + _R20, "SVK: FE 20x20 hex8_reduced, 144 along x"),
    "svk_mixed_1to2": ("beam_mixed.yaml", SVK + SPH2, "SVK: mixed, SPH 10x10 (1:2) + FE 5x5"),
    "svk_mixed_1to4": ("beam_mixed.yaml", SVK, "SVK: mixed, SPH 20x20 (1:4) + FE 5x5"),
    "lin_fe5_full": ("beam_linear_fe.yaml", [], "FE 5x5 hex8_full, 72 along x (beam_linear_fe.yaml)"),
    "lin_fe5_reduced": ("beam_linear_fe.yaml", _R5, "FE 5x5 hex8_reduced, 36 along x"),
    "lin_fe10_reduced": ("beam_linear_fe.yaml", _R10, "FE 10x10 hex8_reduced, 72 along x"),
    "lin_fe20_reduced": ("beam_linear_fe.yaml", _R20, "FE 20x20 hex8_reduced, 144 along x"),
    "lin_mixed_1to2": ("beam_linear_mixed.yaml", SPH2, "mixed, SPH 10x10 (1:2) + FE 5x5"),
    "lin_mixed_1to2_hg0": ("beam_linear_mixed.yaml", SPH2 + ["parts.clamp_sph.hourglass=0"],
                           "mixed 1:2, SPH hourglass off (c_hg = 0)"),
    "lin_mixed_1to2_literal": ("beam_linear_mixed.yaml", SPH2_LITERAL,
                               "mixed 1:2, SPH on [0, 12], clamp on the first layer (x = 0.25 mm)"),
    "lin_mixed_1to4": ("beam_linear_mixed.yaml", [], "mixed, SPH 20x20 (1:4) + FE 5x5 (beam_linear_mixed.yaml)"),
    "lin_svk_mixed_1to4": ("beam_linear_mixed.yaml", SVK, "SVK: mixed, SPH 20x20 (1:4) + FE 5x5"),
    "lin_mixed_1to4_literal": ("beam_linear_mixed.yaml", SPH4_LITERAL,
                               "mixed 1:4, SPH on [0, 12], clamp on the first layer (x = 0.125 mm)"),
}
#: the converged reference at 3000 N: the 20 x 20 run itself (neo-Hookean holds there); the
#: Richardson extrapolation (second order, mesh ratio 2) of the pair (coarse, fine) of hex8_reduced
#: meshes says how far that run is from its own limit
REFERENCE_RUN = "fe20_reduced"
REFERENCE = ("fe10_reduced", "fe20_reduced")
LIN_REFERENCE = ("lin_fe10_reduced", "lin_fe20_reduced")
PAPER = {"FE 5x5": ((166.6e-6, 22.91e-3), (489.4e-6, 23.14e-3)),
         "mixed 5x5 + SPH 20x20": ((168.1e-6, 22.82e-3), (496.9e-6, 22.83e-3))}
GEOM = dict(L=36e-3, b=5e-3, d=5e-3, E=30e9, nu=0.22, rho=2300.0)


def command(name: str, out: Path) -> list[str]:
    deck, overrides, _ = CASES[name]
    cmd = ["arlequin", "run", f"decks/{deck}", "-o", str(out / name), "-q"]
    for o in NOFIELDS + overrides:
        cmd += ["--set", o]
    return cmd


def shell_line(name: str, out: Path, threads: int) -> str:
    parts = [f"NUMBA_NUM_THREADS={threads}"]
    for c in command(name, out):
        parts.append(f"'{c}'" if any(ch in c for ch in " [],") else c)
    return " ".join(parts)


def run_case(name: str, out: Path, threads: int) -> None:
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    t0 = time.perf_counter()
    proc = subprocess.run(command(name, out), cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    (out / name).mkdir(parents=True, exist_ok=True)
    (out / name / "process.json").write_text(json.dumps(
        {"command": shell_line(name, out, threads), "returncode": proc.returncode, "process_wall_s": wall,
         "threads": threads, "stdout": proc.stdout, "stderr": proc.stderr}, indent=1))
    print(f"[{name}] rc={proc.returncode} {wall:.1f} s", file=sys.stderr)


def _table(path: Path) -> dict:
    with open(path) as fh:
        rows = list(csv.reader(fh))
    head, data = rows[0], np.array(rows[1:], dtype=float)
    return {h: data[:, i] for i, h in enumerate(head)}


def load_case(name: str, out: Path) -> dict | None:
    d = out / name
    if not (d / "summary.json").exists():
        return None
    s = json.loads((d / "summary.json").read_text())
    proc = json.loads((d / "process.json").read_text()) if (d / "process.json").exists() else {}
    p = _table(d / "probes.csv")
    e = _table(d / "energy.csv")
    return {"summary": s, "process": proc, "t": p["time"], "u": p["tip"], "energy": e}


def energy_checks(e: dict) -> dict:
    """Balance error over the largest external work; hourglass share of the internal energy."""
    w = float(np.max(np.abs(e["external_work"])))
    err = float(np.max(np.abs(e["total"] - e["total"][0]))) / w if w > 0 else float("nan")
    U = e["internal"]
    big = U > 0.01 * U.max()
    hg = float(np.max(e["hourglass"][big] / U[big])) if np.any(big) else 0.0
    return {"balance": err, "hourglass_max": hg, "hourglass_final": float(e["hourglass"][-1] / max(U[-1], 1e-300)),
            "viscous": float(np.max(np.abs(e["viscous"]))) / w if w > 0 else float("nan")}


def _finished_lobes(name: str, out: Path) -> list[Lobe]:
    c = load_case(name, out)
    return lobe_maxima(c["t"], c["u"], 2) if c is not None and c["summary"].get("finished") else []


def _rel(a: list[Lobe], b: list[Lobe]) -> str:
    """Relative differences (t1, u1, t2, u2) of lobes ``a`` against lobes ``b``."""
    if len(a) < 2 or len(b) < 2:
        return ""
    return ", ".join(f"{x:+.2%}" for k in range(2) for x in (a[k].time / b[k].time - 1, a[k].value / b[k].value - 1))


def nonlinear_table(out: Path, names: list[str]) -> str:
    ref_lobes = _finished_lobes(REFERENCE_RUN, out)
    lc, lf = (_finished_lobes(n, out) for n in REFERENCE)
    rich = [Lobe(k + 1, f.time + (f.time - c.time) / 3, f.value + (f.value - c.value) / 3, 0.0, 0.0)
            for k, (c, f) in enumerate(zip(lc, lf))]
    lines = ["| model | t1 (us) | u1 (mm) | t2 (us) | u2 (mm) | vs converged (t1, u1, t2, u2) | "
             "mixed vs FE 5x5 (t1, u1, t2, u2) | energy balance | max E_hg / E_int | steps | wall (s) | threads |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, ((t1, u1), (t2, u2)) in PAPER.items():
        lines.append(f"| paper {label} | {t1*1e6:.1f} | {u1*1e3:.2f} | {t2*1e6:.1f} | {u2*1e3:.2f} | | | | | | | |")
    if len(rich) == 2:
        a, b = rich
        lines.append(f"| Richardson estimate ({REFERENCE[0]} -> {REFERENCE[1]}) | {a.time*1e6:.1f} | "
                     f"{a.value*1e3:.3f} | {b.time*1e6:.1f} | {b.value*1e3:.3f} | {_rel(rich, ref_lobes)} | | | | | | |")
    for name in names:
        c = load_case(name, out)
        if c is None:
            lines.append(f"| {CASES[name][2]} | not run | | | | | | | | | | |")
            continue
        s = c["summary"]
        if not s.get("finished"):
            err = s.get("error", "") or ""
            lines.append(f"| {CASES[name][2]} | **unstable**: {err[:err.find(';')] if ';' in err else err[:120]} | "
                         f"| | | | | | | {s['steps']} | | |")
            continue
        lob = lobe_maxima(c["t"], c["u"], 2)
        cells = []
        for k in range(2):
            cells += ([f"{lob[k].time*1e6:.1f}", f"{lob[k].value*1e3:.3f}"] if k < len(lob) else ["-", "-"])
        svk = name.startswith("svk_")
        vs_ref = "" if svk else _rel(lob, ref_lobes)
        base = _finished_lobes("svk_fe5_full" if svk else "fe5_full", out)
        vs_fe = _rel(lob, base) if "mixed" in name else ""
        ec = energy_checks(c["energy"])
        wall = c["process"].get("process_wall_s", s.get("wall_time", float("nan")))
        lines.append(f"| {CASES[name][2]} | {' | '.join(cells)} | {vs_ref} | {vs_fe} | {ec['balance']:.2e} | "
                     f"{ec['hourglass_max']:.2e} | {s['steps']} | {wall:.0f} | {c['process'].get('threads', '?')} |")
    return "\n".join(lines)


def linear_table(out: Path, names: list[str]) -> str:
    g = GEOM
    f_t = timoshenko_cantilever_frequency(g["L"], g["b"], g["d"], g["E"], g["nu"], g["rho"])
    f_eb = euler_bernoulli_cantilever_frequency(g["L"], g["b"], g["d"], g["E"], g["rho"])
    w_t = cantilever_static_tip(3.0, g["L"], g["b"], g["d"], g["E"], g["nu"])
    w_eb = cantilever_static_tip(3.0, g["L"], g["b"], g["d"], g["E"], g["nu"], shear=False)
    fits = {}
    for name in set(names) | set(LIN_REFERENCE):
        c = load_case(name, out)
        if c is not None and c["summary"].get("finished"):
            fits[name] = first_period_and_static(c["t"], c["u"])
    ref = None
    if all(n in fits for n in LIN_REFERENCE):
        c, f = (fits[n] for n in LIN_REFERENCE)
        ref = (f.frequency + (f.frequency - c.frequency) / 3, f.static + (f.static - c.static) / 3)
    lines = [f"Beam theory: Euler-Bernoulli {f_eb:.1f} Hz, {w_eb*1e6:.2f} um; "
             f"Timoshenko {f_t:.1f} Hz, {w_t*1e6:.2f} um.", "",
             "| model | f1 (Hz) | vs Timoshenko | static tip (um) | vs Timoshenko | vs converged (f1, static) | "
             "fit window (periods) | f2 (Hz) | steps | wall (s) | threads |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    if ref is not None:
        lines.append(f"| converged estimate (Richardson, {LIN_REFERENCE[0]} -> {LIN_REFERENCE[1]}) | {ref[0]:.1f} | "
                     f"{ref[0]/f_t-1:+.2%} | {ref[1]*1e6:.3f} | {ref[1]/w_t-1:+.2%} | | | | | | |")
    for name in names:
        c = load_case(name, out)
        if c is None:
            lines.append(f"| {CASES[name][2]} | not run | | | | | | | | | |")
            continue
        s = c["summary"]
        if not s.get("finished"):
            lines.append(f"| {CASES[name][2]} | **unstable** | | | | | | | | | |")
            continue
        fit = fits[name]
        wall = c["process"].get("process_wall_s", s.get("wall_time", float("nan")))
        vs = f"{fit.frequency/ref[0]-1:+.2%}, {fit.static/ref[1]-1:+.2%}" if ref is not None else ""
        lines.append(f"| {CASES[name][2]} | {fit.frequency:.1f} | {fit.frequency/f_t-1:+.2%} | "
                     f"{fit.static*1e6:.3f} | {fit.static/w_t-1:+.2%} | {vs} | {fit.periods_in_window:.2f} | "
                     f"{fit.second_frequency:.0f} | {s['steps']} | {wall:.0f} | {c['process'].get('threads', '?')} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="*", default=None, help="case names (default: all)")
    ap.add_argument("--out", default="/tmp/arlequin_beam")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reuse", action="store_true", help="only read existing result folders")
    ap.add_argument("--list", action="store_true", help="print the case commands and exit")
    args = ap.parse_args(argv)
    out = Path(args.out)
    names = args.cases or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        ap.error(f"unknown cases {unknown}; known: {list(CASES)}")
    if args.list:
        for n in names:
            print(f"{n}: {shell_line(n, out, args.threads)}")
        return
    if not args.reuse:
        out.mkdir(parents=True, exist_ok=True)
        for n in names:
            run_case(n, out, args.threads)
    # with --reuse: every case that has a result folder under --out
    done = [n for n in CASES if (n in names) if not args.reuse or (out / n / "summary.json").exists()]
    nl = [n for n in done if not n.startswith("lin_")]
    lin = [n for n in done if n.startswith("lin_")]
    print("## 3000 N: tip displacement maxima (first two excursions)\n")
    print(nonlinear_table(out, nl))
    print("\n## 3 N: linear check against beam theory\n")
    print(linear_table(out, lin))


if __name__ == "__main__":
    main()
