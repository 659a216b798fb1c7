"""Stages "constraints" and "initial" of the builder: fixities, symmetry planes, prescribed
velocities, and the initial velocity field.

A constraint or initial entry without ``parts`` reaches every FE and SPH zone, not rigid ones
(a rigid part's initial velocity is its own ``velocity`` key). A symmetry plane through a rigid
body's tip and axis holds the body's normal velocity and halves its mass: the deck's ``mass``
is the whole body's (DECK.md).

A symmetry constraint on an SPH part declares a symmetry plane at its ``where.plane`` position
(a plane is required there): the zone is built with it (:func:`sph_symmetry_planes`, read by the
zone stage, which comes first) and its particles within a kernel support of the plane interact
with their mirror images (arlequin/sph/mirror.py); no particle is held. FE nodes on the plane
keep their normal velocity at zero.
"""

from __future__ import annotations

import numpy as np

from arlequin.contact.attitude import ABOUT_AXIS, HELD
from arlequin.deck import DeckError
from arlequin.deck.errors import NO_VALUE
from arlequin.model.selections import empty_issue, selected
from arlequin.model.state import Prescribed, ZoneState


def zones_for(names, zones: list[ZoneState], rigid: bool = True) -> list[int]:
    """Indices of the zones named in ``names``, else of every zone (rigid ones if ``rigid``)."""
    if names:
        index = {z.name: i for i, z in enumerate(zones)}
        return [index[n] for n in names]
    return [i for i, z in enumerate(zones) if rigid or z.kind != "rigid"]


def apply_constraints(deck, zones: list[ZoneState], problems: list, warnings: list | None = None) -> list[Prescribed]:
    """Clear ``free`` on fixed, symmetry and prescribed components; set ``minv``; return the
    prescribed velocities. A rigid body's rotations that a symmetry plane would break are held
    (:func:`_rigid_symmetry`; the message goes to ``warnings``)."""
    prescribed: list[Prescribed] = []
    for ci, con in enumerate(deck.constraints):
        hits = 0
        for zi in zones_for(con.parts, zones, rigid=False):
            z = zones[zi]
            if z.kind == "rigid" and con.kind == "symmetry":
                hits += 1  # a named rigid part: _rigid_symmetry applies the plane to it
                continue
            if z.kind == "sph" and con.kind == "symmetry":
                # the zone mirrors the plane (sph_symmetry_planes): its hits are the particles
                # that have an image across it
                k, c = con.where.plane.index, float(con.where.plane.position)
                hits += int(np.count_nonzero(np.abs(z.X[:, k] - c) < z.physics.support_radius))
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
            picked = [zones[zi] for zi in zones_for(con.parts, zones, rigid=False)]
            problems.append(empty_issue(deck, f"constraints.{ci}.where", con.where, picked))
    _rigid_symmetry(deck, zones, problems, [] if warnings is None else warnings)
    for z in zones:
        z.minv[:] = np.where(z.free, 1.0 / z.mass[:, None], 0.0)
    return prescribed


def sph_symmetry_planes(deck, name: str, X: np.ndarray) -> tuple[tuple[int, float], ...]:
    """The symmetry planes ((axis, position m), ...) of the constraints reaching SPH part
    ``name`` (reference positions X (n, 3) m), in deck order.

    Raises DeckError naming the constraint's key for a ``where`` that is not a plane, a
    ``symmetry`` axis other than the plane's normal, two planes on one axis, or particles on
    both sides of a plane (or on it).
    """
    planes: dict[int, float] = {}
    problems = []
    for ci, con in enumerate(deck.constraints):
        if con.kind != "symmetry" or (con.parts and name not in con.parts):
            continue
        key = f"constraints.{ci}"
        plane = con.where.plane
        if con.where.kind != "plane":
            problems.append(deck.issue(f"{key}.where", NO_VALUE,
                                       f"a symmetry constraint on the SPH part {name} needs a plane "
                                       "(the symmetry plane its particles are mirrored across)"))
            continue
        k, c = int(plane.index), float(plane.position)
        if "xyz".index(con.symmetry) != k:
            problems.append(deck.issue(f"{key}.symmetry", con.symmetry,
                                       f"on the SPH part {name} must be the plane's normal axis {'xyz'[k]}"))
        elif k in planes and planes[k] != c:
            problems.append(deck.issue(f"{key}.where", plane.position,
                                       f"a second symmetry plane on axis {'xyz'[k]} of the SPH part {name} "
                                       f"(one at {planes[k]:g} m already): at most one per axis"))
        else:
            d = X[:, k] - c
            if not (np.all(d > 0.0) or np.all(d < 0.0)):
                problems.append(deck.issue(f"{key}.where", plane.position,
                                           f"the particles of the SPH part {name} must all lie on one side of "
                                           f"this symmetry plane ({int(np.count_nonzero(d > 0.0))} above, "
                                           f"{int(np.count_nonzero(d < 0.0))} below, "
                                           f"{int(np.count_nonzero(d == 0.0))} on it)"))
            else:
                planes[k] = c
    if problems:
        raise DeckError(problems)
    return tuple(planes.items())


