"""The progress report of ``arlequin run`` on a terminal: a tqdm bar drawn once per update, or
a plain line every few seconds where the terminal reports no size."""

from __future__ import annotations

import io
import time
from types import SimpleNamespace

from arlequin.app import runner


class FakeTerminal(io.StringIO):
    """stderr as a terminal (isatty) with no file descriptor, so no size."""

    def isatty(self):
        return True


def _drive(update, close, n_steps, every, pause=0.0):
    for step in range(0, n_steps + 1, every):
        update(step, step * 1e-8)
        time.sleep(pause)
    close()


def test_bar_draws_at_most_once_per_update(monkeypatch):
    """tqdm draws at most once per update when the postfix is set without refresh; with a
    pause longer than tqdm's 0.1 s minimum interval every update draws, once."""
    monkeypatch.setattr(runner, "_terminal_columns", lambda stream: 80)
    term = FakeTerminal()
    update, close = runner._progress_bar(SimpleNamespace(n_steps=500), quiet=False, stream=term)
    _drive(update, close, 500, 50, pause=0.12)
    updates = 500 // 50  # step 0 moves nothing: no update
    draws = term.getvalue().count("\r")
    # one draw when the bar opens, one per update, one when it closes
    assert updates <= draws <= updates + 2, term.getvalue()
    assert "500/500" in term.getvalue() and "t = 5.000 us" in term.getvalue()


def test_terminal_without_size_gets_a_plain_line_every_few_seconds(monkeypatch):
    monkeypatch.setattr(runner, "PLAIN_EVERY", 0.05)
    term = FakeTerminal()
    assert runner._terminal_columns(term) == 0  # no descriptor: no size
    update, close = runner._progress_bar(SimpleNamespace(n_steps=100), quiet=False, stream=term)
    _drive(update, close, 100, 10, pause=0.06)
    lines = term.getvalue().splitlines()
    assert "\r" not in term.getvalue()
    assert len(lines) == 10  # steps 10 .. 100: the first call (step 0) starts the clock
    assert lines[-1].startswith("arlequin: step 100 of 100 (100 %), t = 1.000 us")


def test_plain_lines_wait_the_interval_and_an_interrupted_run_says_where_it_stopped(monkeypatch):
    term = FakeTerminal()
    update, close = runner._progress_bar(SimpleNamespace(n_steps=1000), quiet=False, stream=term)
    for step in range(0, 301, 10):  # fast: within the first 5 s, an instability at step 300
        update(step, step * 1e-8)
    assert term.getvalue() == ""
    close()
    assert term.getvalue().startswith("arlequin: step 300 of 1000 (30 %)")


def test_quiet_or_not_a_terminal_prints_nothing():
    for quiet, stream in ((True, FakeTerminal()), (False, io.StringIO())):
        update, close = runner._progress_bar(SimpleNamespace(n_steps=10), quiet=quiet, stream=stream)
        assert update is None
        close()
        assert stream.getvalue() == ""
