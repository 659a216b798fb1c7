"""What a deck will cost before it runs: sizes, step, memory, output and a wall-time estimate.

The estimate is

    wall = build + first_call + steps * t_step + frames * t_frame + t_close

* ``build`` is measured: ``arlequin validate`` builds the model anyway (it is what counts the
  neighbours and finds the stable step), and a run records its own build time. The build can
  dominate small decks (numba cache loading, the measured SPH time-step spectrum).
* ``t_step``, ``t_frame``, ``first_call`` and ``t_close`` come from a *calibration* measured on
  this machine by :func:`calibrate`: timed micro-runs of the FE, SPH and coupling kernels and of
  the real solver loop on small generated decks, in fresh processes so that ``first_call`` (the
  numba cache loading of the step kernels on the first step of a process) is what ``arlequin
  run`` pays. It is cached in ``$XDG_CACHE_HOME/arlequin`` (``~/.cache/arlequin``; override with
  ``ARLEQUIN_CACHE_DIR``), one file per package version and numba thread count, and measured
  again when missing (about 20 s). Each figure is the fastest of a few repeats, so the estimate
  is for a machine that is not shared; a loaded machine makes the run slower than predicted.

    t_step = base + (zones - 1) * zone + sum_FE (point * n_nodes + elem(element, parallel) * n_elem)
             + sum_SPH (sph_zone + particle * n_p + (pair + hourglass? + viscosity?) * n_pairs)
             + sum_couplings (cpl + cpl_nnz * nnz(L)) + (probes - 1) * probe
    t_frame = frame + frame_value * (floats written per frame)

The prediction is for one run in a fresh process (``arlequin run``, and every run of a sweep);
a second run in the same process skips ``first_call``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from arlequin import __version__

#: environment variable that turns the estimate off (set in the calibration's own processes)
NO_COST_ENV = "ARLEQUIN_NO_COST"
#: environment variable naming the calibration cache folder
CACHE_ENV = "ARLEQUIN_CACHE_DIR"
#: format of the calibration file; bump when the model of the cost changes
FORMAT = 3


# ----------------------------------------------------------------------------- calibration file
def cache_dir() -> Path:
    """The per-user cache folder of the calibration files."""
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "arlequin"


def numba_threads() -> int:
    import numba

    return int(numba.get_num_threads())


def calibration_path(threads: int | None = None) -> Path:
    """``calibration-v<version>-f<format>-t<threads>.json`` in :func:`cache_dir`."""
    t = numba_threads() if threads is None else int(threads)
    return cache_dir() / f"calibration-v{__version__}-f{FORMAT}-t{t}.json"


@dataclasses.dataclass(frozen=True)
class Calibration:
    """Measured unit costs on this machine (s), for ``threads`` numba threads."""

    version: str
    threads: int
    created: str
    base: float  # per step: solver + observer of a one-zone, one-probe model (energy every step)
    zone: float  # per step and extra zone
    point: float  # per step and node or particle (central-difference kernels, copies)
    fe_elem: dict  # per step and element: {"hex8_reduced/serial": s, ".../parallel": s, ...}
    sph_particle: float  # per step and particle (SPH force kernels, solver, observer)
    sph_pair: float  # per step and neighbour pair
    sph_pair_hourglass: float  # extra per step and pair with the hourglass control on
    sph_pair_viscosity: float  # extra per step and pair with an artificial viscosity on
    sph_zone: float  # per step and SPH zone (its step beyond the kernels and the point cost)
    cpl: float  # per step and coupling
    cpl_nnz: float  # per step and non-zero of L_FE and L_SPH
    probe: float  # per sample and extra probe
    frame: float  # per field frame
    frame_value: float  # per float written in a field frame
    close: float  # after the loop: extrema, tables, summary
    first_call: dict  # first-step overhead of a fresh process: {"fe": s, "sph": s, "mixed": s}
    seconds: float = 0.0  # how long the calibration took

    def to_json(self) -> str:
        return json.dumps({"format": FORMAT, **dataclasses.asdict(self)}, indent=1)

    @classmethod
    def from_json(cls, text: str) -> Calibration:
        data = json.loads(text)
        if data.pop("format", None) != FORMAT:
            raise ValueError("calibration file of another format")
        return cls(**data)


def load_calibration(threads: int | None = None, *, calibrate_if_missing: bool = True,
                     log=None) -> Calibration | None:
    """The cached calibration for this version and thread count; measured first if missing.

    Concurrent callers (the runs of a sweep) wait for one another on a lock file, so the
    calibration is measured once. Returns None when missing and ``calibrate_if_missing`` is
    False.
    """
    path = calibration_path(threads)
    cal = _read(path)
    if cal is not None or not calibrate_if_missing:
        return cal
    path.parent.mkdir(parents=True, exist_ok=True)
    with _lock(path.with_suffix(".lock")):
        cal = _read(path)  # another process may have measured it meanwhile
        if cal is None:
            cal = calibrate(threads, log=log)
            from arlequin.results.summary import atomic_write_text

            atomic_write_text(path, cal.to_json(), fsync=False)
    return cal


def _read(path: Path) -> Calibration | None:
    try:
        return Calibration.from_json(path.read_text())
    except (OSError, ValueError, TypeError, KeyError):
        return None


@contextlib.contextmanager
def _lock(path: Path):
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, at worst two processes calibrate
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


# ----------------------------------------------------------------------------- model features
def frames_of(deck, n_steps: int, dt: float) -> int:
    """Field frames a run writes: at the first step at or after each k * ``output.fields.every``
    (one per step at most), and the last state (the recorder's schedule)."""
    spec = deck.output.fields
    if spec is None:
        return 0
    every, eps = float(spec.every), 1e-6 * dt
    k = np.floor((np.arange(n_steps + 1) * dt + eps) / every)
    due = 1 + int(np.count_nonzero(k[1:] > k[:-1]))  # step 0, then each step that passes k * every
    return due + (0 if n_steps == 0 or k[-1] > k[-2] else 1)  # the last state is always written


def frame_values(deck, model) -> int:
    """Floats written per field frame (all blocks and variables)."""
    spec = deck.output.fields
    if spec is None:
        return 0
    n = 0
    for z in model.zones:
        cells = z.physics.n_elements if z.kind == "fe" else z.n
        for var in spec.variables:
            n += {"displacement": 3 * z.n, "velocity": 3 * z.n, "acceleration": 3 * z.n,
                  "stress": 6 * cells, "damage": cells}.get(var, 0)
    return n


def probe_samples(deck, n_steps: int, dt: float) -> int:
    """Probe rows a run records (every step unless every probe has ``every``)."""
    every = min((p.every for p in deck.output.probes if p.every is not None), default=0.0)
    if not deck.output.probes:
        return 0
    return n_steps + 1 if not every else min(n_steps + 1, int(n_steps * dt / float(every)) + 2)


def features(deck, model) -> dict:
    """The sizes the cost depends on, per zone and coupling."""
    fe, sph, cpl = [], [], []
    for z in model.zones:
        if z.kind == "fe":
            mode = "parallel" if getattr(z.physics, "parallel", False) else "serial"
            fe.append({"nodes": z.n, "elements": z.physics.n_elements, "kind": f"{z.physics.element}/{mode}"})
        elif z.kind == "sph":
            sph.append({"particles": z.n, "pairs": int(np.sum(z.physics.neighbour_counts())),
                        "hourglass": bool(z.physics.hourglass > 0),
                        "viscosity": bool(max(z.physics.viscosity) > 0)})
    for c in model.couplings:
        cpl.append({"nnz": int(c.operator.L_fe.nnz + c.operator.L_sph.nnz),
                    "multipliers": int(c.operator.n_multipliers)})
    return {
        "fe": fe, "sph": sph, "couplings": cpl, "zones": len(model.zones),
        "points": int(sum(z.n for z in model.zones)), "probes": len(model.probes),
        "steps": int(model.n_steps), "frames": frames_of(deck, model.n_steps, model.dt),
        "frame_values": frame_values(deck, model),
        "probe_samples": probe_samples(deck, model.n_steps, model.dt),
    }


def kind_of(feat: dict) -> str:
    """'fe', 'sph' or 'mixed': which first-call overhead applies."""
    if feat["fe"] and feat["sph"]:
        return "mixed"
    return "sph" if feat["sph"] else "fe"


def memory_bytes(model) -> int:
    """Bytes of every numpy array and sparse matrix the model holds (state, kernels, operators)."""
    import scipy.sparse as sp

    seen: set[int] = set()
    total = 0

    def walk(obj, depth):
        nonlocal total
        if id(obj) in seen or depth > 6:
            return
        seen.add(id(obj))
        if isinstance(obj, np.ndarray):
            base = obj if obj.base is None else obj.base
            if isinstance(base, np.ndarray) and id(base) not in seen:
                seen.add(id(base))
                total += base.nbytes
            elif base is obj:
                total += obj.nbytes
            return
        if sp.issparse(obj):
            for name in ("data", "indices", "indptr", "row", "col", "offsets"):
                a = getattr(obj, name, None)
                if isinstance(a, np.ndarray):
                    walk(a, depth + 1)
            return
        if isinstance(obj, (list, tuple)):
            for x in obj:
                walk(x, depth + 1)
        elif isinstance(obj, dict):
            for x in obj.values():
                walk(x, depth + 1)
        elif hasattr(obj, "__dict__") and not isinstance(obj, type):
            mod = type(obj).__module__ or ""
            if mod.startswith("arlequin") or mod.startswith("scipy"):
                for x in vars(obj).values():
                    walk(x, depth + 1)
        elif hasattr(obj, "__slots__"):
            for name in obj.__slots__:
                walk(getattr(obj, name, None), depth + 1)

    walk(model, 0)
    return total


# ----------------------------------------------------------------------------- the estimate
@dataclasses.dataclass(frozen=True)
class Estimate:
    """The predicted cost of one run (s, bytes)."""

    wall_time: float  # build + loop + close
    build: float  # measured
    loop: float  # first_call + steps * step + frames * frame + probes
    step: float  # one step
    first_call: float
    output: float  # field frames
    close: float
    memory: int  # bytes of model arrays, plus the probe history
    disk: int  # bytes of fields.h5 and the CSV tables
    calibration: str  # the calibration file
    load_others: float = 0.0  # load average of the other processes when predicted
    cpu_count: int = 1
    wall_time_at_load: float = 0.0  # the estimate with the loop slowed by that load

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def predict(deck, model, build_time: float, cal: Calibration, calibration_file: str = "",
            load_others: float | None = None) -> Estimate:
    """Predicted wall time of ``arlequin run`` of ``deck`` (whose model ``model`` was built in
    ``build_time`` s) in a fresh process, from the calibration ``cal``.

    ``wall_time`` is for an unshared machine. ``wall_time_at_load`` slows the loop by the share
    of the cores the run can expect when other processes keep ``load_others`` cores busy
    (default: the present 1-minute load average), max(1, (load_others + threads) / cores): a
    lower bound of the slowdown, which is worse for parallel kernels (each parallel region
    waits for its slowest thread).
    """
    f = features(deck, model)
    step = cal.base + max(0, f["zones"] - 1) * cal.zone + cal.point * sum(z["nodes"] for z in f["fe"])
    for z in f["fe"]:
        per = cal.fe_elem.get(z["kind"])
        if per is None:  # an element the calibration does not know: the slowest known one
            per = max(cal.fe_elem.values())
        step += per * z["elements"]
    for z in f["sph"]:
        pair = cal.sph_pair + cal.sph_pair_hourglass * z["hourglass"] + cal.sph_pair_viscosity * z["viscosity"]
        step += cal.sph_zone + cal.sph_particle * z["particles"] + pair * z["pairs"]
    for c in f["couplings"]:
        step += cal.cpl + cal.cpl_nnz * c["nnz"]
    probes = max(0, f["probes"] - 1) * cal.probe * f["probe_samples"]
    output = f["frames"] * (cal.frame + cal.frame_value * f["frame_values"])
    first = cal.first_call.get(kind_of(f), 0.0)
    loop = first + f["steps"] * step + output + probes
    wall = build_time + loop + cal.close
    n_hist = f["probe_samples"] * (f["probes"] + 1)
    memory = memory_bytes(model) + 32 * n_hist  # the history is Python floats in lists
    disk = 8 * f["frames"] * f["frame_values"] + 24 * (n_hist + 13 * (f["steps"] + 1))
    cores = os.cpu_count() or 1
    if load_others is None:
        load_others = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    slow = max(1.0, (load_others + cal.threads) / cores)
    return Estimate(wall, build_time, loop, step, first, output, cal.close, int(memory), int(disk),
                    calibration_file, float(load_others), cores, build_time + slow * (loop + cal.close))


def record_cost(path, deck, model, summary: dict) -> None:
    """Add :func:`summary_fields` to ``summary`` and rewrite ``summary.json`` at ``path``.

    Called by the runner after the run's summary is written, so a calibration measured here
    (the first run on a machine) neither disturbs the run's timing nor its record.
    """
    extra = summary_fields(deck, model, summary)
    if extra:
        from arlequin.results.summary import write_summary

        summary.update(extra)
        write_summary(path, summary)


def summary_fields(deck, model, summary: dict) -> dict:
    """The cost figures of a finished run for ``summary.json``; never raises.

    ``predicted_wall_time`` (s) and ``wall_time_over_predicted`` (measured / predicted), plus a
    ``cost`` block with the predicted and measured loop time. The prediction uses the run's
    own build time (validate measures the same build) and the cached calibration, measured
    when one is cached (a run never calibrates; validate and sweep do).
    """
    if os.environ.get(NO_COST_ENV):
        return {}
    try:
        # a run never calibrates (tens of seconds a user did not ask for): `arlequin validate`
        # and `arlequin sweep` do; without a cached calibration the run records no prediction
        cal = load_calibration(calibrate_if_missing=False, log=_tty_log)
        if cal is None:
            return {"predicted_wall_time": None,
                    "cost": {"note": "no calibration cached on this machine: run `arlequin validate` once"}}
        loop = float(summary["loop_time"])
        wall = float(summary["wall_time"])
        busy = _busy_threads(cal.threads)
        load1 = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
        # the 1-minute load average includes this run: an exponential average over 60 s
        others = max(0.0, load1 - busy * (1.0 - math.exp(-wall / 60.0)))
        est = predict(deck, model, float(summary["wall_time_phases"]["build"]), cal, str(calibration_path()),
                      load_others=others)
        return {
            "predicted_wall_time": est.wall_time,
            "wall_time_over_predicted": wall / est.wall_time if est.wall_time > 0 else None,
            "cost": {
                "predicted_loop_time": est.loop,
                "loop_time_over_predicted": loop / est.loop if est.loop > 0 else None,
                "predicted_step_time": est.step,
                "predicted_memory_bytes": est.memory,
                "predicted_disk_bytes": est.disk,
                "build_time_measured": est.build,
                "predicted_wall_time_at_load": est.wall_time_at_load,
                "wall_time_over_predicted_at_load": wall / est.wall_time_at_load,
                "load_average_others": est.load_others,
                "cpu_count": est.cpu_count,
                "busy_threads": busy,
                "calibration": est.calibration,
                "note": "fresh-process estimate: build measured, stepping and output from the "
                        "calibration (arlequin.app.cost)",
            },
        }
    except Exception as err:  # noqa: BLE001 - the estimate must never spoil a run's record
        return {"predicted_wall_time": None, "wall_time_over_predicted": None,
                "cost": {"error": f"{type(err).__name__}: {err}"}}


def _busy_threads(default: float) -> float:
    """CPU time of this process over its age (Linux), the cores it kept busy on average."""
    try:
        import resource

        ru = resource.getrusage(resource.RUSAGE_SELF)
        start_ticks = float(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        age = uptime - start_ticks / os.sysconf("SC_CLK_TCK")
        return (ru.ru_utime + ru.ru_stime) / age if age > 0 else float(default)
    except (OSError, ValueError, IndexError, ImportError):
        return float(default)


def _tty_log(msg: str) -> None:
    if sys.stderr.isatty():
        print(msg, file=sys.stderr)


# ----------------------------------------------------------------------------- calibration
def calibrate(threads: int | None = None, log=None) -> Calibration:
    """Measure the unit costs on this machine: three fresh processes (FE, SPH, mixed)."""
    t_start = time.perf_counter()
    threads = numba_threads() if threads is None else int(threads)
    if log:
        log(f"calibrating the cost model for this machine ({threads} thread(s), once, ~20 s)...")
    parts = {k: _run_probe(k, threads) for k in ("fe", "sph", "mixed")}
    fe, sph, mx = parts["fe"], parts["sph"], parts["mixed"]
    # an SPH zone's per-step cost beyond its force kernels: a constant (over the FE-measured
    # one-zone base) and a cost per particle
    sph_zone = max(0.0, sph["sph_step_base"] - fe["base"])
    # mixed: what a second zone costs beyond its parts and the coupling
    parts_cost = fe["base"] + fe["point"] * mx["nodes"] + fe["fe_elem"]["hex8_reduced/serial"] * mx["elements"] \
        + (sph["sph_point"] + sph["sph_particle"]) * mx["particles"] + sph["sph_pair"] * mx["pairs"] + sph_zone
    zone = max(0.0, mx["step"] - parts_cost - mx["cpl"] - mx["cpl_nnz"] * mx["nnz"])
    return Calibration(
        version=__version__, threads=threads, created=time.strftime("%Y-%m-%dT%H:%M:%S"),
        base=fe["base"], zone=zone, point=fe["point"], fe_elem=fe["fe_elem"],
        sph_particle=sph["sph_particle"] + sph["sph_point"], sph_pair=sph["sph_pair"],
        sph_pair_hourglass=sph["sph_pair_hourglass"], sph_pair_viscosity=sph["sph_pair_viscosity"],
        sph_zone=sph_zone,
        cpl=mx["cpl"], cpl_nnz=mx["cpl_nnz"], probe=fe["probe"], frame=fe["frame"],
        frame_value=fe["frame_value"], close=fe["close"],
        first_call={"fe": fe["first_call"], "sph": sph["first_call"], "mixed": mx["first_call"]},
        seconds=time.perf_counter() - t_start,
    )


def _run_probe(kind: str, threads: int) -> dict:
    env = {**os.environ, "NUMBA_NUM_THREADS": str(threads), NO_COST_ENV: "1"}
    code = f"import json, arlequin.app.cost as c; print('@@' + json.dumps(c._probe({kind!r})))"
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600)
    for line in res.stdout.splitlines():
        if line.startswith("@@"):
            return json.loads(line[2:])
    raise RuntimeError(f"calibration probe {kind!r} failed: {res.stderr.strip()[-2000:]}")


_MAT = {"concrete": {"model": "elastic", "density": 2300, "young": 3.0e10, "poisson": 0.0}}
_PULSE = [{"velocity": ["exp(-0.025*(x*1000 - 9)**2)", 0, 0]}]


def _deck_text(parts: dict, *, end: float = 4e-6, couplings=None, probes: int = 1, fields=None) -> str:
    import yaml

    probe = [{"name": f"p{i}", "point": [0.009 - 0.0005 * i, 0.0025, 0.0025], "quantity": "velocity",
              "component": "x"} for i in range(probes)]
    deck = {"materials": _MAT, "parts": parts, "initial": _PULSE, "time": {"end": end, "safety": 0.9},
            "output": {"fields": fields, "probes": probe}}
    if couplings:
        deck["couplings"] = couplings
    return yaml.safe_dump(deck)


def _fe_part(cells, length=0.018, element="hex8_reduced"):
    side = 0.005
    return {"kind": "fe", "material": "concrete", "element": element,
            "mesh": {"box": {"min": [0, 0, 0], "max": [length, side, side], "cells": list(cells)}}}


def _sph_part(lo, hi, spacing, smoothing=1.0):
    # no hourglass control, no viscosity: their per-pair costs are measured apart
    return {"kind": "sph", "material": "concrete", "spacing": spacing, "smoothing": smoothing,
            "hourglass": 0.0, "viscosity": {"linear": 0.0, "quadratic": 0.0},
            "region": {"box": {"min": list(lo), "max": list(hi)}}}


def _timed_run(text: str, out: Path, repeats: int = 1) -> list[dict]:
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck_text

    res = []
    for _ in range(repeats):
        deck = load_deck_text(text, out)
        s = run_deck(deck, out, quiet=True)
        res.append({"wall": s["wall_time"], "build": s["wall_time_phases"]["build"], "loop": s["loop_time"],
                    "steps": s["steps"], "frames": s["field_frames"], "sizes": s["sizes"]})
    return res


def _best(fn, repeats: int = 5, inner: int = 1) -> float:
    """Fastest of ``repeats`` timings of ``inner`` calls of ``fn``, per call (s)."""
    fn()
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        best = min(best, (time.perf_counter() - t0) / inner)
    return best


def _fit_line(x, y) -> tuple[float, float]:
    """(a, b) of y = a + b x by least squares, a and b clipped at 0."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    b, a = np.polyfit(x, y, 1)
    if a < 0:
        a, b = 0.0, float(np.sum(x * y) / np.sum(x * x))
    return float(max(a, 0.0)), float(max(b, 0.0))


def _loop_warm(text: str, out: Path, repeats: int = 2) -> dict:
    runs = _timed_run(text, out, repeats)
    best = min(runs, key=lambda r: r["loop"])
    return best


def _probe(kind: str) -> dict:
    """One calibration process (run fresh): the unit costs of one zone kind, as a dict."""
    from arlequin.deck import load_deck_text
    from arlequin.model.builder import build_model

    tmp = Path(tempfile.mkdtemp(prefix="arlequin-calibration-"))
    out: dict = {}
    try:
        if kind == "fe":
            small = _deck_text({"bar": _fe_part([18, 5, 5])})
            first = _timed_run(small, tmp)[0]
            warm = _loop_warm(small, tmp)
            out["first_call"] = max(0.0, first["loop"] - warm["loop"])
            out["close"] = max(0.0, warm["wall"] - warm["build"] - warm["loop"])
            # FE kernels alone, per element and step, serial (small) and parallel (large)
            fe_elem = {}
            for element in ("hex8_reduced", "hex8_full"):
                for mode, cells in (("serial", [36, 5, 5]), ("parallel", [72, 8, 8])):
                    m = build_model(load_deck_text(_deck_text({"bar": _fe_part(cells, element=element)}), tmp))
                    z = m.zones[0]
                    z.physics.parallel = mode == "parallel"
                    u = np.zeros_like(z.X)
                    u[:, 0] = 1e-9 * z.X[:, 0]
                    f = np.zeros_like(z.X)
                    t = _best(lambda z=z, u=u, f=f, dt=m.dt: z.physics.internal_forces(u, dt, f), inner=5)
                    fe_elem[f"{element}/{mode}"] = t / z.physics.n_elements
            out["fe_elem"] = fe_elem
            # the rest of a step (solver, central differences, observer) against the node count
            xs, ys = [], []
            for cells in ([6, 2, 2], [36, 5, 5], [72, 8, 8]):
                text = _deck_text({"bar": _fe_part(cells, length=0.036)})
                r = _loop_warm(text, tmp)
                m = build_model(load_deck_text(text, tmp))
                ne = m.zones[0].physics.n_elements
                kind_key = "hex8_reduced/" + ("parallel" if m.zones[0].physics.parallel else "serial")
                xs.append(m.zones[0].n)
                ys.append(r["loop"] / r["steps"] - fe_elem[kind_key] * ne)
            out["base"], out["point"] = _fit_line(xs, ys)
            # probes: 8 probes against 1
            r1 = _loop_warm(_deck_text({"bar": _fe_part([18, 5, 5])}), tmp)
            r8 = _loop_warm(_deck_text({"bar": _fe_part([18, 5, 5])}, probes=8), tmp)
            out["probe"] = max(0.0, (r8["loop"] - r1["loop"]) / (7 * (r1["steps"] + 1)))
            # field frames: every step, two sizes
            xs, ys = [], []
            for cells in ([6, 2, 2], [36, 8, 8]):
                base = _loop_warm(_deck_text({"bar": _fe_part(cells)}), tmp)
                text = _deck_text({"bar": _fe_part(cells)}, fields={"every": 1e-7})
                r = _loop_warm(text, tmp)
                dk = load_deck_text(text, tmp)
                m = build_model(dk)
                xs.append(frame_values(dk, m))
                ys.append(max(0.0, r["loop"] - base["loop"]) / max(r["frames"], 1))
            out["frame"], out["frame_value"] = _fit_line(xs, ys)
        elif kind == "sph":
            from arlequin.materials import build_material
            from arlequin.sph.particles import lattice_points
            from arlequin.sph.zone import SPHZone

            small = _deck_text({"bar": _sph_part([0, 0, 0], [0.018, 0.005, 0.005], 0.001)})
            first = _timed_run(small, tmp)[0]
            out["first_call"] = max(0.0, first["loop"] - _loop_warm(small, tmp)["loop"])
            # the SPH force kernels alone: per particle and pair (h = s and h = 1.6 s), and the
            # extra per pair of the hourglass control and of the artificial viscosity
            mat = build_material(SimpleNamespace(**_MAT["concrete"]))
            X = lattice_points([0, 0, 0], [0.020, 0.020, 0.020], 0.001)  # 8000: past the caches
            n = X.shape[0]
            u = np.zeros_like(X)
            u[:, 0] = 1e-9 * X[:, 0]
            v = 1e-3 * np.sin(1e3 * X)
            f = np.zeros_like(X)
            timing = {}
            for key, ratio, hg, visc in (("plain", 1.0, 0.0, (0.0, 0.0)), ("wide", 1.6, 0.0, (0.0, 0.0)),
                                         ("hourglass", 1.0, 1.0, (0.0, 0.0)), ("viscosity", 1.0, 0.0, (0.1, 1.5))):
                z = SPHZone.build(X, np.full(n, 1e-9), ratio * 1e-3, "cubic_spline", mat, np.ones(n), hg, visc)
                t = _best(lambda z=z: z.internal_forces(u, v, 1e-8, f), repeats=4)
                timing[key] = (t, int(np.sum(z.neighbour_counts())))
            (t1, p1), (t2, p2) = timing["plain"], timing["wide"]
            c_pair = max(0.0, (t2 - t1) / (p2 - p1))
            c_part = max(0.0, (t1 - c_pair * p1) / n)
            out["sph_particle"], out["sph_pair"] = c_part, c_pair
            out["sph_pair_hourglass"] = max(0.0, (timing["hourglass"][0] - t1) / p1)
            out["sph_pair_viscosity"] = max(0.0, (timing["viscosity"][0] - t1) / p1)
            # the rest of an SPH step (solver, observer) against the particle count
            xs, ys = [], []
            for text in (small, _deck_text({"bar": _sph_part([0, 0, 0], [0.036, 0.005, 0.005], 0.0005)})):
                r = _loop_warm(text, tmp)
                z = build_model(load_deck_text(text, tmp)).zones[0]
                pairs = int(np.sum(z.physics.neighbour_counts()))
                xs.append(z.n)
                ys.append(r["loop"] / r["steps"] - c_part * z.n - c_pair * pairs)
            out["sph_step_base"], out["sph_point"] = _fit_line(xs, ys)
        elif kind == "mixed":
            text = _deck_text(
                {"bar_fe": _fe_part([12, 3, 3], length=0.012),
                 "bar_sph": _sph_part([0.010, 0, 0], [0.018, 0.005, 0.005], 0.001)},
                couplings=[{"parts": ["bar_fe", "bar_sph"], "weights": {"bar_sph": 0.5, "bar_fe": 0.5}}])
            first = _timed_run(text, tmp)[0]
            warm = _loop_warm(text, tmp)
            out["first_call"] = max(0.0, first["loop"] - warm["loop"])
            out["step"] = warm["loop"] / warm["steps"]
            m = build_model(load_deck_text(text, tmp))
            zf, zs = m.zones[0], m.zones[1]
            out.update(nodes=zf.n, elements=zf.physics.n_elements, particles=zs.n,
                       pairs=int(np.sum(zs.physics.neighbour_counts())))
            op = m.couplings[0].operator
            af, as_ = np.zeros_like(zf.X), np.zeros_like(zs.X)
            vf, vs = np.zeros_like(zf.X), np.zeros_like(zs.X)
            t_one = _best(lambda: op.correct(af, as_, vf, vs, m.dt), inner=20)
            nnz = int(op.L_fe.nnz + op.L_sph.nnz)
            out["nnz"] = nnz
            # split into a fixed part and a part per non-zero: a coupling with ~4x the non-zeros
            text2 = _deck_text(
                {"bar_fe": _fe_part([24, 5, 5], length=0.012),
                 "bar_sph": _sph_part([0.010, 0, 0], [0.018, 0.005, 0.005], 0.0005)},
                couplings=[{"parts": ["bar_fe", "bar_sph"], "weights": {"bar_sph": 0.5, "bar_fe": 0.5}}])
            m2 = build_model(load_deck_text(text2, tmp))
            op2 = m2.couplings[0].operator
            z2f, z2s = m2.zones[0], m2.zones[1]
            a2f, a2s = np.zeros_like(z2f.X), np.zeros_like(z2s.X)
            v2f, v2s = np.zeros_like(z2f.X), np.zeros_like(z2s.X)
            t_two = _best(lambda: op2.correct(a2f, a2s, v2f, v2s, m2.dt), inner=10)
            nnz2 = int(op2.L_fe.nnz + op2.L_sph.nnz)
            out["cpl"], out["cpl_nnz"] = _fit_line([nnz, nnz2], [t_one, t_two])
        else:
            raise ValueError(kind)
    finally:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
    return out
