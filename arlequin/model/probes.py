"""Stage "probes" of the builder: each probe resolved to point indices and weights.

A point probe reads the first part, in deck order, that contains the point, unless the probe
names its ``part:`` (the zone kind's ``point_probe``: FE interpolation, first-order MLS
interpolation of particle values, a rigid body's motion). A ``where`` probe reduces the
selected points of the first part that has any (mean, sum, max or min).
"""

from __future__ import annotations

import numpy as np

from arlequin.model.constraints import zones_for
from arlequin.model.selections import empty_issue, selected, vector
from arlequin.model.state import Probe, ZoneState
from arlequin.model.zones import ZONE_KINDS

_COMPONENT = {"x": 0, "y": 1, "z": 2, "magnitude": -1}


def _point_probe(deck, spec, comp, zones, geoms) -> Probe | None:
    point = vector(spec.point)[None, :]
    names = [spec.part] if spec.part else [z.name for z in zones]
    index = {z.name: i for i, z in enumerate(zones)}
    for name in names:
        zi = index[name]
        part = deck.parts[name]
        found = ZONE_KINDS[part.kind].point_probe(part, zones[zi], geoms.get(name), point, bool(spec.part))
        if found is not None:
            return Probe(spec.name, zi, found[0], found[1], spec.quantity, comp, "dot")
    return None


def _selection_probe(spec, comp, zones) -> Probe | None:
    for zi in zones_for([spec.part] if spec.part else None, zones):
        idx = selected(spec.where, zones[zi])
        if idx.size == 0:
            continue
        red = spec.reduce
        w = np.full(idx.size, 1.0 / idx.size if red == "mean" else 1.0)
        return Probe(spec.name, zi, idx, w, spec.quantity, comp, "dot" if red in ("mean", "sum") else red)
    return None


def build_probes(deck, zones: list[ZoneState], geoms: dict, problems: list) -> list[Probe]:
    """The deck's ``output.probes``; one that finds no point is a problem at its key."""
    probes = []
    for pi, spec in enumerate(deck.output.probes):
        comp = _COMPONENT[spec.component]
        if spec.point is not None:
            probe = _point_probe(deck, spec, comp, zones, geoms)
            if probe is None:
                problems.append(deck.issue(f"output.probes.{pi}.point", list(spec.point), "lies in no part"))
                continue
        else:
            probe = _selection_probe(spec, comp, zones)
            if probe is None:
                picked = [zones[zi] for zi in zones_for([spec.part] if spec.part else None, zones)]
                problems.append(empty_issue(deck, f"output.probes.{pi}.where", spec.where, picked))
                continue
        probes.append(probe)
    return probes
