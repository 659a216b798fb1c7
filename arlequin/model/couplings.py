"""Stage "couplings" of the builder: the Arlequin operators of each overlap, assembled and
factorised once, with the initial velocities projected onto the constraint (METHOD.md §3)."""

from __future__ import annotations

from arlequin.coupling.arlequin import Coupling
from arlequin.coupling.mls import MLSError
from arlequin.deck.errors import NO_VALUE
from arlequin.model.state import CouplingState, ZoneState
from arlequin.model.zones import smoothing_length


def build_couplings(deck, zones: list[ZoneState], geoms: dict, overlaps: list, problems: list) -> list[CouplingState]:
    """One CouplingState per overlap; an MLS failure is a problem at ``couplings.<i>``."""
    index = {z.name: i for i, z in enumerate(zones)}
    out = []
    for ov in overlaps:
        zf, zs = zones[index[ov.fe]], zones[index[ov.sph]]
        sph_part = deck.parts[ov.sph]
        cpl = ov.spec
        try:
            op = Coupling.build(
                zf.X, geoms[ov.fe].conn, ov.elements, zs.X, smoothing_length(sph_part), sph_part.kernel,
                zf.mass, zs.mass, ~zf.free, ~zs.free, cpl.gauss,
                operator=cpl.operator, length=None if cpl.length is None else float(cpl.length),
            )
        except MLSError as err:
            problems.append(deck.issue(f"couplings.{ov.index}", NO_VALUE, str(err)))
            continue
        op.project_velocities(zf.v, zs.v)
        out.append(CouplingState(ov.label, index[ov.fe], index[ov.sph], op, ov.elements, ov.particles))
    return out
