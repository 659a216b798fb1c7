"""Run a deck end to end: build the model, open the writers, step, write the tables.

The one place that joins the deck, the model, the solver and the writers; the figures it
reports come from :mod:`arlequin.app.measures`. The runner knows nothing of the cost estimate
(:mod:`arlequin.app.estimate`, whose calibration runs decks through :func:`run_deck`): a caller
that wants the estimate in ``summary.json`` passes ``after=record_cost``, as the command line does.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from arlequin import __version__
from arlequin.app.measures import (
    check_crater_face,
    contact_summary,
    crater_row,
    extrema_rows,
    rigid_summary,
)
from arlequin.model.builder import build_model
from arlequin.results.fields import FieldWriter
from arlequin.results.recorder import ENERGY_COLUMNS, Recorder, field_blocks
from arlequin.results.summary import write_summary
from arlequin.results.tables import CSVTable, write_crater_csv, write_extrema_csv
from arlequin.stepping.solver import Instability, run


def default_output_dir(deck) -> Path:
    stem = Path(deck.path).stem if deck.path is not None else "deck"
    return Path("results") / stem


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


def run_deck(deck, out_dir: Path | None = None, quiet: bool = False, after=None) -> dict:
    """Run ``deck`` and write every result file into ``out_dir``; return the summary dict.

    ``after(summary_path, deck, model, summary)``, when given, is called once ``summary.json``
    holds the finished run, to add to the record (the command line passes
    :func:`arlequin.app.estimate.record_cost`). The returned dict also carries ``_output_dir``
    and ``_history`` (probe times (m,) and values (m, n_probes)), which are not written.
    Raises DeckError (before anything is written) for a deck that cannot be built.
    """
    wall0 = time.perf_counter()
    model = build_model(deck)
    if deck.output.crater is not None:
        check_crater_face(deck, model)
    build_time = time.perf_counter() - wall0
    out = Path(out_dir) if out_dir is not None else default_output_dir(deck)
    out.mkdir(parents=True, exist_ok=True)
    summary = _opening_summary(deck, model)
    write_summary(out / "summary.json", summary)
    writers = _open_writers(deck, model, out, summary["settings"])
    recorder = _recorder(deck, model, writers)
    stats, error, loop_time = _step(model, recorder, writers, quiet)
    times, values = recorder.history()
    rows, crater = _write_tables(deck, model, recorder, times, values, out)
    summary.update(_closing_summary(model, recorder, stats, error, rows, crater,
                                    wall_time=time.perf_counter() - wall0, build_time=build_time,
                                    loop_time=loop_time))
    write_summary(out / "summary.json", summary)
    if after is not None:
        after(out / "summary.json", deck, model, summary)
    summary["_output_dir"] = str(out)
    summary["_history"] = (times, values)
    return summary


def _opening_summary(deck, model) -> dict:
    """What ``summary.json`` says before the first step: the deck, sizes, step, ``finished`` False."""
    return {
        "version": __version__,
        "deck": str(deck.path) if deck.path is not None else None,
        "deck_sha256": deck.sha256,
        "deck_text": deck.text,
        "overrides": list(deck.overrides),
        "settings": deck.effective_settings(),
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


def _open_writers(deck, model, out: Path, settings: dict) -> tuple:
    """(fields.h5 writer or None, probes.csv table or None, energy.csv table); ``settings``, the
    deck's effective settings, go into the fields file's metadata."""
    metadata = {"deck": deck.text, "settings": json.dumps(settings), "version": __version__}
    spec = deck.output.fields
    fields = None
    if spec is not None:
        expected = int(model.n_steps * model.dt // spec.every) + 2
        fields = FieldWriter(out, field_blocks(model, spec.variables), metadata, expected_frames=expected)
    probes_table = CSVTable(out / "probes.csv", ["time", *[p.name for p in model.probes]]) if model.probes else None
    energy_table = CSVTable(out / "energy.csv", ENERGY_COLUMNS)
    return fields, probes_table, energy_table


def _recorder(deck, model, writers) -> Recorder:
    """The solver's observer, sampling into ``writers`` on the deck's output schedules."""
    fields, probes_table, energy_table = writers
    spec = deck.output.fields
    return Recorder(
        model, probes_table, energy_table, fields,
        spec.every if spec is not None else 0.0,
        spec.variables if spec is not None else [],
        probe_every=min((p.every for p in deck.output.probes if p.every is not None), default=0.0),
        energy_every=(deck.output.energy.every or 0.0) if deck.output.energy is not None else 0.0,
    )


def _step(model, recorder, writers, quiet: bool):
    """Step the model to the end (or an instability); close the writers whatever happens.

    Returns (solver stats, the Instability or None, loop wall time (s)).
    """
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
        for w in writers:
            if w is not None:
                w.close()
    return stats, error, time.perf_counter() - t0


def _write_tables(deck, model, recorder, times, values, out: Path) -> tuple[list[dict], dict | None]:
    """Write ``extrema.csv`` (and ``crater.csv`` when asked); return their rows."""
    rows = extrema_rows(deck, model, times, values)
    write_extrema_csv(out / "extrema.csv", rows)
    crater = None
    if deck.output.crater is not None:
        crater = crater_row(deck.output.crater, model, recorder)
        write_crater_csv(out / "crater.csv", crater, crater["method"])
    return rows, crater


def _closing_summary(model, recorder, stats, error, rows, crater, *, wall_time, build_time, loop_time) -> dict:
    """What ``summary.json`` adds at the end: outcome, timings, extrema, energy balance, bodies."""
    scale = max(recorder.peak_kinetic, 1e-300)
    return {
        "finished": error is None,
        "error": None if error is None else error.diagnosis,
        "wall_time": wall_time,
        "wall_time_phases": {"build": build_time, **stats.get("phases", {})},
        "loop_time": loop_time,
        "steps_per_second": model.n_steps / loop_time if loop_time > 0 else None,
        "extrema": rows,
        "energy": {
            "peak_kinetic": recorder.peak_kinetic,
            "max_total_energy_error": recorder.max_energy_error,
            "max_total_energy_error_over_peak_kinetic": recorder.max_energy_error / scale,
            "kinetic_measure": "leapfrog product 1/2 v^{n-1/2} . m v^{n+1/2}",
        },
        "max_constraint_residual": recorder.max_residual,
        "field_frames": recorder.frames,
        "rigid": rigid_summary(model, recorder),
        "contacts": contact_summary(model),
        "crater": crater,
    }
