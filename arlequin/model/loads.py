"""Stage "loads" of the builder: nodal forces and gravity.

A force load is spread uniformly over the selected nodes and particles of every part it
reaches, each share scaled by the point's Arlequin weight (its weighted over unweighted mass),
so that an overlap does not count the load twice.
"""

from __future__ import annotations

from arlequin.model.constraints import zones_for
from arlequin.model.selections import empty_issue, selected, vector
from arlequin.model.state import Gravity, NodalLoad, ZoneState


def build_loads(deck, zones: list[ZoneState], problems: list) -> tuple[list[NodalLoad], list[Gravity]]:
    """(nodal loads, gravity fields) of the deck's ``loads``."""
    loads: list[NodalLoad] = []
    gravity: list[Gravity] = []
    for li, load in enumerate(deck.loads):
        if load.kind == "gravity":
            gravity.append(Gravity(vector(load.gravity), tuple(zones_for(load.parts, zones)), load.history))
            continue
        picks = [(zi, selected(load.where, zones[zi])) for zi in zones_for(load.parts, zones)]
        picks = [(zi, idx) for zi, idx in picks if idx.size]
        total = sum(idx.size for _, idx in picks)
        if total == 0:
            picked = [zones[zi] for zi in zones_for(load.parts, zones)]
            problems.append(empty_issue(deck, f"loads.{li}.where", load.where, picked))
            continue
        for zi, idx in picks:
            share = zones[zi].weight[idx] / total
            loads.append(NodalLoad(zi, idx, share, vector(load.force), load.history))
    return loads, gravity
