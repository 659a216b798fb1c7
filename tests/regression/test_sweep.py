"""Sweeps (local pool and Dask), their table and plot, and the cost prediction of validate.

Every sweep run is a fresh ``arlequin run`` process on a tiny bar (18 x 1 x 1 cells, no field
frames): about 2 s each, mostly interpreter start-up.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os

import pytest
from click.testing import CliRunner

from arlequin.app import calibration, estimate, features
from arlequin.app.sweep import combinations, parse_vary, read_table, run_folder, run_one, sweep
from arlequin.cli import main
from tests.conftest import DECKS

BAR = str(DECKS / "bar_fe.yaml")
TINY = ["parts.bar.mesh.box.cells=[18,1,1]", "output.fields=null"]
CELLS = "parts.bar.mesh.box.cells=[18,1,1],[36,1,1]"


@pytest.fixture(autouse=True)
def _no_calibration(monkeypatch, tmp_path):
    """Runs here do not measure this machine's calibration (an empty cache, estimate off)."""
    monkeypatch.setenv(calibration.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setenv(calibration.NO_COST_ENV, "1")


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """One two-run sweep on the local pool (2 jobs), through the command line."""
    out = tmp_path_factory.mktemp("sweep") / "s"
    env = {calibration.NO_COST_ENV: "1"}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        res = CliRunner().invoke(main, ["sweep", BAR, "--vary", CELLS, "--jobs", "2", "-o", str(out),
                                        *sum((["--set", s] for s in TINY), [])], catch_exceptions=False)
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    assert res.exit_code == 0, res.output
    return out, res.output


# ----------------------------------------------------------------------------- the cross product
def test_vary_keeps_bracketed_lists_and_refuses_malformed_items():
    assert parse_vary([CELLS, "time.safety=0.5,0.9"]) == [
        ("parts.bar.mesh.box.cells", ["[18,1,1]", "[36,1,1]"]), ("time.safety", ["0.5", "0.9"])]
    assert parse_vary(["couplings.0.weights={a: 0.5, b: 0.5},{a: 0.9, b: 0.1}"])[0][1] == [
        "{a: 0.5, b: 0.5}", "{a: 0.9, b: 0.1}"]
    combos = combinations(parse_vary(["a=1,2", "b=x,y,z"]))
    assert len(combos) == 6 and combos[0] == {"a": "1", "b": "x"} and combos[-1] == {"a": "2", "b": "z"}
    for bad in ("noequals", "=1,2", "a=", "a=[1,2", "a=1]"):
        with pytest.raises(ValueError):
            parse_vary([bad])
    with pytest.raises(ValueError, match="twice"):
        parse_vary(["a=1", "a=2"])
    # folders are readable and distinct for distinct overrides
    f1 = run_folder({"parts.bar.mesh.box.cells": "[18,1,1]"}, ["x=[18,1,1]"])
    f2 = run_folder({"parts.bar.mesh.box.cells": "[18,1,1]"}, ["y=1", "x=[18,1,1]"])
    assert f1.startswith("cells-18-1-1_") and f1 != f2


def test_bad_vary_or_bad_base_deck_exits_2_before_any_run(tmp_path):
    out = tmp_path / "s"
    res = CliRunner().invoke(main, ["sweep", BAR, "--vary", "time.safety", "-o", str(out)])
    assert res.exit_code == 2 and "KEY=V1,V2" in res.output
    res = CliRunner().invoke(main, ["sweep", BAR, "--vary", "time.safety=0.5", "-o", str(out),
                                    "--set", "materials.concrete.density=-1"])
    assert res.exit_code == 2 and "materials.concrete.density" in res.output
    assert not out.exists()


# ----------------------------------------------------------------------------- table and plot
def test_sweep_table_has_the_varied_values_the_reference_error_and_the_wall_time(local_sweep):
    out, log = local_sweep
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    header = list(rows[0])
    assert header[:4] == ["parts.bar.mesh.box.cells", "status", "error", "wall_time"]
    for col in ("steps", "elements", "nodes", "centre_1_time", "err_centre_2_value", "folder", "diagnosis"):
        assert col in header
    assert [r["parts.bar.mesh.box.cells"] for r in rows] == ["[18,1,1]", "[36,1,1]"]
    assert [r["status"] for r in rows] == ["finished", "finished"]
    assert [int(r["elements"]) for r in rows] == [18, 36]
    err = [float(r["error"]) for r in rows]
    # the error is the largest |relative error| of the two reference extrema; halving the
    # element size of this second-order scheme cuts it by > 3 (2.6 % -> 0.12 %)
    assert 0 < err[1] < err[0] / 3 < 0.02
    for r in rows:
        summary = json.loads((out / r["folder"] / "summary.json").read_text())
        assert float(r["wall_time"]) == summary["wall_time"] > 0
        assert int(r["steps"]) == summary["steps"]
        assert float(r["process_time"]) > float(r["wall_time"])
    png = (out / "sweep.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "plot:" in log and "table:" in log


def test_rerunning_the_same_sweep_reuses_finished_runs_and_runs_only_new_ones(local_sweep):
    out, _ = local_sweep
    stamps = {p: p.stat().st_mtime_ns for p in out.glob("*/summary.json")}
    log = []
    sweep(BAR, [CELLS], out, jobs=2, base_overrides=TINY, plot=False, log=log.append)
    assert sum("reused" in line for line in log) == 2
    assert {p: p.stat().st_mtime_ns for p in out.glob("*/summary.json")} == stamps
    # a changed base override is another run: nothing is reused for it
    log.clear()
    sweep(BAR, ["parts.bar.mesh.box.cells=[18,1,1]"], out, base_overrides=[*TINY, "time.end=12e-6"],
          plot=False, log=log.append)
    assert not any("reused" in line for line in log) and any("finished" in line for line in log)
    # and the first sweep again: its table is rebuilt from the reused rows alone
    log.clear()
    sweep(BAR, [CELLS], out, jobs=2, base_overrides=TINY, plot=False, log=log.append)
    assert sum("reused" in line for line in log) == 2
    assert [r["status"] for r in read_table(out / "sweep.csv")] == ["finished", "finished"]


def test_a_changed_program_source_is_not_reused(tmp_path, monkeypatch):
    import arlequin.app.sweep as sw

    out = tmp_path / "s"
    log = []
    sweep(BAR, ["materials.concrete.density=-1"], out, base_overrides=TINY, plot=False, log=log.append)
    sweep(BAR, ["materials.concrete.density=-1"], out, base_overrides=TINY, plot=False, log=log.append)
    assert sum("reused" in line for line in log) == 1
    monkeypatch.setattr(sw, "code_fingerprint", lambda: "another solver")
    log.clear()
    sweep(BAR, ["materials.concrete.density=-1"], out, base_overrides=TINY, plot=False, log=log.append)
    assert not any("reused" in line for line in log)


def test_failed_runs_are_rows_with_their_diagnosis_and_the_sweep_completes(tmp_path):
    out = tmp_path / "s"
    table = sweep(BAR, ["time.safety=0.9,3.0", "materials.concrete.density=2300,-1"], out, jobs=2,
                  base_overrides=TINY, log=lambda m: None)
    rows = read_table(table)
    status = {(r["time.safety"], r["materials.concrete.density"]): r for r in rows}
    assert status[(0.9, 2300.0)]["status"] == "finished"
    unstable = status[(3.0, 2300.0)]
    assert unstable["status"] == "unstable"
    assert "x the stable estimate" in unstable["diagnosis"] and "dt = " in unstable["diagnosis"]
    for safety in (0.9, 3.0):
        bad = status[(safety, -1.0)]
        assert bad["status"] == "deck_error" and "materials.concrete.density" in bad["diagnosis"]
    # unstable and deck-error rows are final: a second sweep reuses all four
    log = []
    sweep(BAR, ["time.safety=0.9,3.0", "materials.concrete.density=2300,-1"], out, base_overrides=TINY,
          plot=False, log=log.append)
    assert sum("reused" in line for line in log) == 4


def test_a_run_past_its_timeout_is_a_timeout_row_and_is_run_again_later(tmp_path):
    row = run_one(BAR, TINY, str(tmp_path / "t"), threads=1, timeout=0.05)
    assert row["status"] == "timeout" and "0.05" in row["diagnosis"]


# ----------------------------------------------------------------------------- Dask
def test_dask_local_cluster_gives_the_same_rows_as_the_local_pool(local_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    out_local, _ = local_sweep
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        assert len(client.scheduler_info()["workers"]) == 2
        table = sweep(BAR, [CELLS], tmp_path / "dask", base_overrides=TINY, scheduler=cluster.scheduler_address,
                      log=lambda m: None)
    dask_rows = read_table(table)
    local_rows = read_table(out_local / "sweep.csv")
    assert [r["status"] for r in dask_rows] == ["finished", "finished"]
    for a, b in zip(dask_rows, local_rows):
        for k in ("centre_1_time", "centre_1_value", "centre_2_time", "centre_2_value", "error", "steps"):
            assert a[k] == b[k], k  # deterministic runs: the same figures bit for bit
    assert (tmp_path / "dask" / "sweep.png").exists()


# ----------------------------------------------------------------------------- cost prediction
def _fake_calibration(threads: int, **over) -> calibration.Calibration:
    base = dict(version=calibration.__version__, threads=threads, created="test", base=1e-4, zone=1e-5, point=1e-8,
                fe_elem={"hex8_reduced/serial": 1e-7, "hex8_reduced/parallel": 5e-8,
                         "hex8_full/serial": 4e-7, "hex8_full/parallel": 2e-7},
                sph_particle=1e-7, sph_pair=1e-8, sph_pair_hourglass=1e-8, sph_pair_viscosity=5e-9,
                sph_zone=1e-4, cpl=1e-5, cpl_nnz=1e-8, probe=1e-6, frame=1e-3, frame_value=1e-8, close=0.01,
                first_call={"fe": 0.2, "sph": 0.01, "mixed": 0.05})
    base.update(over)
    return calibration.Calibration(**base)


def test_calibration_is_cached_per_version_and_thread_count_and_measured_again_when_missing(monkeypatch):
    calls = []

    def fake(threads=None, log=None):
        calls.append(threads)
        return _fake_calibration(threads or 1)

    monkeypatch.setattr(calibration, "calibrate", fake)
    path = calibration.calibration_path(3)
    assert path.parent == calibration.cache_dir() and f"v{calibration.__version__}" in path.name and path.name.endswith("-t3.json")
    assert calibration.load_calibration(3, calibrate_if_missing=False) is None and calls == []
    first = calibration.load_calibration(3)
    assert calls == [3] and path.exists()
    assert calibration.load_calibration(3) == first and calls == [3]  # read back, not measured again
    calibration.load_calibration(1)
    assert calls == [3, 1]  # another thread count is another file
    path.write_text("{not json")
    calibration.load_calibration(3)
    assert calls == [3, 1, 3]  # a corrupt file is measured again


def test_run_summary_records_the_predicted_wall_time_and_the_measured_ratio(monkeypatch, tmp_path):
    from arlequin.deck import load_deck

    monkeypatch.delenv(calibration.NO_COST_ENV)
    cal = _fake_calibration(calibration.numba_threads())
    path = calibration.calibration_path()
    path.parent.mkdir(parents=True)
    path.write_text(cal.to_json())
    # `arlequin run` records the estimate (the runner itself does not: arlequin.app.estimate)
    res = CliRunner().invoke(main, ["run", BAR, "-q", "-o", str(tmp_path / "r"), *sum((["--set", t] for t in TINY), [])],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    d = load_deck(BAR, TINY)
    on_disk = s = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert on_disk["finished"] is True
    est = estimate.predict(d, _model(d), on_disk["wall_time_phases"]["build"], cal, load_others=0.0)
    assert on_disk["predicted_wall_time"] == pytest.approx(est.wall_time, rel=1e-12)
    assert on_disk["wall_time_over_predicted"] == pytest.approx(on_disk["wall_time"] / est.wall_time, rel=1e-12)
    c = on_disk["cost"]
    assert c["loop_time_over_predicted"] == pytest.approx(on_disk["loop_time"] / c["predicted_loop_time"], rel=1e-12)
    # the estimate: build (measured) + first call + steps x step + close, step from the unit costs
    step = cal.base + cal.point * 76 + 18 * cal.fe_elem["hex8_reduced/serial"]
    assert est.step == pytest.approx(step, rel=1e-12)
    assert est.wall_time == pytest.approx(est.build + cal.first_call["fe"] + s["steps"] * step + cal.close, rel=1e-12)


def _model(deck):
    from arlequin.model.builder import build_model

    return build_model(deck)


def test_validate_prints_sizes_step_memory_and_the_wall_time_estimate(monkeypatch):
    path = calibration.calibration_path()
    path.parent.mkdir(parents=True)
    path.write_text(_fake_calibration(calibration.numba_threads()).to_json())
    res = CliRunner().invoke(main, ["validate", BAR], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    for word in ("nodes        1332", "elements     900", "dt stable", "steps        89", "memory", "fields       23 frames",
                 "wall time", "s predicted", "present load", str(path)):
        assert word in res.output, word


@pytest.mark.parametrize("every,end", [(1e-6, 5e-6), (0.7e-6, 5e-6), (2.5e-7, 3e-6)])
def test_predicted_frames_are_the_frames_a_run_writes(run_deck_with, tmp_path, every, end):
    d, s = run_deck_with("bar_fe.yaml", "parts.bar.mesh.box.cells=[6,1,1]", f"output.fields.every={every!r}",
                         f"time.end={end!r}", out=tmp_path / "f")
    m = _model(d)
    assert features.frames_of(d, m.n_steps, m.dt) == s["field_frames"]
    feat = features.features(d, m)
    # displacement, velocity (3 per node) and stress (9 per element: fields.h5 writes the full
    # tensor, arlequin/results/fields.py) of 28 nodes and 6 elements
    assert feat["frame_values"] == 2 * 3 * 28 + 9 * 6


def test_memory_estimate_matches_what_the_model_allocates():
    import tracemalloc

    from arlequin.deck import load_deck
    from arlequin.model.builder import build_model

    deck = load_deck(BAR, ["output.fields=null"])
    build_model(deck)  # warm: numba and caches allocate on a first build
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    model = build_model(deck)
    held = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    est = features.memory_bytes(model)
    assert 0.7 * held < est <= 1.05 * held, (est, held)


def test_real_calibration_measures_finite_unit_costs(monkeypatch):
    cal = calibration.calibrate(1)
    for f in dataclasses.fields(cal):
        v = getattr(cal, f.name)
        for x in (v.values() if isinstance(v, dict) else [v]):
            if isinstance(x, float):
                assert math.isfinite(x) and x >= 0, f.name
    assert cal.base > 0 and cal.sph_pair > 0 and cal.first_call["fe"] > 0
    assert all(v > 0 for v in cal.fe_elem.values())
    assert cal.seconds > 0  # (its duration is not asserted: a loaded machine took 120 s)


# ----------------------------------------------------------------------------- runs that die, one sweep per folder
def _kill_when_started(folder, marker: str, sig: int, found: list, timeout: float = 60.0) -> None:
    """Send ``sig`` to the run of this sweep (a child of this process writing under ``folder``)
    whose command line holds ``marker``, as a user or the kernel would; record its pid."""
    import time
    from pathlib import Path

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                ppid = int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1])
                cmd = (proc / "cmdline").read_bytes().decode(errors="replace").split("\0")
            except (OSError, ValueError, IndexError):
                continue
            if ppid == os.getpid() and marker in cmd and any(a.startswith(str(folder)) for a in cmd):
                os.kill(int(proc.name), sig)
                found.append(int(proc.name))
                return
        time.sleep(0.01)


def test_a_run_killed_by_a_signal_is_a_failed_row_and_a_rerun_redoes_only_failed_and_missing_runs(tmp_path):
    import signal
    import threading

    out = tmp_path / "s"
    found: list = []
    # the second run is killed by SIGKILL as soon as it starts (its start-up alone takes > 1 s)
    killer = threading.Thread(target=_kill_when_started, args=(out, "time.end=12e-6", signal.SIGKILL, found))
    killer.start()
    table = sweep(BAR, ["time.end=6e-6,12e-6"], out, jobs=1, base_overrides=TINY, plot=False, log=lambda m: None)
    killer.join()
    assert found, "the run to kill was never seen"
    rows = {r["time.end"]: r for r in read_table(table)}
    assert rows[6e-6]["status"] == "finished"
    assert rows[12e-6]["status"] == "failed" and rows[12e-6]["diagnosis"].startswith("killed by SIGKILL")
    # the same sweep again: the finished run is reused, only the failed one runs
    log: list = []
    sweep(BAR, ["time.end=6e-6,12e-6"], out, jobs=1, base_overrides=TINY, plot=False, log=log.append)
    assert sum("reused" in line for line in log) == 1
    assert [r["status"] for r in read_table(table)] == ["finished", "finished"]
    # a run whose row is missing (its folder deleted) is run again, the other reused
    folder = out / read_table(table)[0]["folder"]
    stamp = (out / read_table(table)[1]["folder"] / "summary.json").stat().st_mtime_ns
    (folder / "row.json").unlink()
    log.clear()
    sweep(BAR, ["time.end=6e-6,12e-6"], out, jobs=1, base_overrides=TINY, plot=False, log=log.append)
    reused = [line for line in log if "reused" in line]
    assert len(reused) == 1 and folder.name not in reused[0]
    assert (out / read_table(table)[1]["folder"] / "summary.json").stat().st_mtime_ns == stamp
    assert [r["status"] for r in read_table(table)] == ["finished", "finished"]


def test_a_run_that_runs_out_of_memory_is_a_failed_out_of_memory_row(tmp_path, monkeypatch):
    import sys

    import arlequin.app.sweep as sw

    # a worker whose allocation fails under an address-space limit, as a run past the memory
    # it was given does (MemoryError, exit status 1)
    grab = ("import resource; resource.setrlimit(resource.RLIMIT_AS, (2**30, 2**30)); "
            "x = bytearray(2**31)")
    monkeypatch.setattr(sw, "run_command", lambda deck, overrides, out: [sys.executable, "-c", grab])
    row = run_one(BAR, TINY, str(tmp_path / "m"))
    assert row["status"] == "failed" and row["diagnosis"].startswith("out of memory (exit status 1)")
    assert "MemoryError" in row["diagnosis"]


@pytest.mark.parametrize("rc, stderr, oom, expected", [
    (-9, "", True, "out of memory (killed by SIGKILL"),
    (-9, "", False, "killed by SIGKILL"),
    (-15, "", False, "killed by SIGTERM"),
    (-11, "", False, "killed by SIGSEGV"),
    (143, "error: stopped", False, "stopped by SIGTERM (exit status 143)"),
    (130, "", False, "stopped by SIGINT (exit status 130)"),
    (2, "parts.bar.spacing: ... more memory than this machine has (1 GiB available)", False,
     "out of memory: refused before the run"),
    (1, "numpy._core._exceptions._ArrayMemoryError: Unable to allocate 7.1 PiB", False, "out of memory (exit status 1)"),
    (2, "parts.bar.spacing: must be > 0", False, None),
    (0, "", False, None),
    (3, "", False, None),
])
def test_every_way_a_run_dies_has_its_reason(rc, stderr, oom, expected):
    from arlequin.app.sweep import failure

    got = failure(rc, stderr, oom)
    assert (got is None) if expected is None else got.startswith(expected), got


def test_a_second_sweep_on_one_folder_is_refused_and_a_dead_holders_lock_is_taken_over(tmp_path):
    import signal
    import subprocess
    import sys

    from arlequin.app.sweep_lock import SweepLock, SweepLocked
    from tests.children import read_lines

    out = tmp_path / "s"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom arlequin.app.sweep_lock import SweepLock\n"
         "lock = SweepLock(sys.argv[1]).acquire()\nprint('held', flush=True)\ntime.sleep(120)", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert read_lines(holder, 1) == ["held"]
        record = json.loads((out / SweepLock.NAME).read_text())
        assert record["pid"] == holder.pid and record["start"] and record["host"]
        with pytest.raises(SweepLocked, match=f"in use by another sweep \\(pid {holder.pid} "):
            sweep(BAR, ["materials.concrete.density=-1"], out, base_overrides=TINY, plot=False, log=lambda m: None)
        res = CliRunner().invoke(main, ["sweep", BAR, "--vary", "materials.concrete.density=-1", "-o", str(out)])
        assert res.exit_code == 2 and f"pid {holder.pid}" in res.output and "another --output" in res.output
        assert not (out / "sweep.csv").exists()
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.communicate(timeout=30)
    # the holder died without removing its lock file: the next sweep takes it over and runs
    assert (out / SweepLock.NAME).exists()
    table = sweep(BAR, ["materials.concrete.density=-1"], out, base_overrides=TINY, plot=False, log=lambda m: None)
    assert [r["status"] for r in read_table(table)] == ["deck_error"]
    assert not (out / SweepLock.NAME).exists()  # released at the end


def test_a_lock_record_is_alive_only_for_the_same_pid_and_start_time():
    import socket
    import subprocess
    import sys

    from arlequin.app.sweep_lock import _alive, _process_start

    me = {"pid": os.getpid(), "start": _process_start(os.getpid()), "host": socket.gethostname()}
    assert _alive(me)
    assert not _alive({**me, "start": "0"})  # a recycled pid: another process
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    assert not _alive({**me, "pid": int(dead.stdout)})
    assert _alive({**me, "host": "another-host"})  # cannot be checked from here: kept
