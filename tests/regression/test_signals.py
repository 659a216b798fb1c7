"""SIGINT and SIGTERM stop a run cleanly: the step ends, a checkpoint and every result file are
written, summary.json says ``finished: false, stopped: <signal>``, the exit status is 128 + the
signal number with one line on stderr; and the handlers are put back after the run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from arlequin.app.runner import run_deck
from arlequin.deck import load_deck
from arlequin.results.fields import read_fields
from arlequin.results.tables import read_numeric_table, read_table
from arlequin.stepping.checkpoint import read_checkpoint
from arlequin.stepping.solver import Stepper
from tests.conftest import DECKS

#: long enough (8000 steps) never to end before the signal; a frame every 80 steps shows progress
LONG = ["--set", "time.end=2e-3", "--set", "output.fields.every=2e-5", "--set", "output.checkpoint.every=1e-5"]


def _frames(xdmf) -> int:
    try:
        root = ET.parse(xdmf).getroot()
    except (OSError, ET.ParseError):
        return 0
    return max((len(list(g)) for g in root.iter("Grid") if g.get("CollectionType") == "Temporal"), default=0)


def _started(tmp_path, name):
    out = tmp_path / name
    cmd = [sys.executable, "-m", "arlequin", "run", str(DECKS / "bar_fe.yaml"), "-q", "-o", str(out), *LONG]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "NUMBA_NUM_THREADS": "2"})
    deadline = time.monotonic() + 120
    while _frames(out / "fields.xdmf") < 2:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run wrote no frame in 120 s"
        time.sleep(0.02)
    return proc, out


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_ends_the_step_writes_checkpoint_and_results_and_exits_128_plus_signal(tmp_path, sig, status):
    proc, out = _started(tmp_path, sig.name)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == status, (stdout, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"arlequin: stopped by {sig.name} at step "), stderr
    assert "Traceback" not in stderr
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["finished"], summary["stopped"]) == (False, sig.name)
    step = summary["steps_taken"]
    assert 0 < step < summary["steps"] and isinstance(summary["wall_time"], float)
    # the checkpoint of the step where the run stopped, and every result file, complete
    assert summary["checkpoint"] == f"checkpoint-{step:09d}.npz"
    meta, arrays = read_checkpoint(out / summary["checkpoint"], {"deck_sha256": summary["deck_sha256"]})
    assert meta["step"] == int(arrays["step"]) == step
    assert read_table(out / "extrema.csv")[0] == ["probe", "n", "kind", "time", "value"]
    _, energy = read_numeric_table(out / "energy.csv")
    _, probes = read_numeric_table(out / "probes.csv")
    dt = summary["dt"]
    # energy rows at every step up to the last one sampled, step - 1 (the stop comes before the sample of `step`)
    assert energy.shape[0] == step and np.allclose(energy[:, 0], np.arange(step) * dt, rtol=1e-12, atol=0)
    assert probes.shape[0] == step
    fields = read_fields(out)
    assert fields.times.size == summary["field_frames"] == _frames(out / "fields.xdmf") >= 2


def test_run_puts_the_previous_signal_handlers_back(tmp_path):
    def mine(signum, frame):
        pass

    before = signal.signal(signal.SIGTERM, mine)
    # whatever SIGINT had (Python's default_int_handler, or SIG_IGN in a shell's background job)
    sigint = signal.getsignal(signal.SIGINT)
    try:
        deck = load_deck(DECKS / "bar_fe.yaml", ["time.end=1e-6", "output.fields=null"])
        run_deck(deck, tmp_path / "out", quiet=True)
        assert signal.getsignal(signal.SIGTERM) is mine
        assert signal.getsignal(signal.SIGINT) is sigint
    finally:
        signal.signal(signal.SIGTERM, before)


def test_sigterm_without_checkpoint_key_still_writes_every_result_file(tmp_path, monkeypatch):
    deck = load_deck(DECKS / "bar_fe.yaml", ["time.end=4e-6"])
    original = Stepper.advance

    def advance(stepper, n):
        if n == 5:
            os.kill(os.getpid(), signal.SIGTERM)
        original(stepper, n)

    monkeypatch.setattr(Stepper, "advance", advance)
    s = run_deck(deck, tmp_path / "out", quiet=True)
    assert (s["finished"], s["stopped"], s["steps_taken"], s["checkpoint"]) == (False, "SIGTERM", 6, None)
    assert not list((tmp_path / "out").glob("checkpoint-*"))
    for name in ("summary.json", "probes.csv", "energy.csv", "extrema.csv", "fields.h5", "fields.xdmf"):
        assert (tmp_path / "out" / name).exists(), name
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["stopped"] == "SIGTERM"
