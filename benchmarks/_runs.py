"""Small helpers shared by the benchmark scripts: run a deck with overrides, read its figures."""

from __future__ import annotations

import tempfile
from pathlib import Path

DECKS = Path(__file__).resolve().parent.parent / "decks"


def run(deck: str, overrides: list[str]) -> dict:
    """Run a shipped deck with ``--set`` overrides (no field output); return its summary."""
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck

    d = load_deck(DECKS / deck, [*overrides, "output.fields=null"])
    with tempfile.TemporaryDirectory() as tmp:
        return run_deck(d, Path(tmp) / "run", quiet=True)


def extrema(summary: dict, probe: str = "centre") -> list[tuple[float, float]]:
    return [(r["time"], r["value"]) for r in summary["extrema"] if r["probe"] == probe]


def pct(x: float, ref: float) -> str:
    return f"{100 * (x - ref) / ref:+.2f} %"
