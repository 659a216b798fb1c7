"""Parameter sweeps: the cross product of ``--vary`` values, one run folder each, one table.

Every run is ``arlequin run DECK -o FOLDER --set KEY=VALUE ...`` in a fresh process (so each
run pays the same start-up and its wall time means what it means for ``arlequin run``; a crash,
a kill or a memory blow-up of one run cannot take the sweep down). The task that launches it,
:func:`run_one`, is the same for both executors: a local pool (``jobs`` runs at a time) or a Dask
distributed scheduler (``scheduler="tcp://host:port"``; the workers must see the deck and the
output folder at the same paths and have arlequin installed).

A failed run is a row with its status and diagnosis, never a crash of the sweep. Each finished
task writes ``row.json`` into its folder; running the same sweep again reuses every row whose
deck text, overrides, program version and program source (:func:`code_fingerprint`) match and whose status is final (``finished``,
``unstable``, ``deck_error``: they would come out the same), and runs the rest again
(``failed``, ``timeout``, missing). The table ``sweep.csv`` is rewritten after every row, so an
interrupted sweep leaves the rows it has.

A run that dies is a ``failed`` row whose diagnosis says why (:func:`failure`): the signal that
killed it (``killed by SIGKILL``), ``out of memory`` (the kernel's OOM killer, seen in the
cgroup's ``memory.events``; a ``MemoryError``; the memory guard of arlequin/model/resources.py,
which depends on what the machine has free at the time), a stop by SIGINT / SIGTERM, or its exit
status. One sweep at a time per output folder: :class:`SweepLock` holds ``sweep.lock`` (an
``flock`` the kernel drops when the process dies, and the holder's pid, start time and host); a
second sweep on the folder raises :class:`SweepLocked`, and a lock file left by a dead process
is taken over.

Table columns: the varied keys (as given), ``status``, ``error`` (the largest relative error
against the deck's ``reference:``, a fraction), ``wall_time`` (s, the run's own, as in its
summary), ``steps``, the model sizes, ``predicted_wall_time`` and ``wall_time_over_predicted``,
the extrema (``<probe>_<n>_time``, ``<probe>_<n>_value``) and their errors
(``err_<probe>_<n>_time``, ``err_<probe>_<n>_value``), crater figures when a run has them
(``crater_<figure>``) and their errors (``err_crater_depth_of_penetration``,
``err_crater_crater_diameter``),
``process_time`` (s, including interpreter start-up), ``folder`` and ``diagnosis``.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from arlequin import __version__
from arlequin.app.sweep_lock import SweepLock
from arlequin.app.sweep_plot import plot_sweep

#: statuses whose row is reused by a later sweep (a rerun would give the same outcome)
FINAL = ("finished", "unstable", "deck_error")
#: leading table columns, in this order, after the varied keys
LEADING = ["status", "error", "wall_time", "steps", "dt", "nodes", "elements", "particles",
           "neighbours", "multipliers", "predicted_wall_time", "wall_time_over_predicted"]
#: trailing table columns
TRAILING = ["max_energy_error_over_peak_kinetic", "process_time", "folder", "diagnosis"]


# ----------------------------------------------------------------------------- the cross product
def parse_vary(items) -> list[tuple[str, list[str]]]:
    """``["a.b=1,2", "c=x"]`` -> ``[("a.b", ["1", "2"]), ("c", ["x"])]``.

    Commas inside brackets or braces are kept, so ``cells=[18,5,5],[36,5,5]`` gives two lists.
    Raises ValueError for an item without ``=``, an empty key or value list, unbalanced
    brackets, or a key given twice.
    """
    out: list[tuple[str, list[str]]] = []
    for item in items:
        if "=" not in item:
            raise ValueError(f"--vary {item!r}: expected KEY=V1,V2,...")
        key, values = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ValueError(f"--vary {item!r}: empty key")
        parts, depth, cur = [], 0, ""
        for ch in values:
            if ch == "," and depth == 0:
                parts.append(cur)
                cur = ""
                continue
            depth += ch in "[{"
            depth -= ch in "]}"
            if depth < 0:
                raise ValueError(f"--vary {item!r}: unbalanced brackets")
            cur += ch
        if depth != 0:
            raise ValueError(f"--vary {item!r}: unbalanced brackets")
        parts.append(cur)
        vals = [p.strip() for p in parts if p.strip()]
        if not vals:
            raise ValueError(f"--vary {item!r}: no values")
        if key in (k for k, _ in out):
            raise ValueError(f"--vary {key}: given twice")
        out.append((key, vals))
    return out


def combinations(vary: list[tuple[str, list[str]]]) -> list[dict[str, str]]:
    """The cross product, the first key varying slowest."""
    keys = [k for k, _ in vary]
    return [dict(zip(keys, combo)) for combo in itertools.product(*[v for _, v in vary])]


def code_fingerprint() -> str:
    """sha256 of the program's source (every ``arlequin/**/*.py``): a changed solver is a new run."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256(__version__.encode())
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def run_key(deck_text: str, overrides: list[str], code: str | None = None) -> str:
    """What a reusable row must match: deck text, overrides, program version and source."""
    blob = json.dumps([__version__, code or code_fingerprint(), hashlib.sha256(deck_text.encode()).hexdigest(),
                       list(overrides)])
    return hashlib.sha256(blob.encode()).hexdigest()


