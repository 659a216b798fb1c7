"""The SPH reference update of a decomposed run (docs/method.md, "Reference update").

An update makes the present configuration the kernels' reference: the bonds become the pairs
within a support of x = X + u, so a rank's rows (owned and layer 1) may now reach particles its
piece does not hold, and the layers of ghosts must follow. The partition stays: a particle keeps
its owner (nothing migrates), only the ghosts change.

When the update is due on some rank (every ``every`` steps on all; by strain where the largest
owned or layer-1 strain passes the bound, which is the serial test, since a ghost row's F is its
owner's), the ranks agree on it and each:

1. carries its particles' material history over with their last F and scales their volumes,
   exactly as :meth:`arlequin.sph.zone.SPHZone.update_reference` does (its owned rows are the
   serial ones);
2. gathers every rank's owned u, v, volumes and history, in global order (one Allgatherv), into
   the whole zone it keeps from the build, and builds the whole zone's new reference there
   (:meth:`SPHZone._build_reference`: the serial neighbour lists, images, corrections, gradients
   and pair coefficients, bit for bit);
3. cuts its piece again from it (:func:`arlequin.parallel.decompose.local_points`,
   :meth:`SPHZone.restricted`): the same owned particles first, the new ghosts after; the zone
   object, its ZoneState, the halo, the coupling's and the loads' rows are replaced in place;
4. recomputes the forces at the same u (:meth:`SPHZone.remap`), as the serial run does.

So every owned particle's forces after the update are the serial ones. The cost is the
serial rebuild on every rank (O(whole zone) per update) plus one gather: the update does not
get faster with N. Building each piece's rows from the gathered positions alone (a neighbour
search of the owned and layer-1 particles among the whole zone's points) is the scalable form;
the images and the order of the rows are what it must reproduce.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from arlequin.model.state import NodalLoad

#: a piece's own counters, kept across a new cut: its share of the energy the updates
#: released (J) and the steps since the last update
_OWN = ("remap_energy", "steps_since_update")
#: the ZoneState arrays that are the whole zone's, sliced to a piece (constant in a run)
_STATIC = ("X", "mass", "weight", "free", "minv")


class ReferenceRecut:
    """The whole zone ``whole`` (the builder's ZoneState, its physics the whole SPHZone, kept
    by every rank) of one SPH zone with the reference update, and how this rank cuts it.

    ``part`` (n,) int32: each particle's rank; ``local_points``: the function that picks a
    piece's particles (:func:`arlequin.parallel.decompose.local_points`)."""

    def __init__(self, zi: int, whole, part: np.ndarray, comm, local_points):
        self.zi = zi
        self.whole = whole
        self.part = part
        self.comm = comm
        self._local_points = local_points
        parts = comm.allgather(np.nonzero(part == comm.rank)[0].astype(np.int64))
        self.counts = np.array([q.shape[0] for q in parts], dtype=np.int64)
        self.order = np.concatenate(parts)  # whole index of each gathered row, rank by rank

    # ------------------------------------------------------------------ per step
    def due(self, z) -> bool:
        """Whether the update is due on any rank (each rank's piece says so, :attr:`update_due`)."""
        return bool(self.comm.allreduce_max(np.array([float(z.physics.update_due)]))[0] > 0.0)

    def update(self, model, decomposition, dt: float) -> None:
        """Make the present configuration the reference of zone ``zi``, cut it again, recompute
        its forces (module docstring); ``dt`` (s) is the step the forces were evaluated for."""
        z = model.zones[self.zi]
        z.physics.remap(z.u, z.v, dt, z.f_int, update=lambda u: self._recut(model, decomposition))

    def _recut(self, model, decomposition):
        z = model.zones[self.zi]
        p, W = z.physics, self.whole.physics
        k = z.n_owned
        # 1. the history carried over with the last F, on this piece (SPHZone.update_reference)
        volume_ref = p.carry_over()
        # 2. every rank's owned rows, in global order, into the whole zone; its new reference
        n_state = p.state.shape[1]
        mine = np.concatenate([z.u[:k], z.v[:k], volume_ref[:k, None], p.state[:k]], axis=1)
        rows = self.comm.allgatherv(mine, self.counts)
        u, v = np.empty((W.n_particles, 3)), np.empty((W.n_particles, 3))
        u[self.order], v[self.order] = rows[:, :3], rows[:, 3:6]
        W.volume_ref = np.empty(W.n_particles)
        W.volume_ref[self.order] = rows[:, 6]
        W.state[self.order] = rows[:, 7:7 + n_state]
        np.copyto(W.u_ref, u)
        W.generation[0] = p.generation[0] + 1
        W._build_reference()
        self._cut(model, decomposition, u, v)
        return z.u, z.v, z.f_int

    def _cut(self, model, decomposition, u: np.ndarray, v: np.ndarray) -> None:
        """Cut this rank's piece from the whole zone's reference; the zone's displacements and
        velocities are those of the whole zone ``u``, ``v`` (m, m/s)."""
        from arlequin.parallel.halo import Halo
        from arlequin.parallel.partition import local_index

        z, W = model.zones[self.zi], self.whole.physics
        keep, n_full, n_owned, _, _ = self._local_points(self.whole, self.part, self.comm.rank)
        assert n_owned == z.n_owned and np.array_equal(keep[:n_owned], z.gid[:n_owned]), "the owned particles moved"
        piece = W.restricted(keep, n_full, n_owned)
        own = {name: getattr(z.physics, name) for name in _OWN}
        vars(z.physics).update(vars(piece))  # the same zone object (the contacts hold it)
        vars(z.physics).update(own)
        for name in _STATIC:
            setattr(z, name, np.ascontiguousarray(getattr(self.whole, name)[keep]))
        z.u, z.v = np.ascontiguousarray(u[keep]), np.ascontiguousarray(v[keep])
        m = keep.shape[0]
        z.a, z.f_int, z.f_ext = np.zeros((m, 3)), np.zeros((m, 3)), np.zeros((m, 3))
        z.gid = keep.copy()
        decomposition.halos[self.zi] = Halo(self.comm, keep, n_owned, self.part[keep])
        local = local_index(W.n_particles, keep)
        for c in model.couplings:
            if c.sph == self.zi:
                c.operator.recut_sph(local)
        decomposition.recut_rows(model, self.zi, local)

    # ------------------------------------------------------------------ checkpoint
    def state_arrays(self, z) -> dict:
        """The whole zone's reference (u_ref (n, 3) m, volume_ref (n,) m^3, its generation),
        gathered from the owners: a restart builds it again and cuts the same piece."""
        k = z.n_owned
        p = z.physics
        rows = self.comm.allgatherv(np.concatenate([p.u_ref[:k], p.volume_ref[:k, None]], axis=1), self.counts)
        u_ref, volume_ref = np.empty((self.order.size, 3)), np.empty(self.order.size)
        u_ref[self.order], volume_ref[self.order] = rows[:, :3], rows[:, 3]
        return {"u_ref": u_ref, "volume_ref": volume_ref, "generation": p.generation.copy()}

    def load_state_arrays(self, model, decomposition, arrays: dict) -> None:
        """Build the checkpoint's whole reference and cut this rank's piece from it (before the
        zone's own arrays are restored, which then have the piece's sizes)."""
        W = self.whole.physics
        if int(arrays["generation"][0]) == 0:
            return
        np.copyto(W.u_ref, arrays["u_ref"])
        W.volume_ref = np.array(arrays["volume_ref"], dtype=np.float64)
        W.generation[0] = int(arrays["generation"][0])
        W._build_reference()
        z = model.zones[self.zi]
        self._cut(model, decomposition, np.zeros((W.n_particles, 3)), np.zeros((W.n_particles, 3)))
        z.physics.generation[0] = W.generation[0]


def recut_loads(loads: list, whole_loads: list, zi: int, local: np.ndarray) -> None:
    """The nodal loads on zone ``zi`` moved to a new cut's rows (``local``: whole -> local, -1)."""
    for i, ld in enumerate(whole_loads):
        if ld.zone == zi:
            rows = local[ld.index]
            keep = rows >= 0
            loads[i] = NodalLoad(ld.zone, rows[keep], ld.share[keep], ld.force, ld.history)


def recut_prescribed(prescribed: list, whole_prescribed: list, zi: int, local: np.ndarray) -> None:
    """The prescribed motions on zone ``zi`` moved to a new cut's rows."""
    for i, p in enumerate(whole_prescribed):
        if p.zone == zi:
            rows = local[p.index]
            prescribed[i] = dataclasses.replace(p, index=rows[rows >= 0])
