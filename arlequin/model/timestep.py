"""Stages "contacts" and "time step" of the builder: penalty contacts, the stable step, the step
count and the subcycling partition.

The step is ``time.dt`` or ``time.safety`` x the smallest zone estimate, lowered by a contact
whose given stiffness k exceeds what the lightest target particle allows (k > kappa m / dt^2).
With ``time.subcycling``, every coupled FE zone steps its bulk m times slower
(arlequin/stepping/subcycling.py) and the step count is rounded to whole coarse steps.
"""

from __future__ import annotations

import numpy as np

from arlequin.contact.penalty import KAPPA_AUTO, RigidContact
from arlequin.deck import DeckError
from arlequin.deck.errors import NO_VALUE
from arlequin.model.state import CouplingState, Prescribed, ZoneState
from arlequin.stepping.subcycling import Subcycle, SubcycledFE, substep_ratio


def build_contacts(deck, zones: list[ZoneState], dt_stable: float, warnings: list) -> tuple[list, float]:
    """The penalty contacts (arlequin/contact/penalty.py) and the stable step they allow."""
    index = {z.name: i for i, z in enumerate(zones)}
    out = []
    for spec in deck.contacts:
        a, b = (index[n] for n in spec.parts)
        body, target = (a, b) if zones[a].kind == "rigid" else (b, a)
        zt = zones[target]
        label = f"{zones[body].name}+{zt.name}"
        if spec.stiffness == "auto":
            out.append(RigidContact(label, body, target, 0.0, KAPPA_AUTO / dt_stable**2))
            continue
        k = float(spec.stiffness)
        m_min = float(np.min(zt.mass))
        if k > KAPPA_AUTO * m_min / dt_stable**2:
            lowered = 2.0 / np.sqrt(4.0 / dt_stable**2 + k / m_min)
            warnings.append(f"contact {label}: stiffness {k:.4g} N/m lowers the stable step from "
                            f"{dt_stable:.4g} s to {lowered:.4g} s")
            dt_stable = float(lowered)
        out.append(RigidContact(label, body, target, k, 0.0))
    return out, dt_stable


def zone_stable_steps(deck, zones: list[ZoneState]) -> tuple[float, ...]:
    """Each zone's stable-step estimate at its initial state (inf for a rigid body)."""
    if not any(z.kind != "rigid" for z in zones):
        raise DeckError([deck.issue("parts", NO_VALUE, "needs at least one fe or sph part")])
    return tuple(z.physics.stable_dt(z.u, z.v) for z in zones)


def step_count(deck, dt: float) -> int:
    """ceil(end / dt), capped by ``time.max_steps``."""
    n_steps = int(np.ceil(float(deck.time.end) / dt - 1e-9))
    if deck.time.max_steps is not None:
        n_steps = min(n_steps, int(deck.time.max_steps))
    return n_steps


def chosen_step(deck, dt_stable: float, warnings: list) -> float:
    """``time.dt`` or safety x dt_stable; a warning when the given step exceeds the estimate."""
    dt = float(deck.time.dt) if deck.time.dt is not None else float(deck.time.safety) * dt_stable
    if dt > dt_stable:
        warnings.append(f"dt = {dt:.4g} s exceeds the stable estimate {dt_stable:.4g} s")
    return dt


def subcycle(deck, zones: list[ZoneState], couplings: list[CouplingState], prescribed: list[Prescribed],
             zone_dts, dt: float, n_steps: int) -> tuple[int, int, dict]:
    """Partition every coupled FE zone for one common ratio m and wrap its physics.

    m = min over those zones of max(1, floor(safety dt_zone / dt)); the step count is rounded
    up to a multiple of m (down, to at least m, under time.max_steps) so the run ends at a
    coarse time. Returns (m, n_steps, {zone name: partition sizes}).
    """
    coupled = sorted({c.fe for c in couplings})
    if not coupled:
        return 1, n_steps, {}
    for zi in coupled:
        mat = zones[zi].physics.material
        if mat.n_state:
            raise DeckError([deck.issue("time.subcycling", True, (
                f"part {zones[zi].name} has a material with history variables ({mat.n_state}); "
                "subcycling evaluates the elements near the overlap twice per coarse step and needs a "
                "material without history"))])
    m = min(substep_ratio(float(deck.time.safety), zone_dts[zi], dt) for zi in coupled)
    sizes = {}
    for zi in coupled:
        z = zones[zi]
        overlap = np.unique(np.concatenate([c.overlap_elements for c in couplings if c.fe == zi]))
        held = [p.index for p in prescribed if p.zone == zi]
        held = np.unique(np.concatenate(held)) if held else np.zeros(0, dtype=np.int64)
        partition = Subcycle.build(z, overlap, held, m)
        z.physics = SubcycledFE(z.physics, partition)
        sizes[z.name] = partition.sizes()
    n_steps = -(-n_steps // m) * m
    if deck.time.max_steps is not None:
        n_steps = min(n_steps, max(m, int(deck.time.max_steps) // m * m))
    return m, n_steps, sizes