def run_folder(combo: dict[str, str], overrides: list[str]) -> str:
    """``<key>-<value>_..._<hash>``: readable, and unique for the overrides."""
    slug = "_".join(f"{k.split('.')[-1]}-{re.sub(r'[^A-Za-z0-9.+-]+', '-', v).strip('-')}"
                    for k, v in combo.items())
    slug = re.sub(r"[^A-Za-z0-9_.+-]+", "", slug)[:80] or "run"
    return f"{slug}_{hashlib.sha256(json.dumps(overrides).encode()).hexdigest()[:8]}"


# ----------------------------------------------------------------------------- one run
def run_one(deck_path: str, overrides: list[str], out_dir: str, threads: int = 1,
            timeout: float | None = None) -> dict:
    """Run ``deck_path`` with ``overrides`` into ``out_dir`` in a fresh process; return its row.

    Never raises: a deck error, an instability, a crash or a timeout is a row with a status and
    a diagnosis. ``threads`` is the numba thread count of the run.
    """
    from arlequin.deck import DeckError, load_deck

    row: dict = {"folder": os.path.basename(out_dir)}
    try:
        deck = load_deck(deck_path, overrides)
    except DeckError as err:
        return {**row, "status": "deck_error", "diagnosis": str(err).replace("\n", "; ")}
    cmd = run_command(str(deck_path), list(overrides), str(out_dir))
    env = {**os.environ, "NUMBA_NUM_THREADS": str(max(1, int(threads)))}
    t0 = time.perf_counter()
    oom0 = oom_kills()
    try:
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {**row, "status": "timeout", "process_time": time.perf_counter() - t0,
                "diagnosis": f"no result within {timeout:g} s"}
    row["process_time"] = time.perf_counter() - t0
    oom1 = oom_kills()
    summary = _read_json(Path(out_dir) / "summary.json")
    reason = failure(res.returncode, res.stderr, oom0 is not None and oom1 is not None and oom1 > oom0)
    if reason is not None:
        return {**row, "status": "failed", "diagnosis": reason}
    if res.returncode == 2:
        return {**row, "status": "deck_error", "diagnosis": _tail(res.stderr)}
    if res.returncode not in (0, 3) or summary is None:
        return {**row, "status": "failed",
                "diagnosis": f"exit status {res.returncode}: {_tail(res.stderr) or _tail(res.stdout)}"}
    row["status"] = "finished" if summary.get("finished") else "unstable"
    row["diagnosis"] = summary.get("error") or ""
    row.update(figures(deck, summary))
    return row


