"""A single pulse crossing the FE-SPH overlap: reflected and transmitted amplitudes (issue 4).

    python benchmarks/overlap_pulse.py            # the tables: 1:1, 1:2, 1:4 x weights 0.999/0.001, 0.5/0.5
    python benchmarks/overlap_pulse.py --study    # and what the reflection depends on

Tables: the column scene (one element across the section: the test's), then the same with 2 x 2
cubic elements across the section (3D), reduced and fully integrated.

Scene and measures: arlequin/validation/pulse.py (nu = 0 bar of 2 x 2 mm section, 1 mm hexahedra, one
element across the section, FE on [0, 40 mm], SPH on [38, 60 mm], overlap [38, 40 mm], a raised
cosine pulse of c T = 10 mm driven at x = 0; FE probe at 30 mm, SPH probe at 43 mm). Every
coupled run is compared with the FE mesh continued through the bar (same time step) and, in the
table, with the bar in SPH only (same time step). Results in benchmarks/overlap_pulse.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from arlequin.validation.pulse import PulseScene, measure

WEIGHTS = ((0.999, 0.001), (0.5, 0.5))


def layout(pulse_length_mm: int) -> dict:
    """Lengths (m) for a pulse of c T = pulse_length_mm that keep every window clean.

    FE probe at 3 pulse lengths from the driven face, the overlap's near face 0.8 pulse lengths
    beyond it, the SPH probe 3 mm beyond the overlap, the bar ending 2 pulse lengths beyond the
    overlap (for 10 mm: 30, 38-40, 43, 60 mm).
    """
    p = pulse_length_mm
    x_p = 3 * p
    x_fe = x_p + round(0.8 * p) + 2
    return {"pulse_length": p * 1e-3, "x_fe_probe": x_p * 1e-3, "x_fe": x_fe * 1e-3,
            "x_sph_probe": (x_fe + 3) * 1e-3, "x_end": (x_fe + 2 * p) * 1e-3}


def table(title: str, sph_reference: bool = True, **change) -> None:
    """Ratios 1:1, 1:2, 1:4 x the two weights, for the scene changed by ``change``."""
    print(f"\n**{title}**\n")
    print("| ratio | weights sph/fe | R | R centre | tail removed | T | T at x_fe | T / incident "
          "| T / SPH-only | T rms | lateral | dt (ns) | particles | wall coupled / FE / SPH (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    cache: dict = {}
    for ratio in (1, 2, 4):
        for w in WEIGHTS:
            scene = dataclasses.replace(PulseScene(), ratio=ratio, weights=w, **change)
            r = measure(scene, sph_reference=sph_reference, cache=cache)
            m = r.mean
            n_sph = round((scene.x_end - scene.x_fe + scene.overlap) / scene.spacing) * round(scene.section / scene.spacing) ** 2
            wall = " / ".join(f"{r.wall[k]:.1f}" if k in r.wall else "(shared)" for k in ("coupled", "fe", "sph") if sph_reference or k != "sph")
            t_sph = f"{r.T_sph_ref:.2%}" if sph_reference else "-"
            print(f"| 1:{ratio} | {w[0]}/{w[1]} | {m['reflection']:.2%} | {r.centre['reflection']:.2%} "
                  f"| {m['tail']:.2%} | {m['transmission']:.2%} | {r.T_entry:.2%} | {m['T_incident']:.2%} "
                  f"| {t_sph} | {m['T_rms']:.2%} | {r.lateral:.2%} | {r.dt * 1e9:.1f} | {n_sph} | {wall} |", flush=True)


def study() -> None:
    """What the reflection (weights 0.999/0.001, h1 unless said) depends on, one change at a time."""
    print("\n**One change at a time (the column scene, weights 0.999/0.001, coupling h1 unless said)**\n")
    print("| case | ratio | R | R centre | T | T at x_fe | lateral | wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    cases = []
    for ratio in (1, 2, 4):
        cases += [
            ("baseline: h1, length auto = 2 mm (the column's longest element edge)", ratio, {}),
            ("operator l2 (the paper's form)", ratio, {"operator": "l2"}),
            ("h1, length 0.5 mm", ratio, {"length": 0.5e-3}),
            ("h1, length 1 mm (the element length)", ratio, {"length": 1e-3}),
            ("h1, length 4 mm", ratio, {"length": 4e-3}),
            ("1D kinematics (y, z fixed everywhere), h1", ratio, {"lateral": "fixed"}),
            ("1D kinematics (y, z fixed everywhere), l2", ratio, {"lateral": "fixed", "operator": "l2"}),
            ("weights 0.5/0.5, l2", ratio, {"weights": (0.5, 0.5), "operator": "l2"}),
        ]
        if ratio == 1:
            continue
        cases += [
            ("weights 0.9/0.1", ratio, {"weights": (0.9, 0.1)}),
            ("weights 0.5/0.5", ratio, {"weights": (0.5, 0.5)}),
            (f"gauss {ratio} (half the auto rule = 2 mm lateral edge / spacing)", ratio, {"gauss": ratio}),
            (f"gauss {4 * ratio} (twice the auto rule)", ratio, {"gauss": 4 * ratio}),
            ("SPH hourglass 0", ratio, {"sph_hourglass": 0.0}),
            ("SPH hourglass 2", ratio, {"sph_hourglass": 2.0}),
            ("SPH viscosity linear 0.06 (the deck default)", ratio, {"sph_viscosity": (0.06, 1.5)}),
            ("SPH smoothing 1.3", ratio, {"sph_smoothing": 1.3}),
            ("FE hex8_full", ratio, {"fe_element": "hex8_full"}),
            ("overlap 1 element", ratio, {"overlap": 1e-3}),
            ("overlap 4 elements", ratio, {"overlap": 4e-3}),
            ("safety 0.45", ratio, {"safety": 0.45}),
            ("pulse 8 mm", ratio, layout(8)),
            ("pulse 12 mm", ratio, layout(12)),
            ("pulse 20 mm", ratio, layout(20)),
            ("elements 0.5 mm (same 10 mm pulse), overlap 2 elements", ratio, {"element": 0.5e-3, "overlap": 1e-3}),
            ("3D cubes: FE hourglass 0", ratio, {"section_cells": 2, "fe_hourglass": 0.0}),
            ("3D cubes: FE hourglass 0.2", ratio, {"section_cells": 2, "fe_hourglass": 0.2}),
            ("3D cubes: gauss 2 x auto", ratio, {"section_cells": 2, "gauss": 2 * ratio}),
        ]
    base = PulseScene()
    for label, ratio, change in cases:
        scene = dataclasses.replace(base, ratio=ratio, **change)
        t0 = time.perf_counter()
        r = measure(scene)
        print(f"| {label} | 1:{ratio} | {r.reflection:.2%} | {r.centre['reflection']:.2%} | {r.transmission:.2%} "
              f"| {r.T_entry:.2%} | {r.lateral:.2%} | {time.perf_counter() - t0:.1f} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", action="store_true", help="also print what the reflection depends on")
    ap.add_argument("--no-sph-reference", action="store_true", help="skip the SPH-only reference runs")
    args = ap.parse_args()
    t0 = time.perf_counter()
    table("Column: one 1 x 2 x 2 mm element across the section (the test's scene), coupling h1 (the default)",
          sph_reference=not args.no_sph_reference)
    table("Column, coupling l2 (the paper's form)", False, operator="l2")
    table("3D: 2 x 2 cubic elements across the section, hex8_reduced (hourglass 0.05), h1", False, section_cells=2)
    table("3D: 2 x 2 cubic elements across the section, hex8_full, h1", False, section_cells=2, fe_element="hex8_full")
    table("3D: 2 x 2 cubic elements across the section, hex8_full, l2", False, section_cells=2, fe_element="hex8_full",
          operator="l2")
    if args.study:
        study()
    print(f"\ntotal wall time {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
