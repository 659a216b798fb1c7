"""A run killed with SIGKILL half-way leaves readable fields with every frame written before."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import h5py

from tests.conftest import DECKS


def _frames_in_xdmf(path):
    root = ET.parse(path).getroot()
    return [g for g in root.iter("Grid") if g.get("GridType") == "Collection" and g.get("CollectionType") == "Temporal"][0]


def test_sigkill_half_way_leaves_fields_readable_with_every_frame_written(tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "arlequin", "run", str(DECKS / "bar_fe.yaml"), "-q", "-o", str(out),
           "--set", "time.end=2e-3", "--set", "output.fields.every=2e-7"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    xdmf = out / "fields.xdmf"
    seen = 0
    deadline = time.time() + 240
    try:
        while time.time() < deadline and proc.poll() is None:
            if xdmf.exists():
                try:
                    seen = len(list(_frames_in_xdmf(xdmf)))
                except ET.ParseError:
                    seen = 0  # replaced atomically, so this should not happen
                    raise
                if seen >= 5:
                    break
            time.sleep(0.05)
        assert proc.poll() is None, "the run ended before it could be killed"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert seen >= 5
    frames = list(_frames_in_xdmf(xdmf))
    assert len(frames) >= seen
    with h5py.File(out / "fields.h5", "r") as f:
        names = []
        f.visit(names.append)
        assert names
    # every DataItem the XDMF points at exists in the HDF5 file
    with h5py.File(out / "fields.h5", "r") as f:
        for item in ET.parse(xdmf).getroot().iter("DataItem"):
            if item.get("Format") == "HDF":
                _, dset = item.text.strip().split(":", 1)
                assert dset in f
    summary = (out / "summary.json").read_text()
    assert '"finished": false' in summary


# ----------------------------------------------------------------------------- 20 random moments
#: small runs of the shipped decks (and the impact scene), each with frames, rows and checkpoints
KILL_SCENES = {
    "bar_fe": ["time.end=6e-6", "output.fields.every=0.5e-6", "output.checkpoint.every=1e-6"],
    "bar_sph": ["time.end=3e-6", "parts.bar.spacing=0.8 mm", "output.fields.every=0.25e-6",
                "output.checkpoint.every=0.5e-6"],
    "bar_mixed": ["time.end=4e-6", "parts.bar_fe.mesh.box.cells=[10,2,2]",
                  'parts.bar_sph.region.box.min=["22.5 mm",0,0]', 'couplings.0.overlap.box.min=["22.5 mm",0,0]',
                  "parts.bar_sph.spacing=0.5 mm", "output.fields.every=0.3e-6", "output.checkpoint.every=0.5e-6"],
    "beam_fe": ["time.end=8e-6", "parts.beam.mesh.box.cells=[24,3,3]", "output.fields.every=0.5e-6",
                "output.checkpoint.every=1e-6"],
    "beam_linear_fe": ["time.end=8e-6", "parts.beam.mesh.box.cells=[24,3,3]", "output.fields.every=0.5e-6",
                       "output.checkpoint.every=1e-6"],
    "beam_mixed": ["time.end=5e-6", "parts.clamp_sph.spacing=0.5 mm", "output.fields.every=0.4e-6",
                   "output.checkpoint.every=1e-6"],
    "beam_linear_mixed": ["time.end=5e-6", "parts.clamp_sph.spacing=0.5 mm", "output.fields.every=0.4e-6",
                          "output.checkpoint.every=1e-6"],
    "impact": [],
}
MOMENTS = 20


def _impact_text() -> str:
    from tests.regression.test_restart import IMPACT

    return IMPACT


def _child(scene: str, out: str, conn) -> None:
    """Run one scene in a forked child and report every write that has returned: ("frame", frames
    in fields.h5), (table name, bytes handed to the OS), ("checkpoint", step)."""
    from arlequin.app import runner
    from arlequin.deck import load_deck, load_deck_text
    from arlequin.results.fields import FieldWriter
    from arlequin.results.tables import CSVTable

    write_frame, flush, write_checkpoint = FieldWriter.write_frame, CSVTable.flush, runner.write_checkpoint

    def frame(self, t, data):
        write_frame(self, t, data)
        conn.send(("frame", self.frames_written))

    def flushed(self, *, fsync=False):
        flush(self, fsync=fsync)
        conn.send((self.path.name, self.bytes_written))

    def checkpointed(out_dir, arrays, meta):
        path = write_checkpoint(out_dir, arrays, meta)
        conn.send(("checkpoint", int(arrays["step"])))
        return path

    FieldWriter.write_frame, CSVTable.flush, runner.write_checkpoint = frame, flushed, checkpointed
    if scene == "impact":
        deck = load_deck_text(_impact_text(), out)
    else:
        deck = load_deck(DECKS / f"{scene}.yaml", KILL_SCENES[scene])
    conn.send(("start", 0))
    runner.run_deck(deck, out, quiet=True)
    conn.send(("end", 0))


def _check_readable(out, reported: dict) -> None:
    """Every file in ``out`` reads back, and holds at least what the child saw written."""
    from arlequin.results.fields import read_fields
    from arlequin.results.tables import read_table
    from arlequin.stepping.checkpoint import checkpoints, read_checkpoint

    if (out / "summary.json").exists():
        import json

        assert json.loads((out / "summary.json").read_text())["deck_sha256"]
    frames = reported.get("frame", 0)
    if frames or (out / "fields.h5").exists():
        series = read_fields(out)
        assert series.times.size >= frames
        xdmf = out / "fields.xdmf"
        assert len(list(_frames_in_xdmf(xdmf))) >= frames
        with h5py.File(out / "fields.h5", "r") as f:
            for item in ET.parse(xdmf).getroot().iter("DataItem"):
                if item.get("Format") == "HDF" and item.text.strip().startswith("fields.h5:"):
                    assert item.text.strip().split(":", 1)[1] in f
    for name in ("probes.csv", "energy.csv"):
        if name in reported:
            data = (out / name).read_bytes()
            assert len(data) >= reported[name] and data[: reported[name]].endswith(b"\n"), name
            header, rows = read_table(out / name)
            assert header and all(len(r) == len(header) for r in rows), name
            assert len(rows) >= data[: reported[name]].count(b"\n") - 1, name
    found = checkpoints(out)
    # the older one is removed once the newer is in place (renamed and its folder synced): a kill
    # in between leaves both, each whole, and never a third
    assert len(found) <= 2
    if "checkpoint" in reported:
        assert found and int(found[-1].stem.split("-")[1]) >= reported["checkpoint"]
    for path in found:
        _, arrays = read_checkpoint(path, {})
        assert int(arrays["step"]) == int(path.stem.split("-")[1])


def test_sigkill_at_20_random_moments_leaves_every_file_readable_with_all_written_before(tmp_path, monkeypatch):
    """Each moment: a child forked from a warm server runs a scene; after a random number of its
    writes have returned (0 to 9: the build included) and a random 0-30 ms more, SIGKILL."""
    import multiprocessing as mp
    import random

    ctx = mp.get_context("forkserver")
    # the server builds every scene once (tests/regression/kill_warm.py), each child forks from
    # it; numba's workqueue threads survive a fork (GNU OpenMP's abort the child)
    monkeypatch.setenv("NUMBA_THREADING_LAYER", "workqueue")
    ctx.set_forkserver_preload(["tests.regression.kill_warm"])
    rng = random.Random("sigkill-moments")
    scenes = list(KILL_SCENES)
    mid_run = 0
    for i in range(MOMENTS):
        scene = scenes[i % len(scenes)]
        after_events, delay = rng.randrange(0, 10), rng.uniform(0.0, 0.03)
        out = tmp_path / f"{i:02d}-{scene}"
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(scene, str(out), child))
        proc.start()
        child.close()
        reported: dict = {}
        events = 0
        deadline = time.monotonic() + 60
        try:
            while events <= after_events and "end" not in reported:
                assert time.monotonic() < deadline, f"{scene}: no progress"
                if parent.poll(0.5):
                    kind, value = parent.recv()
                    reported[kind] = value
                    events += kind not in ("start",)
            time.sleep(delay)
            alive = proc.is_alive()
            os.kill(proc.pid, signal.SIGKILL)
        finally:
            proc.join(30)
        while parent.poll():  # what the child saw written before it died
            try:
                kind, value = parent.recv()
            except EOFError:
                break
            reported[kind] = value
        mid_run += alive and "end" not in reported
        assert proc.exitcode in (0, -signal.SIGKILL), (scene, proc.exitcode)
        _check_readable(out, reported)
    assert mid_run >= MOMENTS // 2  # most moments land during the run, not after it
