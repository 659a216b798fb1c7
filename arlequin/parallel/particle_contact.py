"""The contact between SPH particles in a decomposed run (arlequin/contact/particles.py).

A particle's contact partners are found by their *current* positions, which the partition by
reference position knows nothing of: a fragment can fly into another rank's part. So every rank
holds the current positions of every particle of the zones in contact: each step the ranks'
owned displacements (and velocities, with friction) are gathered in one Allgatherv per zone, in
global order, and the whole zone's points (particles and mirror images) are formed from them
exactly as the serial run forms them. Each rank's Verlet rows are its owned particles only; their
candidates are the whole zone's points, by whole-zone index, sorted as the serial rows are; the
bonds are looked up in the owned rows of the cut neighbour list, whose pairs are the serial rows'
in their order (:meth:`arlequin.sph.zone.SPHZone.restricted`). So every owned particle's contact
force is the serial one, bit for bit, and so is the rebuild schedule (the largest displacement
since the last build is taken over the whole zone on every rank).

What is not the serial value: the contact energy and the touching count are this rank's owned
share (added over the ranks with the balance and the summary); the friction power too. The peak
force and the most partners are the maximum over the ranks (one small reduction a step).

Cost: O(whole zone) per rank and step (the gather and the points), against O(owned) for the
forces. That is nothing at a few ranks and the bound at many; the scalable form keeps "contact
ghosts" by current position (each rank's owned box grown by d_c + skin, rebuilt with the Verlet
lists), which this design leaves room for: only :meth:`_positions` and the candidates' numbering
would change.
"""

from __future__ import annotations

import numpy as np

from arlequin.contact.particles import ParticleContact
from arlequin.sph.mirror import mirror_positions, mirror_vectors


class _WholeZone:
    """One SPH zone's points as every rank holds them: the set-up arrays of the whole zone that
    form its current points (X (n, 3) m, and with planes source, point_sign, X_all), its masses
    (n,) kg, and the order of the gathered owned rows (``order`` (n,) int64: whole index of each
    gathered row, ``counts`` (size,) int64: rows per rank)."""

    def __init__(self, whole_physics, whole_mass, owned_gid, comm):
        self.mass = np.ascontiguousarray(whole_mass)
        self.generation = -1
        self.refresh(whole_physics)
        # the whole zone itself only where a reference update rebuilds its points (its piece's
        # decomposition keeps it anyway); else its point arrays alone, not its pair arrays
        self.physics = whole_physics if whole_physics.reference_update is not None else None
        parts = comm.allgather(np.asarray(owned_gid, dtype=np.int64))
        self.counts = np.array([q.shape[0] for q in parts], dtype=np.int64)
        self.order = np.concatenate(parts)
        assert np.array_equal(np.sort(self.order), np.arange(self.n)), "the owners do not cover the zone"
        self.u = np.zeros((self.n, 3))
        self.v = np.zeros((self.n, 3))

    def refresh(self, p=None) -> None:
        """The points of the whole zone's current reference (its images change with an update,
        arlequin/parallel/reference.py)."""
        p = self.physics if p is None else p
        self.n = p.n_particles
        self.n_all = p.n_all
        self.planes = bool(p.planes)
        self.X = p.X
        self.source = np.ascontiguousarray(p.source)
        self.point_code = np.ascontiguousarray(p.point_code)
        self.point_sign = np.ascontiguousarray(p.point_sign) if self.planes else None
        self.X_all = np.ascontiguousarray(p.X_all) if self.planes else None
        self.y = np.zeros((self.n_all, 3))
        self.w = np.zeros((self.n_all, 3))
        self.generation = p.reference_generation

    def points(self, u: np.ndarray, out: np.ndarray) -> None:
        """The points (n_all, 3) (m) at the whole zone's displacements u (SPHZone.all_positions)."""
        if self.planes:
            mirror_positions(self.source, self.point_sign, self.X_all, u, out)
        else:
            np.add(self.X, u, out=out[: self.n])