def run_command(deck_path: str, overrides: list[str], out_dir: str) -> list[str]:
    """The command line of one run: ``python -m arlequin run DECK -q -o DIR --set ...``."""
    cmd = [sys.executable, "-m", "arlequin", "run", str(deck_path), "-q", "-o", str(out_dir)]
    for ov in overrides:
        cmd += ["--set", ov]
    return cmd


#: exit statuses of a run stopped by a signal it handled (128 + signal number)
_STOPPED = {128 + signal.SIGINT: "SIGINT", 128 + signal.SIGTERM: "SIGTERM"}
#: what a Python process prints when an allocation fails
_MEMORY_ERRORS = ("MemoryError", "Unable to allocate", "std::bad_alloc", "Cannot allocate memory")


def failure(returncode: int, stderr: str, oom_killed: bool = False) -> str | None:
    """The diagnosis of a run that died, or None for an exit the caller reads (0, 2, 3, ...).

    A negative ``returncode`` is a signal (``subprocess``'s convention): ``out of memory
    (killed by SIGKILL, ...)`` when ``oom_killed`` (the cgroup counted an OOM kill during the
    run), else ``killed by SIG...``. 130 and 143 are runs that stopped on SIGINT / SIGTERM. A
    ``MemoryError`` (or numpy's "Unable to allocate"), or the memory guard's refusal (exit 2 with
    :data:`arlequin.model.resources.REFUSAL`), is ``out of memory``: both depend on the memory
    free at the time, so the row is redone by the next sweep.
    """
    from arlequin.model.resources import REFUSAL

    tail = _tail(stderr)
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        if oom_killed and -returncode == signal.SIGKILL:
            return f"out of memory (killed by {name} by the kernel's OOM killer)"
        return f"killed by {name}" + (f": {tail}" if tail else "")
    if returncode in _STOPPED:
        return f"stopped by {_STOPPED[returncode]} (exit status {returncode})" + (f": {tail}" if tail else "")
    if returncode == 2 and REFUSAL in (stderr or ""):
        return f"out of memory: refused before the run (exit status 2): {tail}"
    if returncode not in (0, 2, 3) and any(m in (stderr or "") for m in _MEMORY_ERRORS):
        return f"out of memory (exit status {returncode}): {tail}"
    return None


def oom_kills() -> int | None:
    """The OOM kills the kernel counted in this process's cgroup (``memory.events``), or None."""
    root = Path("/sys/fs/cgroup")
    dirs = []
    try:
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            hier, _, rel = line.partition(":")[2].partition(":")
            if hier == "":
                dirs.append(root / rel.lstrip("/"))
    except OSError:
        pass
    for d in [*dirs, root]:
        try:
            for line in (d / "memory.events").read_text().splitlines():
                key, _, value = line.partition(" ")
                if key == "oom_kill":
                    return int(value)
        except (OSError, ValueError):
            continue
    return None


