"""The Arlequin coupling of a decomposed run: the overlap's points gathered on every rank.

The multiplier system B lambda = W is small (the overlap's FE nodes), its rows read the a and v
of the overlap's nodes and particles only. Each step every rank sends the rows of the overlap
points it owns to all (one allgather), so each holds the overlap's a and v in the serial order
and solves the serial system with the serial factors: lambda, its power and its residual are
the serial run's bit for bit on every rank, and each rank corrects its local points.
"""

from __future__ import annotations

import numpy as np

from arlequin.coupling.arlequin import Coupling


def compact(op: Coupling) -> Coupling:
    """The same coupling on the overlap's points only: columns renumbered 0 .. k-1 in the order
    of ``fe_nodes`` and ``sph_particles`` (a monotone renumbering: each row keeps its order)."""
    fe, sph = op.fe_nodes, op.sph_particles
    L_fe, L_sph = op.L_fe[:, fe].tocsr(), op.L_sph[:, sph].tocsr()
    c = Coupling(L_fe_full=L_fe, L_sph_full=L_sph, fe_nodes=np.arange(fe.shape[0], dtype=np.int64),
                 sph_particles=np.arange(sph.shape[0], dtype=np.int64), minv_fe=op._minv_fe,
                 minv_sph=op._minv_sph, factors=op._factors, gauss_order=op.gauss_order,
                 element_size=op.element_size, particle_spacing=op.particle_spacing,
                 overlap_volume=op.overlap_volume, operator=op.operator, length=op.length)
    c.last_multipliers = op.last_multipliers.copy()
    return c


class GatheredCoupling:
    """A :class:`Coupling` for one rank of a decomposed run (the solver calls :meth:`correct`)."""

    def __init__(self, op: Coupling, comm, fe_map, sph_map, rank: int):
        """``fe_map``, ``sph_map``: (local index of each global point or -1, rank of each point)."""
        self.comm = comm
        self.inner = compact(op)
        (fe_local, fe_part), (sph_local, sph_part) = fe_map, sph_map
        fe, sph = op.fe_nodes, op.sph_particles
        own_fe, own_sph = fe_part[fe] == rank, sph_part[sph] == rank
        # owned overlap points: their local rows and their compact rows
        self._send_fe = (fe_local[fe[own_fe]], np.nonzero(own_fe)[0])
        self._send_sph = (sph_local[sph[own_sph]], np.nonzero(own_sph)[0])
        # every local overlap point (owned or ghost) gets its corrected acceleration back
        hf = fe_local[fe] >= 0
        self._back_fe = (fe_local[fe[hf]], np.nonzero(hf)[0])
        self._sph = sph
        self.recut_sph(sph_local)
        # every rank's owned overlap rows, in rank order: where each lands in the compact arrays
        counts = comm.allgather((self._send_fe[1].shape[0], self._send_sph[1].shape[0]))
        self._counts = [a + b for a, b in counts]
        at = comm.allgather((self._send_fe[1], self._send_sph[1]))
        self._recv_fe = np.concatenate([np.concatenate([f, np.full(s_.shape[0], -1)]) for f, s_ in at]).astype(np.int64)
        self._recv_sph = np.concatenate([np.concatenate([np.full(f.shape[0], -1), s_]) for f, s_ in at]).astype(np.int64)
        self._is_fe = self._recv_fe >= 0
        self._is_sph = self._recv_sph >= 0
        self._send = np.zeros((self._counts[comm.rank], 6))
        self._a_fe = np.zeros((fe.shape[0], 3))
        self._v_fe = np.zeros((fe.shape[0], 3))
        self._a_sph = np.zeros((sph.shape[0], 3))
        self._v_sph = np.zeros((sph.shape[0], 3))
        self.operator, self.length = op.operator, op.length
        self.gauss_order, self.n_multipliers = op.gauss_order, op.n_multipliers
        self.element_size, self.particle_spacing = op.element_size, op.particle_spacing

    def recut_sph(self, sph_local: np.ndarray) -> None:
        """The SPH zone's local rows after a new cut (``sph_local``: whole -> local or -1; the
        owned rows, which the gather sends, do not move)."""
        hs = sph_local[self._sph] >= 0
        self._back_sph = (sph_local[self._sph[hs]], np.nonzero(hs)[0])

    @property
    def L_fe(self):
        return self.inner.L_fe

    @property
    def L_sph(self):
        return self.inner.L_sph

    @property
    def last_multipliers(self):
        return self.inner.last_multipliers

    @property
    def last_residual(self) -> float:
        return self.inner.last_residual

    @property
    def last_power(self) -> float:
        return self.inner.last_power

    def state_arrays(self) -> dict:
        return self.inner.state_arrays()

    def load_state_arrays(self, arrays: dict) -> None:
        self.inner.load_state_arrays(arrays)

    def correct(self, a_fe, a_sph, v_fe, v_sph, dt: float) -> None:
        """:meth:`Coupling.correct` on the gathered overlap, then this rank's local rows."""
        (lf, _), (ls, _) = self._send_fe, self._send_sph
        k = lf.shape[0]
        send = self._send
        send[:k, :3], send[:k, 3:] = a_fe[lf], v_fe[lf]
        send[k:, :3], send[k:, 3:] = a_sph[ls], v_sph[ls]
        rows = self.comm.allgatherv(send, self._counts)  # (a, v) of every owned overlap point
        fe, sph = self._is_fe, self._is_sph
        self._a_fe[self._recv_fe[fe]], self._v_fe[self._recv_fe[fe]] = rows[fe, :3], rows[fe, 3:]
        self._a_sph[self._recv_sph[sph]], self._v_sph[self._recv_sph[sph]] = rows[sph, :3], rows[sph, 3:]
        self.inner.correct(self._a_fe, self._a_sph, self._v_fe, self._v_sph, dt)
        (lf, cf), (ls, cs) = self._back_fe, self._back_sph
        a_fe[lf] = self._a_fe[cf]
        a_sph[ls] = self._a_sph[cs]
