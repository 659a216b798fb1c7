"""Shared fixtures: paths and a helper that runs a deck in-process."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DECKS = ROOT / "decks"


@pytest.fixture
def run_deck_with(tmp_path):
    """Run a shipped deck (name or path) with ``--set`` overrides into a temporary folder."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck

    def _run(deck, *overrides, out=None):
        path = DECKS / deck if not Path(deck).is_absolute() else Path(deck)
        d = load_deck(path, list(overrides))
        return d, run_deck(d, out or tmp_path / path.stem, quiet=True)

    return _run