def _rigid_symmetry(deck, zones: list[ZoneState], problems: list, warnings: list) -> None:
    """Hold a rigid body's velocity normal to each symmetry plane that contains its tip and
    axis, and halve its mass and inertia for each; hold the rotations the planes break.

    A mirror of normal e maps an angular velocity w (a pseudovector) to -P w, P the reflection:
    only the component along e survives (a turn in the plane). One plane leaves the body that
    turn (about e, which must be a principal axis of its inertia); two planes of different
    normals leave it none, so its rotation is held. The deck's ``angular_velocity`` must respect
    the planes (a DeckError names it otherwise); the held rotations are said in ``warnings``.
    """
    for z in zones:
        if z.kind != "rigid":
            continue
        body = z.physics
        normals = []
        for con in deck.constraints:
            plane = con.where.plane
            if con.kind != "symmetry" or plane is None:
                continue
            c = "xyz".index(con.symmetry)
            if plane.index != c:
                continue
            if plane_holds_body(z, c, float(plane.position)) and z.free[0, c]:
                z.free[0, c] = False
                z.mass *= 0.5
                normals.append((c, float(plane.position)))
        if not normals:
            continue
        body.set_share(0.5 ** len(normals))
        if not body.rotates:
            continue
        names = " and ".join(f"{'xyz'[c]} = {pos:g}" for c, pos in normals)
        key = f"parts.{z.name}"
        omega = body.omega0
        if len(normals) == 1:
            c = normals[0][0]
            e = np.zeros(3)
            e[c] = 1.0
            J = body.full_inertia
            off = J @ e - (e @ J @ e) * e
            if np.linalg.norm(off) > 1e-9 * np.linalg.norm(J):
                problems.append(deck.issue(f"{key}.inertia", NO_VALUE,
                                           f"the symmetry plane {names} needs a principal axis of inertia along "
                                           f"its normal {'xyz'[c]}"))
                continue
            if np.any(np.delete(omega, c) != 0.0):
                problems.append(deck.issue(f"{key}.angular_velocity", list(omega),
                                           f"the symmetry plane {names} allows only a rotation about {'xyz'[c]}"))
                continue
            body.restrict(ABOUT_AXIS, e)
            warnings.append(f"{key}: the symmetry plane {names} leaves the body only its rotation about "
                            f"{'xyz'[c]}; the other two would break the symmetry and are held")
        else:
            if np.any(omega != 0.0):
                problems.append(deck.issue(f"{key}.angular_velocity", list(omega),
                                           f"the symmetry planes {names} allow no rotation"))
                continue
            body.restrict(HELD)
            warnings.append(f"{key}: the symmetry planes {names} allow the body no rotation (each keeps only "
                            "the turn about its own normal): its rotation is held")


def plane_holds_body(z: ZoneState, axis: int, position: float) -> bool:
    """Whether the plane X[axis] = position (m) contains rigid zone ``z``'s tip and nose axis
    (to 1e-9 of the body's length): a symmetry plane of the body (never of a wall)."""
    body = z.physics
    return (body.shape.bounded and abs(z.X[0, axis] - position) <= 1e-9 * body.shape.length
            and abs(body.axis[axis]) <= 1e-12)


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
