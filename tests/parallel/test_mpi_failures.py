"""Decomposed runs that fail or stop: bad decks, an exception on one rank,
SIGTERM to mpiexec and the restart, an instability (issue 21). A file of its own, so that
pytest-xdist runs it beside tests/parallel/test_mpi_runs.py."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from tests.parallel.test_mpi_runs import MPIEXEC, ROOT, TIMEOUT, _env, _run

pytestmark = pytest.mark.skipif(MPIEXEC is None, reason='needs mpi4py and mpiexec: pip install ".[mpi]"')


def test_a_bad_deck_gives_exit_2_and_one_message_on_two_ranks(tmp_path):
    proc = _run(tmp_path, "bar_mixed", 2, "time.end=-1")
    assert proc.returncode == 2
    assert proc.stderr.count("the deck is not valid") == 1, proc.stderr


def test_an_exception_on_one_rank_ends_the_job_with_its_message(tmp_path):
    script = tmp_path / "fail_on_rank_1.py"
    script.write_text(
        "import sys\n"
        "from arlequin.parallel.comm import world\n"
        "from arlequin.stepping import solver\n"
        "if world().rank == 1:\n"
        "    advance = solver.Stepper.advance\n"
        "    def failing(self, step):\n"
        "        if step == 10:\n"
        "            raise RuntimeError('injected on rank 1')\n"
        "        return advance(self, step)\n"
        "    solver.Stepper.advance = failing\n"
        "from arlequin.cli import main\n"
        "sys.argv[0] = 'arlequin'\n"
        "main()\n")
    t0 = time.monotonic()
    proc = _run(tmp_path / "out", "bar_mixed", 2, script=script)
    assert proc.returncode != 0
    assert "rank 1 of 2: RuntimeError: injected on rank 1" in proc.stderr
    assert time.monotonic() - t0 < TIMEOUT


def _start(out, ranks, *sets, restart=False):
    cmd = [MPIEXEC, "-n", str(ranks), sys.executable, "-m", "arlequin", "run",
           str(ROOT / "decks" / "bar_mixed.yaml"), "-q", "-o", str(out), *[x for a in sets for x in ("--set", a)],
           *(["--restart"] if restart else [])]
    return subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


#: bar_mixed at a coarse SPH spacing (fewer particles to build and step), 12 us, a checkpoint a us
CHECKPOINTED = ("time.end=12e-6", "parts.bar_sph.spacing=0.5mm", "output.fields=null", "output.checkpoint.every=1us")


def test_sigterm_stops_every_rank_at_one_step_and_a_restart_on_as_many_ranks_goes_on_bitwise(tmp_path):
    whole = tmp_path / "whole"
    done = _start(whole, 2, *CHECKPOINTED)
    assert done.wait(timeout=TIMEOUT) == 0, done.stderr.read()
    out = tmp_path / "stopped"
    proc = _start(out, 2, *CHECKPOINTED)
    energy = out / "energy.csv"
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline and (not energy.exists() or len(energy.read_text().splitlines()) < 30):
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 143, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "SIGTERM" and summary["finished"] is False
    assert 0 < summary["steps_taken"] < summary["steps"]
    assert err.count("stopped by SIGTERM") == 1, err
    assert sorted(p.name for p in (out / "ranks").iterdir()) == ["r0", "r1"]
    other = _start(out, 3, *CHECKPOINTED, restart=True)  # another N: refused, the files kept
    _, err = other.communicate(timeout=TIMEOUT)
    assert other.returncode == 2 and "written by a run on 2 ranks" in err, err
    again = _start(out, 2, *CHECKPOINTED, restart=True)
    _, err = again.communicate(timeout=TIMEOUT)
    assert again.returncode == 0, err
    for name in ("probes.csv", "energy.csv", "extrema.csv"):
        assert (out / name).read_bytes() == (whole / name).read_bytes(), name


#: a run that sends itself SIGTERM on rank 0 at a step (the other ranks learn of it when the
#: ranks agree on the stop at the top of the next step)
SELF_STOP = (
    "import os, signal, sys\n"
    "from arlequin.parallel.comm import world\n"
    "from arlequin.stepping import solver\n"
    "if world().rank == 0:\n"
    "    advance = solver.Stepper.advance\n"
    "    def stopping(self, step):\n"
    "        if step == {step}:\n"
    "            os.kill(os.getpid(), signal.SIGTERM)\n"
    "        return advance(self, step)\n"
    "    solver.Stepper.advance = stopping\n"
    "from arlequin.cli import main\n"
    "sys.argv[0] = 'arlequin'\n"
    "main()\n")


@pytest.mark.parametrize("scene", ["fragments", "subcycled", "updated"])
def test_a_stopped_run_of_fragments_subcycles_or_updates_on_two_ranks_restarts_bitwise(tmp_path, scene):
    """The features decomposed last keep their state across a checkpoint on ranks: the particle
    contact's lists and broken-bond distances (rebuilt from the last build's displacements) and
    the friction forces; the subcycle's phase; the reference update's pieces (the whole
    reference gathered into the checkpoint, built again and cut the same way at the restart).
    Stopped by SIGTERM at step 70 (of 133), 21 (of 36) or 20 (of 39, after six updates), then
    restarted on 2 ranks: the straight 2-rank run's tables, byte for byte."""
    from tests.parallel.test_mpi_runs import SUBCYCLED, fragments_deck
    from tests.regression.test_restart import IMPACT_UPDATED

    if scene in ("fragments", "updated"):
        deck = tmp_path / f"{scene}.yaml"
        deck.write_text(fragments_deck(True) if scene == "fragments" else IMPACT_UPDATED)
        stem = str(deck)
        sets, step = (("output.checkpoint.every=5us",), 70) if scene == "fragments" else (("output.fields=null",), 20)
    else:
        stem, sets, step = "bar_mixed", (*SUBCYCLED, "output.checkpoint.every=0.6e-6"), 21
    script = tmp_path / "stop.py"
    script.write_text(SELF_STOP.format(step=step))
    whole, out = tmp_path / "whole", tmp_path / "stopped"
    assert _run(whole, stem, 2, *sets).returncode == 0
    stopped = _run(out, stem, 2, *sets, script=script)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "SIGTERM" and 0 < summary["steps_taken"] < summary["steps"], stopped.stderr
    again = _run(out, stem, 2, *sets, restart=True)
    assert again.returncode == 0, again.stderr
    for name in ("probes.csv", "energy.csv", "extrema.csv"):
        assert (out / name).read_bytes() == (whole / name).read_bytes(), name
    if scene == "updated":
        assert (out / "crater.csv").read_bytes() == (whole / "crater.csv").read_bytes()


def test_an_instability_on_two_ranks_is_diagnosed_as_in_serial_and_exits_3(tmp_path):
    """A step 1.6 x the stable one (bar_mixed at a coarse SPH spacing): the same step, time,
    fastest particle (global index) and cause on two ranks as in the serial run."""
    sets = ("time.end=4e-6", "time.safety=1.6", "time.update_every=0", "parts.bar_sph.spacing=0.5mm")
    errors = []
    for n in (1, 2):
        proc = _run(tmp_path / f"n{n}", "bar_mixed", n, *sets)
        assert proc.returncode == 3, proc.stderr
        errors.append(json.loads((tmp_path / f"n{n}" / "summary.json").read_text())["error"])
    assert errors[0] == errors[1] and errors[0].startswith("unstable at step ")
