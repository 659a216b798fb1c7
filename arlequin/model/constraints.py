"""Stages "constraints" and "initial" of the builder: fixities, symmetry planes, prescribed
velocities, and the initial velocity field.

A constraint or initial entry without ``parts`` reaches every FE and SPH zone, not rigid ones
(a rigid part's initial velocity is its own ``velocity`` key). A symmetry plane through a rigid
body's tip and axis holds the body's normal velocity and halves its mass: the deck's ``mass``
is the whole body's (DECK.md).
"""

from __future__ import annotations

import numpy as np

from arlequin.deck.errors import NO_VALUE
from arlequin.model.selections import selected
from arlequin.model.state import Prescribed, ZoneState


def zones_for(names, zones: list[ZoneState], rigid: bool = True) -> list[int]:
    """Indices of the zones named in ``names``, else of every zone (rigid ones if ``rigid``)."""
    if names:
        index = {z.name: i for i, z in enumerate(zones)}
        return [index[n] for n in names]
    return [i for i, z in enumerate(zones) if rigid or z.kind != "rigid"]


def apply_constraints(deck, zones: list[ZoneState], problems: list) -> list[Prescribed]:
    """Clear ``free`` on fixed, symmetry and prescribed components; set ``minv``; return the
    prescribed velocities."""
    prescribed: list[Prescribed] = []
    for ci, con in enumerate(deck.constraints):
        hits = 0
        for zi in zones_for(con.parts, zones, rigid=False):
            z = zones[zi]
            if z.kind == "rigid" and con.kind == "symmetry":
                hits += 1  # a named rigid part: _rigid_symmetry applies the plane to it
                continue
            idx = selected(con.where, z)
            hits += idx.size
            if con.kind == "fix":
                for c in ("xyz".index(a) for a in con.fix):
                    z.free[idx, c] = False
            elif con.kind == "symmetry":
                z.free[idx, "xyz".index(con.symmetry)] = False
            else:
                for c, val in enumerate(con.velocity):
                    if val is not None:
                        z.free[idx, c] = False
                        prescribed.append(Prescribed(zi, idx, c, float(val), con.history))
        if hits == 0:
            problems.append(deck.issue(f"constraints.{ci}.where", NO_VALUE, "selects no node or particle"))
    _rigid_symmetry(deck, zones)
    for z in zones:
        z.minv[:] = np.where(z.free, 1.0 / z.mass[:, None], 0.0)
    return prescribed


def _rigid_symmetry(deck, zones: list[ZoneState]) -> None:
    """Hold a rigid body's velocity normal to each symmetry plane that contains its tip and
    axis, and halve its mass for each."""
    for z in zones:
        if z.kind != "rigid":
            continue
        body = z.physics
        for con in deck.constraints:
            plane = con.where.plane
            if con.kind != "symmetry" or plane is None:
                continue
            c = "xyz".index(con.symmetry)
            if plane.index != c:
                continue
            tol = 1e-9 * body.shape.length
            if abs(z.X[0, c] - float(plane.position)) <= tol and abs(body.axis[c]) <= 1e-12 and z.free[0, c]:
                z.free[0, c] = False
                z.mass *= 0.5


def initial_velocities(deck, zones: list[ZoneState], prescribed: list[Prescribed]) -> None:
    """v^{-1/2} := the deck's initial field, zero on held components, the prescribed value."""
    for init in deck.initial:
        for zi in zones_for(init.parts, zones, rigid=False):
            z = zones[zi]
            x, y, zc = z.X[:, 0], z.X[:, 1], z.X[:, 2]
            for c, comp in enumerate(init.velocity):
                if hasattr(comp, "evaluate"):
                    z.v[:, c] = np.broadcast_to(comp.evaluate(x, y, zc, 0.0), (z.n,))
                else:
                    z.v[:, c] = float(comp)
    for z in zones:
        z.v[~z.free] = 0.0
    for p in prescribed:
        zones[p.zone].v[p.index, p.component] = p.value * p.history.value(0.0)
