"""Output that cannot be written stops the run with exit 4 and a message naming the file, and
everything written before stays readable; a folder never mixes the results of two decks."""

from __future__ import annotations

import ctypes
import json
import os
import resource
import signal
import subprocess
import sys

import pytest
from click.testing import CliRunner

from arlequin.cli import main
from arlequin.results.tables import read_numeric_table
from tests.conftest import DECKS, ROOT

#: fields off, an energy row every step (~300 bytes) for 800 steps: the table outgrows 64 kB
GROWING = ["--set", "time.end=2e-4", "--set", "output.fields=null"]


#: capabilities by which root writes through mode bits: CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, CAP_FOWNER
_DAC_CAPABILITIES = (1, 2, 3)
_PR_CAPBSET_DROP = 24


def _drop_dac_capabilities() -> None:
    """In a child about to exec, as root: drop the capabilities that ignore mode bits from the
    bounding set, so that the program it runs meets file permissions as any user does."""
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in _DAC_CAPABILITIES:
        if libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _arlequin(args, limit=None, honour_modes=False, cwd=None):
    """``python -m arlequin ARGS`` in a child with a file-size limit (bytes), and, with
    ``honour_modes``, without root's right to write through mode bits."""

    def setup():
        if limit is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        if honour_modes and os.geteuid() == 0:
            _drop_dac_capabilities()

    env = {**os.environ, "NUMBA_NUM_THREADS": "2", "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "arlequin", *map(str, args)], preexec_fn=setup,
                          capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


def test_disk_filling_up_mid_run_exits_4_naming_the_file_and_keeps_the_rows_written(tmp_path):
    out = tmp_path / "full"
    res = _arlequin(["run", DECKS / "bar_fe.yaml", "-q", "-o", out, *GROWING], limit=64 * 1024)
    assert res.returncode == 4, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and not ln.startswith("warning:")]
    assert lines == [f"error: the run stopped: cannot write {out / 'energy.csv'}: File too large"], res.stderr
    # the rows handed over before the failure read back, complete
    header, rows = read_numeric_table(out / "energy.csv")
    assert header[0] == "time" and 100 < rows.shape[0] < 800
    _, probes = read_numeric_table(out / "probes.csv")
    assert probes.shape[0] >= 1
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["finished"], summary["stopped"]) == (False, "output")
    assert "energy.csv" in summary["error"] and "File too large" in summary["error"]


def test_fields_file_larger_than_the_disk_allows_exits_4_before_the_first_step(tmp_path):
    out = tmp_path / "small"
    res = _arlequin(["run", DECKS / "bar_fe.yaml", "-q", "-o", out, "--set", "time.end=2e-5"], limit=200_000)
    assert res.returncode == 4, res.stderr
    assert f"cannot write {out / 'fields.h5'}" in res.stderr and "Traceback" not in res.stderr
    assert len([ln for ln in res.stderr.splitlines() if ln.strip() and not ln.startswith("warning:")]) == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] == "output" and "fields.h5" in summary["error"]
    assert not list(out.glob(".arlequin-tmp-*"))  # the half-built file is gone


@pytest.mark.skipif(sys.platform != "linux", reason="drops root's capabilities with Linux prctl")
def test_read_only_output_folder_exits_4_naming_the_file(tmp_path):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    try:
        res = _arlequin(["run", DECKS / "bar_fe.yaml", "-q", "-o", out, "--set", "time.end=2e-6"], honour_modes=True)
        assert res.returncode == 4, res.stderr
        lines = [ln for ln in res.stderr.splitlines() if ln.strip() and not ln.startswith("warning:")]
        assert lines == [f"error: the run stopped: cannot write {out / 'summary.json'}: Permission denied"]
        assert list(out.iterdir()) == []
    finally:
        out.chmod(0o755)


# ----------------------------------------------------------------------------- one deck per folder
SHORT = ["--set", "time.end=2e-6", "--set", "output.fields=null"]


def _invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_folder_with_another_decks_results_is_refused_with_exit_2_and_left_as_it_was(tmp_path):
    out = tmp_path / "out"
    assert _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", out, "--set", "time.end=2e-6").exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    res = _invoke("run", DECKS / "beam_linear_fe.yaml", "-q", "-o", out, *SHORT)
    assert res.exit_code == 2, res.output
    assert "holds the results of another deck" in res.output and "--force" in res.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_force_replaces_another_decks_results_leaving_none_of_its_files(tmp_path):
    out = tmp_path / "out"
    assert _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", out, "--set", "time.end=2e-6",
                   "--set", "output.checkpoint.every=1e-6").exit_code == 0
    assert (out / "fields.h5").exists() and list(out.glob("checkpoint-*.npz"))
    (out / "notes.txt").write_text("mine")  # not a result file: kept
    res = _invoke("run", DECKS / "beam_linear_fe.yaml", "-q", "-o", out, *SHORT, "--force")
    assert res.exit_code == 0, res.output
    names = sorted(p.name for p in out.iterdir())
    assert names == ["energy.csv", "extrema.csv", "notes.txt", "probes.csv", "summary.json"]
    assert json.loads((out / "summary.json").read_text())["deck"].endswith("beam_linear_fe.yaml")


def test_same_deck_run_again_replaces_its_earlier_results(tmp_path):
    out = tmp_path / "out"
    assert _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", out, "--set", "time.end=2e-6",
                   "--set", "output.checkpoint.every=1e-6").exit_code == 0
    res = _invoke("run", DECKS / "bar_fe.yaml", "-q", "-o", out, *SHORT)
    assert res.exit_code == 0, res.output
    assert not (out / "fields.h5").exists() and not list(out.glob("checkpoint-*"))
