"""tet4 against hex8 on the same problems, three resolutions each: writes benchmarks/tet.md.

    python benchmarks/tet.py [-o benchmarks/tet.md] [--out /tmp/arlequin_tet] [--only bar|beam_linear|beam|steel]
                             [--reuse]

The tet4 zone (arlequin/fe/tet_kernels.py: 4-node tetrahedra with the nodally averaged volume
change of Bonet & Burton 1998) runs each problem on the same box mesh as the hexahedra, every
cube split in 6 tetrahedra (``parts.<fe>.element=tet4``: the same nodes, 6 x the elements):

1. **bar** (decks/bar_fe.yaml, Table 1's FE problem): the two extrema of the centre velocity
   against the exact 1D answer (9.968 us and 19.936 us, 1.0 m/s; nu = 0).
2. **beam_linear** (decks/beam_linear_fe.yaml, 3 N): first bending frequency and static tip
   deflection from the step response (arlequin.validation.beam.first_period_and_static) against
   the converged solid (2226 Hz, 30.13 um: benchmarks/beam.md) and Timoshenko.
3. **beam** (decks/beam_fe.yaml, 3000 N, Table 2): the maxima of the first two excursions
   against the converged FE reference of benchmarks/beam.md (20 x 20 x 144 hex8_reduced:
   168.1 us, 30.444 mm, 553.2 us, 30.198 mm).
4. **steel**: a steel cantilever 50 x 5 x 5 mm (E 200 GPa, nu 0.3, 7850 kg/m^3, neo-Hookean at
   small strain), 10 N dead step force at the tip, L/d = 10: static tip deflection and first
   frequency against Euler-Bernoulli and Timoshenko.

Each run is in this process (numba's default threads), without field output; the wall time is
the run's own (summary.json ``wall_time``), compiled kernels excluded (one warm-up run first).
Results go under ``--out``; ``--reuse`` reads them again instead of running.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from arlequin.validation.beam import (  # noqa: E402
    cantilever_static_tip,
    euler_bernoulli_cantilever_frequency,
    first_period_and_static,
    lobe_maxima,
    timoshenko_cantilever_frequency,
)

DECKS = ROOT / "decks"
RESOLUTIONS = {  # problem -> three box meshes (cells along x, y, z)
    "bar": ([18, 3, 3], [36, 5, 5], [72, 10, 10]),
    "beam_linear": ([18, 3, 3], [36, 5, 5], [72, 10, 10]),
    # the finest 3000 N and steel meshes are coarser than the linear beam's: the session's time on
    # a loaded machine (the tet4 72 x 10 x 10 beam at 3000 N is about 5e8 tetrahedron-steps)
    "beam": ([18, 3, 3], [36, 5, 5], [54, 7, 7]),
    "steel": ([20, 2, 2], [40, 4, 4], [60, 6, 6]),
}
#: the hexahedron each problem's deck uses (the steel beam: the linear beam's)
HEX = {"bar": "hex8_reduced", "beam_linear": "hex8_full", "beam": "hex8_full", "steel": "hex8_full"}
DECK = {"bar": "bar_fe.yaml", "beam_linear": "beam_linear_fe.yaml", "beam": "beam_fe.yaml",
        "steel": "beam_linear_fe.yaml"}
PART = {"bar": "bar", "beam_linear": "beam", "beam": "beam", "steel": "beam"}
STEEL = dict(L=50e-3, b=5e-3, d=5e-3, E=200e9, nu=0.3, rho=7850.0, F=10.0)
STEEL_SET = ["materials.concrete.young=200 GPa", "materials.concrete.poisson=0.3",
             "materials.concrete.density=7850", "parts.beam.mesh.box.max=[50 mm, 5 mm, 5 mm]",
             "loads.0.force=[0, 0, 10 N]", "loads.0.where={plane: {x: 50 mm}}",
             "output.probes.0.point=[50 mm, 2.5 mm, 2.5 mm]", "time.end=800 us"]
BEAM_LIN = dict(L=36e-3, b=5e-3, d=5e-3, E=30e9, nu=0.22, rho=2300.0, F=3.0)
BEAM_LIN_CONVERGED = (2226.0, 30.13e-6)  # Hz, m: benchmarks/beam.md (Richardson of hex8_reduced)
BEAM_CONVERGED = ((168.1e-6, 30.444e-3), (553.2e-6, 30.198e-3))  # benchmarks/beam.md, 20x20x144


def overrides(problem: str, element: str, cells) -> list[str]:
    part = PART[problem]
    out = [f"parts.{part}.element={element}", f"parts.{part}.mesh.box.cells=[{cells[0]},{cells[1]},{cells[2]}]",
           "output.fields=null"]
    return (STEEL_SET if problem == "steel" else []) + out


def run_case(problem: str, element: str, cells, out: Path, reuse: bool, run: bool = True) -> dict | None:
    """The run's summary (with ``t``, ``u``: the first probe's history), from ``out`` or run;
    None when ``run`` is False and ``out`` does not hold it."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck

    folder = out / f"{problem}_{element}_{'x'.join(map(str, cells))}"
    if not (folder / "summary.json").exists() and not run:
        return None
    if not (reuse and (folder / "summary.json").exists()):
        deck = load_deck(DECKS / DECK[problem], overrides(problem, element, cells))
        run_deck(deck, folder, quiet=True)
    s = json.loads((folder / "summary.json").read_text())
    table = np.genfromtxt(folder / "probes.csv", delimiter=",", names=True)
    s["t"], s["u"] = table["time"], table[table.dtype.names[1]]
    return s


