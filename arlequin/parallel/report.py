"""The partition of a model on N ranks, counted without running it (``validate --ranks N``).

For each rank and zone: owned points, ghosts (for SPH the rows it computes again, layer 1, and
the points it only reads, layer 2; for FE the ghost nodes and the elements computed on both
sides of a cut), the bytes one forward scatter sends, and the memory of the rank's arrays. The
bytes come from the whole zone's own arrays, classed by what they are per (point, pair, element,
material point), so the count cannot drift from the build: a rank holds the same arrays cut.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from arlequin.contact.rigid import RigidBody
from arlequin.fe.zone import FEZone
from arlequin.parallel.decompose import _fe_of, local_points, partition_zone

#: bytes one ghost costs a forward scatter: u and v, 6 float64
SCATTER_BYTES = 48


def _array_bytes(obj, seen: set, sizes: dict[int, str]) -> dict[str, int]:
    """nbytes of the arrays of ``obj`` (and of its neighbour list) by what their first axis
    counts (``sizes``: length -> "point" | "pair" | "element" | "qpoint"); the rest as "fixed"."""
    out: dict[str, int] = {}
    items = list(vars(obj).items())
    nl = getattr(obj, "neighbours", None)
    if nl is not None:
        items += list(vars(nl).items())
    for _, a in items:
        if not isinstance(a, np.ndarray) or id(a) in seen:
            continue
        seen.add(id(a))
        kind = sizes.get(a.shape[0] if a.ndim else -1, "fixed")
        out[kind] = out.get(kind, 0) + int(a.nbytes)
    return out


def zone_byte_rates(z) -> dict[str, float]:
    """Bytes per point, per pair (SPH), per element and per material point (FE) of zone z: its
    state arrays and its physics' arrays."""
    p = z.physics
    sizes = {z.n: "point"}
    counts = {"point": z.n}
    if isinstance(p, FEZone):
        sizes.update({p.n_elements: "element", p.n_points: "qpoint"})
        counts.update({"element": p.n_elements, "qpoint": p.n_points})
    else:
        nnz = p.neighbours.idx.shape[0]
        sizes[nnz] = "pair"
        counts["pair"] = nnz
    seen: set = set()
    total: dict[str, int] = {}
    for obj in (z, p):
        for k, b in _array_bytes(obj, seen, sizes).items():
            total[k] = total.get(k, 0) + b
    return {k: total.get(k, 0) / max(counts[k], 1) for k in counts}


@dataclass(frozen=True)
class RankCount:
    """One zone on one rank."""

    zone: str
    rank: int
    owned: int
    ghosts: int
    recomputed: int  # SPH layer-1 ghosts (rows computed again) or FE ghost elements
    scatter_bytes: int  # sent per step by this rank's owners = received by the others' ghosts
    memory: int  # bytes of the rank's cut arrays


def partition_counts(model, n_ranks: int) -> list[RankCount]:
    """The counts of every zone on every rank of an ``n_ranks`` partition of ``model``."""
    out = []
    for z in model.zones:
        if isinstance(z.physics, RigidBody):  # held whole by every rank, counted by rank 0
            out += [RankCount(z.name, r, z.n if r == 0 else 0, 0, 0, 0, 0) for r in range(n_ranks)]
            continue
        z = dataclasses.replace(z, physics=_fe_of(z.physics))  # a subcycled zone: its whole FE zone
        rates = zone_byte_rates(z)
        part = partition_zone(z, n_ranks)
        p = z.physics
        sent = np.zeros(n_ranks, dtype=np.int64)
        rows = []
        for r in range(n_ranks):
            keep, n_full, n_owned, elements, n_own_el = local_points(z, part, r)
            ghosts = keep.shape[0] - n_owned
            np.add.at(sent, part[keep[n_owned:]], 1)  # each owner sends r its ghosts' u, v
            if isinstance(p, FEZone):
                nq = p.n_points // max(p.n_elements, 1)
                recomputed = elements.shape[0] - n_own_el
                memory = (rates["point"] * keep.shape[0] + rates["element"] * elements.shape[0]
                          + rates["qpoint"] * elements.shape[0] * nq)
            else:
                recomputed = n_full - n_owned
                pairs = int(np.sum(np.diff(p.neighbours.ptr)[keep[:n_full]]))
                memory = rates["point"] * keep.shape[0] + rates["pair"] * pairs
            rows.append((r, n_owned, ghosts, recomputed, int(memory)))
        for r, n_owned, ghosts, recomputed, memory in rows:
            out.append(RankCount(z.name, r, n_owned, ghosts, recomputed,
                                 int(sent[r]) * SCATTER_BYTES, memory))
    return out


def ghost_fraction(counts: list[RankCount]) -> float:
    """Ghosts over owned points, summed over the ranks and zones."""
    owned = sum(c.owned for c in counts)
    return sum(c.ghosts for c in counts) / max(owned, 1)