def _tail(text: str, n: int = 600) -> str:
    lines = [ln for ln in (text or "").strip().splitlines() if ln.strip()]
    return " | ".join(lines[-4:])[-n:]


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def figures(deck, summary: dict) -> dict:
    """The table figures of one run's summary: sizes, extrema, errors against the reference."""
    from arlequin.analysis.reference import compare_crater_reference, compare_reference

    out = {"wall_time": summary.get("wall_time"), "steps": summary.get("steps"), "dt": summary.get("dt"),
           **dict(summary.get("sizes") or {}),
           "predicted_wall_time": summary.get("predicted_wall_time"),
           "wall_time_over_predicted": summary.get("wall_time_over_predicted"),
           "max_energy_error_over_peak_kinetic":
               (summary.get("energy") or {}).get("max_total_energy_error_over_peak_kinetic")}
    extrema = summary.get("extrema") or []
    for r in extrema:
        out[f"{r['probe']}_{r['n']}_time"] = r["time"]
        out[f"{r['probe']}_{r['n']}_value"] = r["value"]
    for k, v in (summary.get("crater") or {}).items():
        if isinstance(v, (int, float)):
            out[f"crater_{k}"] = v
    errs = []
    for r in compare_reference(deck, extrema):
        out[f"err_{r['probe']}_{r['n']}_time"] = r["err_time"]
        out[f"err_{r['probe']}_{r['n']}_value"] = r["err_value"]
        errs += [abs(r["err_time"]), abs(r["err_value"])]
    for r in compare_crater_reference(deck, summary.get("crater")):
        out[f"err_crater_{r['quantity']}"] = r["err"]
        errs.append(abs(r["err"]))
    if errs:
        # a reference extremum the run did not produce makes the error undefined (NaN -> empty)
        out["error"] = max(errs) if all(math.isfinite(e) for e in errs) else None
    return out


# ----------------------------------------------------------------------------- one sweep per folder
def _reusable(folder: Path, key: str) -> dict | None:
    row = _read_json(folder / "row.json")
    if isinstance(row, dict) and row.get("_key") == key and row.get("status") in FINAL:
        return row
    return None


def write_table(rows: list[dict], keys: list[str], path: Path) -> Path:
    """``sweep.csv``: varied keys, LEADING, the figures of the runs, TRAILING (atomic replace)."""
    from arlequin.results.summary import atomic_write_text

    middle = []
    for r in rows:
        for k in r:
            if k not in keys and k not in LEADING and k not in TRAILING and not k.startswith("_") \
                    and k not in middle:
                middle.append(k)
    columns = [*keys, *LEADING, *sorted(middle), *TRAILING]
    lines = []

    class _Buf:
        def write(self, s):
            lines.append(s)

    w = csv.DictWriter(_Buf(), fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _cell(r.get(k)) for k in columns})
    atomic_write_text(path, "".join(lines), fsync=False)
    return path


