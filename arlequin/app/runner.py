"""Run a deck end to end: build the model, open the writers, step, write the tables.

The one place that joins the deck, the model, the solver and the writers.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from arlequin import __version__
from arlequin.analysis.crater import compare_crater, depth_below_face, measure_crater
from arlequin.analysis.extrema import find_extrema
from arlequin.app.cost import record_cost
from arlequin.deck import DeckError
from arlequin.model.builder import build_model
from arlequin.results.fields import Block, FieldWriter
from arlequin.results.recorder import ENERGY_COLUMNS, Recorder
from arlequin.results.summary import write_summary
from arlequin.results.tables import CSVTable, write_crater_csv, write_extrema_csv
from arlequin.stepping.solver import Instability, run


def default_output_dir(deck) -> Path:
    stem = Path(deck.path).stem if deck.path is not None else "deck"
    return Path("results") / stem


def _blocks(model, variables):
    blocks = []
    for z in model.zones:
        var = {}
        for name in variables:
            if name in ("displacement", "velocity", "acceleration"):
                var[name] = ("node", 3)
            elif name == "stress":
                var[name] = ("cell", 6) if z.kind == "fe" else ("node", 6)
            elif name == "damage":
                var[name] = ("cell", 1) if z.kind == "fe" else ("node", 1)
        if z.kind == "fe":
            blocks.append(Block(z.name, "hexahedron", z.X, z.physics.conn, var))
        else:
            blocks.append(Block(z.name, "points", z.X, None, var))
    return blocks


def _progress_bar(model, quiet: bool):
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=model.n_steps, unit="step", desc="arlequin", dynamic_ncols=True, leave=True)
    state = {"last": 0}

    def update(step, t):
        if step - state["last"] >= 50 or step == model.n_steps:
            bar.update(step - state["last"])
            state["last"] = step
            bar.set_postfix_str(f"t = {t * 1e6:.3f} us")

    return update, bar.close


def run_deck(deck, out_dir: Path | None = None, quiet: bool = False) -> dict:
    """Run ``deck`` and write every result file into ``out_dir``; return the summary dict.

    Raises DeckError (before anything is written) for a deck that cannot be built.
    """
    wall0 = time.perf_counter()
    model = build_model(deck)
    if deck.output.crater is not None:
        _check_crater_face(deck, model)
    build_time = time.perf_counter() - wall0
    out = Path(out_dir) if out_dir is not None else default_output_dir(deck)
    out.mkdir(parents=True, exist_ok=True)
    settings = deck.effective_settings()
    summary = {
        "version": __version__,
        "deck": str(deck.path) if deck.path is not None else None,
        "deck_sha256": deck.sha256,
        "deck_text": deck.text,
        "overrides": list(deck.overrides),
        "settings": settings,
        "python": platform.python_version(),
        "sizes": model.sizes(),
        "couplings": [
            {"name": c.name, "operator": c.operator.operator, "length": c.operator.length,
             "gauss": c.operator.gauss_order, "multipliers": int(c.operator.n_multipliers),
             "element_size": c.operator.element_size, "particle_spacing": c.operator.particle_spacing}
            for c in model.couplings
        ],
        "dt": model.dt,
        "dt_stable": model.dt_stable,
        "safety": model.dt / model.dt_stable,
        "steps": model.n_steps,
        "subcycling": model.subcycling(),
        "finished": False,
        "warnings": list(model.warnings),
    }
    write_summary(out / "summary.json", summary)
    metadata = {"deck": deck.text, "settings": json.dumps(settings), "version": __version__}
    fields_spec = deck.output.fields
    fields = None
    if fields_spec is not None:
        expected = int(model.n_steps * model.dt // fields_spec.every) + 2
        fields = FieldWriter(out, _blocks(model, fields_spec.variables), metadata, expected_frames=expected)
    probes_table = CSVTable(out / "probes.csv", ["time", *[p.name for p in model.probes]]) if model.probes else None
    energy_table = CSVTable(out / "energy.csv", ENERGY_COLUMNS)
    recorder = Recorder(
        model, probes_table, energy_table, fields,
        fields_spec.every if fields_spec is not None else 0.0,
        fields_spec.variables if fields_spec is not None else [],
        probe_every=min((p.every for p in deck.output.probes if p.every is not None), default=0.0),
        energy_every=(deck.output.energy.every or 0.0) if deck.output.energy is not None else 0.0,
    )
    progress, close_bar = _progress_bar(model, quiet)
    error = None
    t0 = time.perf_counter()
    stats = {"phases": {}}
    try:
        # BLAS threads (numpy dot products in the energies and probes) spin after each call and
        # take the cores from the numba kernels: one BLAS thread during the loop made the SPH
        # force step 1.8 x faster on 2 cores
        with threadpool_limits(limits=1, user_api="blas"):
            stats = run(model, recorder, progress)
    except Instability as err:
        error = err
    finally:
        close_bar()
        for w in (fields, probes_table, energy_table):
            if w is not None:
                w.close()
    loop_time = time.perf_counter() - t0

    extrema_rows = []
    times, values = recorder.history()
    counts = {e.probe: e.count for e in deck.output.extrema}
    for j, p in enumerate(model.probes):
        if p.name in counts and times.size:
            for ex in find_extrema(times, values[:, j], counts[p.name]):
                extrema_rows.append({"probe": p.name, "n": ex.n, "kind": ex.kind, "time": ex.time, "value": ex.value})
    write_extrema_csv(out / "extrema.csv", extrema_rows)
    crater = None
    if deck.output.crater is not None:
        figures = crater_figures(deck.output.crater, model, recorder)
        crater = {**figures.as_dict(), "method": figures.method()}
        write_crater_csv(out / "crater.csv", crater, crater["method"])

    scale = max(recorder.peak_kinetic, 1e-300)
    summary.update(
        {
            "finished": error is None,
            "error": None if error is None else error.diagnosis,
            "wall_time": time.perf_counter() - wall0,
            "wall_time_phases": {"build": build_time, **stats.get("phases", {})},
            "loop_time": loop_time,
            "steps_per_second": model.n_steps / loop_time if loop_time > 0 else None,
            "extrema": extrema_rows,
            "energy": {
                "peak_kinetic": recorder.peak_kinetic,
                "max_total_energy_error": recorder.max_energy_error,
                "max_total_energy_error_over_peak_kinetic": recorder.max_energy_error / scale,
                "kinetic_measure": "leapfrog product 1/2 v^{n-1/2} . m v^{n+1/2}",
            },
            "max_constraint_residual": recorder.max_residual,
            "field_frames": recorder.frames,
            "rigid": rigid_summary(model, recorder),
            "contacts": [{"name": c.name, "peak_force": c.peak_force, "final_energy": c.energy,
                          "final_penetrating_particles": c.count} for c in model.contacts],
            "crater": crater,
        }
    )
    write_summary(out / "summary.json", summary)
    record_cost(out / "summary.json", deck, model, summary)  # predicted vs measured wall time
    summary["_output_dir"] = str(out)
    summary["_history"] = (times, values)
    return summary


def rigid_summary(model, recorder) -> dict:
    """Each rigid body at the end of the run: velocity v^n (m/s), tip displacement (m) and the
    tip's advance along its nose direction (m, final and deepest), with the body's modelled mass."""
    out = {}
    for z in model.zones:
        if z.kind != "rigid":
            continue
        v = z.v[0] + 0.5 * model.dt * z.a[0]
        axis = z.physics.axis
        out[z.name] = {
            "mass": float(z.mass[0]), "full_mass": z.physics.full_mass,
            "final_velocity": [float(c) for c in v], "final_speed": float(np.linalg.norm(v)),
            "final_velocity_along_axis": float(v @ axis),
            "tip_displacement": [float(c) for c in z.u[0]],
            "tip_advance": float(z.u[0] @ axis),
            "max_tip_advance": recorder.rigid_depth.get(z.name, float(z.u[0] @ axis)),
        }
    return out


def _check_crater_face(deck, model) -> None:
    """Refuse an ``output.crater.face`` plane with no target particle within its band."""
    spec = deck.output.crater
    target = next(z for z in model.zones if z.name == spec.target)
    plane = spec.face.plane
    band = spec.face.tolerance or target.physics.spacing
    if not np.any(np.abs(depth_below_face(target.X, plane.index, plane.position, 1)) <= band):
        raise DeckError([deck.issue("output.crater.face", plane.position,
                                    f"no particle of {spec.target} lies within {band:.4g} m of this plane "
                                    "(the struck face, reference configuration)")])


def crater_figures(spec, model, recorder):
    """The crater measures (arlequin/analysis/crater.py) of a finished run for ``output.crater`` ``spec``.

    The face is ``spec.face.plane`` (reference configuration); its outward normal points away
    from the target's particle centroid. The deepest nose-tip position along that normal comes
    from the recorder's per-component extremes of the tip displacement (exact for a translating
    body). The velocity is v^n = v^{n-1/2} + dt/2 a^n along the nose axis.
    """
    zones = {z.name: z for z in model.zones}
    target, body = zones[spec.target], zones[spec.projectile]
    plane = spec.face.plane
    k, c = plane.index, plane.position
    outward = -1 if float(np.mean(target.X[:, k])) > c else 1
    if outward == 1:
        tip = body.X[0, k] + recorder.rigid_u_min.get(body.name, body.u[0])[k]
    else:
        tip = body.X[0, k] + recorder.rigid_u_max.get(body.name, body.u[0])[k]
    v = body.v[0] + 0.5 * model.dt * body.a[0]
    sph = target.physics
    return measure_crater(
        target.X, target.u, sph.damage(), sph.spacing, k, c, outward, float(tip),
        float(v @ body.physics.axis), spec.damage_threshold, spec.face.tolerance,
    )


def compare_reference(deck, extrema_rows: list[dict]) -> list[dict]:
    """Rows comparing each reference extremum with the run's; ``ok`` False for a miss."""
    rows = []
    ref = deck.reference
    if ref is None or ref.extrema is None:
        return rows
    for probe, entries in ref.extrema.items():
        got = [r for r in extrema_rows if r["probe"] == probe]
        for i, entry in enumerate(entries):
            row = {"probe": probe, "n": i + 1, "ref_time": entry.time, "ref_value": entry.value}
            if i < len(got):
                dt_rel = (got[i]["time"] - entry.time) / entry.time
                dv_rel = (got[i]["value"] - entry.value) / abs(entry.value)
                row.update(time=got[i]["time"], value=got[i]["value"], err_time=dt_rel, err_value=dv_rel,
                           ok=abs(dt_rel) <= entry.rtol_time and abs(dv_rel) <= entry.rtol_value)
            else:
                row.update(time=np.nan, value=np.nan, err_time=np.nan, err_value=np.nan, ok=False)
            rows.append(row)
    return rows


def compare_crater_reference(deck, crater: dict | None) -> list[dict]:
    """Rows comparing ``reference.crater`` with the run's crater figures (none without one)."""
    ref = deck.reference
    if ref is None or ref.crater is None:
        return []
    return compare_crater(crater, ref.crater)
