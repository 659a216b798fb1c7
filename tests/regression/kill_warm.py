"""Imported by the fork server of tests/regression/test_kill.py: build every kill scene once, so
that the forked children find the stable-step spectra and the numba kernels loaded.

The server runs numba's ``workqueue`` threading layer (set by the test), which survives a fork;
GNU OpenMP's does not.
"""

from __future__ import annotations

import tempfile

from arlequin.deck import load_deck, load_deck_text
from arlequin.model.builder import build_model
from tests.conftest import DECKS
from tests.regression.test_kill import KILL_SCENES, _impact_text

with tempfile.TemporaryDirectory() as _tmp:
    for _scene, _overrides in KILL_SCENES.items():
        if _scene == "impact":
            build_model(load_deck_text(_impact_text(), _tmp))
        else:
            build_model(load_deck(DECKS / f"{_scene}.yaml", _overrides))