def _cell(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return v


def read_table(path) -> list[dict]:
    """Rows of a ``sweep.csv``, numbers as floats (empty cells as None)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    out = []
    for r in rows:
        d = {}
        for k, v in r.items():
            if v == "":
                d[k] = None
                continue
            try:
                d[k] = float(v) if k not in ("status", "folder", "diagnosis") else v
            except ValueError:
                d[k] = v
        out.append(d)
    return out


def sweep(deck_path, vary, out_dir, jobs: int = 1, base_overrides=(), scheduler: str | None = None,
          threads: int | None = None, timeout: float | None = None, plot: bool = True, log=print) -> Path:
    """Run the sweep; write ``sweep.csv``, ``sweep.json`` and ``sweep.png`` into ``out_dir``.

    Parameters
    ----------
    deck_path : the deck file.  vary : ``["KEY=V1,V2", ...]``.  out_dir : the sweep folder.
    jobs : runs at a time on the local pool (ignored with ``scheduler``).
    base_overrides : ``KEY=VALUE`` applied to every run before the varied ones.
    scheduler : a Dask scheduler address (or a ``distributed.Client``); None: the local pool.
    threads : numba threads per run; default cores // jobs locally, 1 on Dask.
    timeout : seconds per run (a run past it is a ``timeout`` row).
    Returns the table path. Raises :class:`SweepLocked` when another sweep holds ``out_dir``.
    """
    out = Path(out_dir).resolve()
    with SweepLock(out):
        return _sweep(deck_path, vary, out, jobs, base_overrides, scheduler, threads, timeout, plot, log)


def _sweep(deck_path, vary, out: Path, jobs, base_overrides, scheduler, threads, timeout, plot, log) -> Path:
    deck_path = Path(deck_path).resolve()
    out.mkdir(parents=True, exist_ok=True)
    deck_text = deck_path.read_text()
    parsed = parse_vary(list(vary))
    keys = [k for k, _ in parsed]
    combos = combinations(parsed)
    jobs = max(1, int(jobs))
    if threads is None:
        threads = 1 if scheduler is not None else max(1, (os.cpu_count() or 1) // jobs)
    tasks, rows = [], {}
    code = code_fingerprint()
    for i, combo in enumerate(combos):
        overrides = [*base_overrides, *[f"{k}={v}" for k, v in combo.items()]]
        folder = out / run_folder(combo, overrides)
        key = run_key(deck_text, overrides, code)
        done = _reusable(folder, key)
        if done is not None:
            rows[i] = done
            log(f"[{i + 1}/{len(combos)}] {folder.name}: {done['status']} earlier, reused")
        else:
            tasks.append((i, combo, overrides, folder, key))
    from arlequin.results.summary import atomic_write_text

    atomic_write_text(out / "sweep.json", json.dumps({
        "deck": str(deck_path), "vary": list(vary), "base_overrides": list(base_overrides),
        "version": __version__, "jobs": jobs, "threads": threads, "scheduler": str(scheduler) if scheduler else None,
        "runs": len(combos), "reused": len(combos) - len(tasks)}, indent=1), fsync=False)
    table = out / "sweep.csv"

    def record(task, row):
        i, combo, overrides, folder, key = task
        row = {**combo, **row, "_key": key, "_overrides": overrides}
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / "row.json", json.dumps(_jsonable(row)), fsync=False)
        rows[i] = row
        wt = row.get("wall_time")
        log(f"[{i + 1}/{len(combos)}] {folder.name}: {row['status']}"
            + (f" in {wt:.2f} s" if isinstance(wt, (int, float)) else "")
            + (f", error {row['error']:.3g}" if isinstance(row.get("error"), float) else ""))
        write_table([rows[j] for j in sorted(rows)], keys, table)

    from arlequin.app import calibration
    if tasks and scheduler is None and not os.environ.get(calibration.NO_COST_ENV):
        # measure the cost calibration once, before the runs compete for the cores
        try:
            calibration.load_calibration(threads, log=log)
        except Exception as err:  # noqa: BLE001 - the estimate is optional
            log(f"no cost calibration: {err}")
    if tasks:
        _execute(tasks, deck_path, threads, timeout, jobs, scheduler, record)
    write_table([rows[j] for j in sorted(rows)], keys, table)
    if plot and plot_sweep([rows[j] for j in sorted(rows)], keys, out / "sweep.png", title=deck_path.name) is None:
        (out / "sweep.png").unlink(missing_ok=True)  # nothing to draw: no stale plot either
    return table


def _execute(tasks, deck_path, threads, timeout, jobs, scheduler, record) -> None:
    """Run ``run_one`` for every task on the chosen executor, recording rows as they finish."""
    args = [(str(deck_path), t[2], str(t[3]), threads, timeout) for t in tasks]
    if scheduler is None:
        from concurrent.futures import ThreadPoolExecutor, as_completed

        # threads are enough: each task waits on its own run process
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(run_one, *a): t for a, t in zip(args, tasks)}
            for fut in as_completed(futures):
                record(futures[fut], _result(fut))
        return
    from distributed import Client, as_completed

    client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
    try:
        futures = [client.submit(run_one, *a, pure=False, key=f"arlequin-run-{t[4][:16]}-{time.time_ns()}")
                   for a, t in zip(args, tasks)]
        index = {f.key: t for f, t in zip(futures, tasks)}
        for fut in as_completed(futures):
            record(index[fut.key], _result(fut))
    finally:
        if client is not scheduler:
            client.close()


def _result(fut) -> dict:
    try:
        return fut.result()
    except Exception as err:  # noqa: BLE001 - a lost worker is a failed row, not a failed sweep
        return {"status": "failed", "diagnosis": f"{type(err).__name__}: {err}"}


def _jsonable(row: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


# ----------------------------------------------------------------------------- the plot