def _pct(x, ref):
    return f"{100 * (x / ref - 1):+.2f} %"


def _mesh(problem, element, cells, s):
    ne = s["sizes"]["elements"]
    return f"| {element} | {cells[0]}x{cells[1]}x{cells[2]} | {s['sizes']['nodes']} | {ne} | {s['steps']}"


def bar_table(runs) -> list[str]:
    lines = ["| element | cells | nodes | elements | steps | t1 (us) | err | v1 (m/s) | err | t2 (us) | err | "
             "v2 (m/s) | err | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (element, cells), s in runs:
        ex = [(r["time"], r["value"]) for r in s["extrema"] if r["probe"] == "centre"]
        cells_txt = []
        for k, t_ref in enumerate((9.968e-6, 19.936e-6)):
            t, v = ex[k] if k < len(ex) else (np.nan, np.nan)
            cells_txt += [f"{t*1e6:.3f}", _pct(t, t_ref), f"{v:.4f}", _pct(v, 1.0)]
        lines.append(f"{_mesh('bar', element, cells, s)} | {' | '.join(cells_txt)} | {s['wall_time']:.1f} |")
    return lines


def linear_table(runs, g, converged) -> list[str]:
    f_t = timoshenko_cantilever_frequency(g["L"], g["b"], g["d"], g["E"], g["nu"], g["rho"])
    f_eb = euler_bernoulli_cantilever_frequency(g["L"], g["b"], g["d"], g["E"], g["rho"])
    w_t = cantilever_static_tip(g["F"], g["L"], g["b"], g["d"], g["E"], g["nu"])
    w_eb = cantilever_static_tip(g["F"], g["L"], g["b"], g["d"], g["E"], g["nu"], shear=False)
    lines = [f"Beam theory: Euler-Bernoulli {f_eb:.1f} Hz, {w_eb*1e6:.3f} um; Timoshenko {f_t:.1f} Hz, "
             f"{w_t*1e6:.3f} um" + (f"; converged solid {converged[0]:.0f} Hz, {converged[1]*1e6:.2f} um." if converged
                                    else "."), "",
             "| element | cells | nodes | elements | steps | f1 (Hz) | vs Timoshenko | static tip (um) | vs Timoshenko | "
             "vs Euler-Bernoulli | " + ("vs converged (f1, static) | " if converged else "") + "wall (s) |",
             "|---|---|---|---|---|---|---|---|---|---|" + ("---|" if converged else "") + "---|"]
    for (element, cells), s in runs:
        if not s.get("finished"):
            lines.append(f"{_mesh('', element, cells, s)} | **did not finish**: {str(s.get('error'))[:100]} |")
            continue
        fit = first_period_and_static(s["t"], s["u"])
        vs = f" {_pct(fit.frequency, converged[0])}, {_pct(fit.static, converged[1])} |" if converged else ""
        lines.append(f"{_mesh('', element, cells, s)} | {fit.frequency:.1f} | {_pct(fit.frequency, f_t)} | "
                     f"{fit.static*1e6:.3f} | {_pct(fit.static, w_t)} | {_pct(fit.static, w_eb)} |{vs} "
                     f"{s['wall_time']:.1f} |")
    return lines


def beam_table(runs) -> list[str]:
    (t1r, u1r), (t2r, u2r) = BEAM_CONVERGED
    lines = ["| element | cells | nodes | elements | steps | t1 (us) | u1 (mm) | t2 (us) | u2 (mm) | "
             "vs converged (t1, u1, t2, u2) | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (element, cells), s in runs:
        if not s.get("finished"):
            lines.append(f"{_mesh('', element, cells, s)} | **did not finish**: {str(s.get('error'))[:100]} |")
            continue
        lob = lobe_maxima(s["t"], s["u"], 2)
        if len(lob) < 2:
            lines.append(f"{_mesh('', element, cells, s)} | fewer than two excursions | | | | | {s['wall_time']:.1f} |")
            continue
        a, b = lob[:2]
        vs = ", ".join(_pct(x, r) for x, r in ((a.time, t1r), (a.value, u1r), (b.time, t2r), (b.value, u2r)))
        lines.append(f"{_mesh('', element, cells, s)} | {a.time*1e6:.1f} | {a.value*1e3:.3f} | {b.time*1e6:.1f} | "
                     f"{b.value*1e3:.3f} | {vs} | {s['wall_time']:.1f} |")
    return lines


TITLES = {
    "bar": ("Table 1 bar (decks/bar_fe.yaml)", "Centre velocity extrema against the exact 1D answer."),
    "beam_linear": ("Table 2 beam, linear (decks/beam_linear_fe.yaml, 3 N)",
                    "First frequency and static tip deflection from the step response."),
    "beam": ("Table 2 beam, large deflection (decks/beam_fe.yaml, 3000 N)",
             "Maxima of the first two tip excursions against the converged FE reference of beam.md."),
    "steel": ("Steel cantilever 50 x 5 x 5 mm, 10 N (beam_linear_fe.yaml with steel, L/d = 10)",
              "Static tip deflection and first frequency against beam theory."),
}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=str(ROOT / "benchmarks" / "tet.md"))
    ap.add_argument("--out", default="/tmp/arlequin_tet")
    ap.add_argument("--only", nargs="*", choices=list(RESOLUTIONS), default=list(RESOLUTIONS))
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--no-run", action="store_true", help="only read the results there are (a row each that is missing)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import numba

    load0, t0 = os.getloadavg(), time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    if not args.no_run:
        run_case("bar", "tet4", [6, 2, 2], out / "warmup", False)  # compile outside the timings
        run_case("bar", "hex8_full", [6, 2, 2], out / "warmup", False)
    sections, missing = [], []
    for problem in args.only:
        runs = []
        for cells in RESOLUTIONS[problem]:
            for element in (HEX[problem], "tet4"):
                print(problem, element, cells, flush=True)
                s = run_case(problem, element, cells, out, args.reuse or args.no_run, not args.no_run)
                if s is not None:
                    runs.append(((element, cells), s))
                else:
                    missing.append(f"{problem} {element} {'x'.join(map(str, cells))}")
        title, what = TITLES[problem]
        if problem == "bar":
            body = bar_table(runs)
        elif problem == "beam_linear":
            body = linear_table(runs, BEAM_LIN, BEAM_LIN_CONVERGED)
        elif problem == "steel":
            body = linear_table(runs, STEEL, None)
        else:
            body = beam_table(runs)
        sections.append("\n".join([f"## {title}", "", what, "", *body, ""]))
    load1 = os.getloadavg()
    head = [
        "# tet4 against hex8 (written by benchmarks/tet.py)", "",
        f"Run {t0}, numba threads {numba.get_num_threads()}, load average (1, 5, 15 min) "
        f"{load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f} at the start and {load1[0]:.2f} {load1[1]:.2f} "
        f"{load1[2]:.2f} at the end: a shared machine, so wall times compare only within this file.", "",
        "Every tet4 mesh is the hexahedral mesh of the same row with each cube split in 6 tetrahedra "
        "(Kuhn; the same nodes, 6 x the elements). tet4 is the nodally averaged volume change element "
        "(Bonet & Burton 1998) handed to the material as F-bar (docs/method.md). The tet4 stable step "
        "is the smallest altitude over the wave speed (0.71 x the cube's edge on these meshes).", "",
    ]
    if args.reuse or args.no_run:
        head += ["Rows already in the result folder were read back, not run again (--reuse): their wall "
                 "times are those of the earlier call that ran them (in this file's case the same "
                 "session, 1 thread, load 11-14; the hex8_full 72x10x10 linear beam was run again "
                 "after a first run that shared the machine with a test suite).", ""]
    if missing:
        head += [f"Not run (the session's time ran out): {', '.join(missing)}.", ""]
    Path(args.output).write_text("\n".join(head + sections))
    print("wrote", args.output)


if __name__ == "__main__":
    main()
