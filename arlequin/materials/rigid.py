"""Model ``rigid``: the material of a rigid body, its density only.

A rigid part (arlequin/contact/rigid.py) has no stress law: it moves as one body of mass
density x volume (or the part's ``mass``). Only rigid parts may use this model, and rigid parts
only this one (checked by :mod:`arlequin.deck.crosscheck`).
"""

from __future__ import annotations

from typing import Literal

from arlequin.deck.types import MaterialSpec


class Spec(MaterialSpec):
    """Deck keys of model rigid: ``density`` (kg/m^3) only."""

    model: Literal["rigid"]


def build(spec):
    """A rigid body has no stress law: always raises ValueError (the model builder reads
    ``spec.density`` for the body instead)."""
    raise ValueError(
        "model rigid has no stress law: it gives the density of a rigid body, which the model "
        "builder reads from the spec"
    )