class GatheredParticleContact(ParticleContact):
    """A :class:`ParticleContact` evaluated on one rank's owned particles (module docstring).

    Built by :meth:`cut` from the serial contact of the whole model; ``zones`` are then the
    rank's cut zones."""

    @classmethod
    def cut(cls, contact: ParticleContact, whole: dict, comm) -> GatheredParticleContact:
        """The rank's contact: ``whole`` maps each zone of the contact to its :class:`_WholeZone`."""
        fields = {k: getattr(contact, k) for k in contact.__dataclass_fields__}
        out = cls(**fields)
        if contact._sides:  # built by the builder's probe of the initial state: the same lists
            out._u_ref = {zi: u.copy() for zi, u in contact._u_ref.items()}  # whole-zone arrays
            out._restore = True  # rebuilt at the first evaluation without counting a rebuild
            out._generation = dict(contact._generation)
        out._whole = whole
        out._comm = comm
        out._bonds = {}  # per owner zone, its owned rows' bonds (see _bonds_of)
        out._x_own = {}  # per owner zone, its owned particles' current positions
        return out

    # ------------------------------------------------------------------ what the kernels read
    def _positions(self, zones, rub: bool) -> None:
        """Gather the owned displacements (and velocities) of every rank, then form the points."""
        for zi in self._zones:
            z, wz = zones[zi], self._whole[zi]
            if z.physics.reference_generation != wz.generation:  # a new reference, a new cut
                wz.refresh()
                self._bonds.pop(zi, None)
            k = z.n_owned
            mine = np.concatenate([z.u[:k], z.v[:k]], axis=1) if rub else z.u[:k]
            rows = self._comm.allgatherv(mine, wz.counts)
            wz.u[wz.order] = rows[:, :3]
            wz.points(wz.u, wz.y)
            self._y[zi] = wz.y
            if rub:
                wz.v[wz.order] = rows[:, 3:]
                if wz.planes:
                    mirror_vectors(wz.source, wz.point_sign, wz.v, wz.w)
                else:
                    wz.w[:] = wz.v

    def _displacements(self, zones, zi: int) -> np.ndarray:
        return self._whole[zi].u

    def _points_at(self, zones, zi: int, u: np.ndarray) -> np.ndarray:
        out = np.empty((self._whole[zi].n_all, 3))
        self._whole[zi].points(u, out)
        return out

    def _owners(self, zones, own: int, f_int: np.ndarray):
        z = zones[own]
        k = z.n_owned
        image = self._bonds_of(zones, own)[2]
        x = self._owned_x(zones, own)
        return x, image, z.mass[:k], f_int[:k], z.v[:k]

    def _partners(self, zones, other: int):
        wz = self._whole[other]
        return wz.y, wz.source, wz.point_code, wz.mass, wz.w

    def _peaks(self, fpeak: float, partners: int) -> tuple[float, int]:
        top = self._comm.allreduce_max(np.array([fpeak, float(partners)]))
        return float(top[0]), int(top[1])

    # ------------------------------------------------------------------ Verlet list
    def _side(self, zones, own: int, other: int, x: np.ndarray, y: np.ndarray, reach: float):
        """The owned particles' rows: their points are rows of the whole zone's (``x``)."""
        z = zones[own]
        k = z.n_owned
        owners = np.ascontiguousarray(x[z.gid[:k]])
        if own == other:
            bptr, bidx, _ = self._bonds_of(zones, own)
            self_index = np.ascontiguousarray(z.gid[:k], dtype=np.int64)
        else:
            bptr, bidx = np.zeros(k + 1, dtype=np.int64), np.zeros(0, dtype=np.int32)
            self_index = np.zeros(0, dtype=np.int64)
        return self._scan(own, owners, k, y, bptr, bidx, self_index, reach)

    def _owned_x(self, zones, own: int) -> np.ndarray:
        """The owned particles' current positions (k, 3) (m): rows of the whole zone's points."""
        z = zones[own]
        k = z.n_owned
        buf = self._x_own.get(own)
        if buf is None or buf.shape[0] != k:
            buf = self._x_own[own] = np.empty((k, 3))
        np.take(self._whole[own].y, z.gid[:k], axis=0, out=buf)
        return buf

    def _bonds_of(self, zones, own: int):
        """(bptr (k+1,), bidx int32 (nnz_owned,), image (8, k)) of the owned rows of zone ``own``:
        the cut neighbour list's first k rows with their points named by whole-zone index (the
        serial rows, sorted), and whether each owned particle has an image of each code."""
        got = self._bonds.get(own)
        if got is None:
            z = zones[own]
            k = z.n_owned
            nl = z.physics.neighbours
            bptr = np.ascontiguousarray(nl.ptr[: k + 1])
            bidx = np.ascontiguousarray(z.physics.point_gid[nl.idx[: bptr[-1]]], dtype=np.int32)
            image = np.ascontiguousarray(z.physics.image_index[:, :k])
            got = self._bonds[own] = (bptr, bidx, image)
        return got
