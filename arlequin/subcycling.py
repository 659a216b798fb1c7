"""Per-zone time steps for coupled FE zones: nodal partition with linear drift.

With one step dt for every zone, set by the SPH zone, the lumped-mass FE zone runs far below its
own Courant limit, where central differences disperse more. Subcycling lets the bulk of a coupled
FE zone step at dT = m dt (Smolinski, Belytschko & Neal, "Multi-time-step integration using nodal
partitioning", IJNME 26 (1988) 349-359), while the nodes the coupling and the prescribed motions
touch keep the fine step:

- S ("small-step") nodes: the nodes of the overlap elements, the nodes of every element sharing a
  node with an overlap element (one buffer layer) and every node with a prescribed velocity;
  L nodes: the others. E_small: the elements with at least one S node.
- Per fine step s (t_s = s dt), kick v += dt w a with the kick weight w = 1 on S nodes (and on
  every particle) and, on L nodes, w = m when s % m == 0 (a coarse time) and 0 otherwise: L
  nodes get v^{T+dT/2} = v^{T-dT/2} + dT a^T and hold it, while every node drifts
  u += dt v each fine step, so the L nodes move linearly over the coarse step (the interpolation
  of the S-node forces' boundary data in the paper).
- Forces: the E_small elements every fine step (a second FEZone on the E_small sub-mesh; an S
  node belongs only to E_small elements, so its force there is its whole internal force), every
  element before each coarse time. The L-node accelerations are used only at coarse times.

The kick acceleration a_kick = w a is what the kick, the leapfrog energy and the observers'
v^n = v^{n-1/2} + dt/2 a^n use; at coarse times every node is synchronised and the observers
sample there only. Without subcycling a_kick is the same array as a.

State (one :class:`Subcycle` per subcycled FE zone, nn nodes): ``small`` (ns,) int64 S-node ids,
``large`` (nl,) int64 L-node ids, ``small_elements`` (nes,) int64 ids of E_small, ``physics`` the
FEZone of E_small over its own nodes ``sub_nodes`` (nsub,) int64 (S nodes first), ``w_fine`` and
``w_coarse`` (nn,) float64 kick weights.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from arlequin.fe.zone import FEZone


@njit(cache=True)
def gather_rows(src, idx, out):
    """out[k] = src[idx[k]] for (n, 3) arrays."""
    for k in range(idx.shape[0]):
        i = idx[k]
        for c in range(3):
            out[k, c] = src[i, c]


@njit(cache=True)
def scatter_rows(src, n_rows, idx, dst):
    """dst[idx[k]] = src[k] for k < n_rows (idx unique: one writer per row)."""
    for k in range(n_rows):
        i = idx[k]
        for c in range(3):
            dst[i, c] = src[k, c]


@njit(cache=True)
def weighted_acceleration(a, w, out):
    """a_kick = w a per node: the acceleration the kick v += dt a_kick applies (w = 1 exact)."""
    for i in range(a.shape[0]):
        wi = w[i]
        for c in range(3):
            out[i, c] = wi * a[i, c]


@dataclass(eq=False, repr=False)
class Subcycle:
    """The nodal partition of one subcycled FE zone and its small-step force evaluation."""

    m: int
    small: np.ndarray
    large: np.ndarray
    small_elements: np.ndarray
    physics: FEZone
    sub_nodes: np.ndarray
    w_fine: np.ndarray
    w_coarse: np.ndarray
    n_elements: int
    _u_sub: np.ndarray
    _f_sub: np.ndarray

    @classmethod
    def build(cls, zone, overlap_elements, prescribed_nodes, m: int) -> Subcycle:
        """Partition ``zone`` (a ZoneState of kind fe) for a ratio ``m`` >= 1.

        ``overlap_elements``: ids of the zone's overlap elements (every coupling);
        ``prescribed_nodes``: ids of its nodes with a prescribed velocity component.
        """
        phys = zone.physics
        conn = phys.conn
        nn = zone.n
        in_s = np.zeros(nn, dtype=bool)
        in_s[conn[overlap_elements].ravel()] = True  # the overlap nodes
        touching = np.any(in_s[conn], axis=1)  # the elements sharing a node with an overlap one
        in_s[conn[touching].ravel()] = True  # ... and their nodes: one buffer layer
        in_s[np.asarray(prescribed_nodes, dtype=np.int64)] = True
        small = np.flatnonzero(in_s).astype(np.int64)
        large = np.flatnonzero(~in_s).astype(np.int64)
        small_elements = np.flatnonzero(np.any(in_s[conn], axis=1)).astype(np.int64)
        # E_small over its own nodes, S nodes first, in increasing order within each group, so
        # an S node's forces are gathered from the same elements in the same order as in the zone
        used = np.unique(conn[small_elements])
        sub_nodes = np.concatenate([used[in_s[used]], used[~in_s[used]]]).astype(np.int64)
        local = np.empty(nn, dtype=np.int64)
        local[sub_nodes] = np.arange(sub_nodes.size)
        sub = FEZone.build(
            phys.X[sub_nodes], local[conn[small_elements]], phys.element, phys.material,
            phys.elem_weight[small_elements], phys.hourglass, phys.parallel,
        )  # fmt: skip
        w_fine = np.zeros(nn)
        w_fine[small] = 1.0
        w_coarse = np.full(nn, float(m))
        w_coarse[small] = 1.0
        return cls(
            m=int(m), small=small, large=large, small_elements=small_elements, physics=sub,
            sub_nodes=sub_nodes, w_fine=w_fine, w_coarse=w_coarse, n_elements=int(conn.shape[0]),
            _u_sub=np.zeros((sub_nodes.size, 3)), _f_sub=np.zeros((sub_nodes.size, 3)),
        )  # fmt: skip

    def internal_forces(self, u: np.ndarray, dt: float, f_int: np.ndarray) -> None:
        """f_int on the S nodes from the E_small elements at u (the L rows are left as they are)."""
        gather_rows(u, self.sub_nodes, self._u_sub)
        self.physics.internal_forces(self._u_sub, dt, self._f_sub)
        scatter_rows(self._f_sub, self.small.size, self.sub_nodes, f_int)

    def kick_acceleration(self, coarse: bool, a: np.ndarray, a_kick: np.ndarray) -> None:
        """a_kick = w a with w the weights of a coarse time (S: 1, L: m) or of a fine one (L: 0)."""
        weighted_acceleration(a, self.w_coarse if coarse else self.w_fine, a_kick)

    def sizes(self) -> dict:
        """Partition sizes for summary.json."""
        return {
            "m": self.m, "small_nodes": int(self.small.size), "large_nodes": int(self.large.size),
            "small_elements": int(self.small_elements.size),
            "large_elements": int(self.n_elements - self.small_elements.size),
        }  # fmt: skip


def substep_ratio(safety: float, dt_zone: float, dt: float) -> int:
    """m = max(1, floor(safety dt_zone / dt)): the largest coarse step m dt within the zone's limit.

    The relative shave of 1e-9 keeps an exact ratio (dt = safety dt_zone / 3) from rounding down.
    """
    return max(1, int(math.floor(safety * dt_zone / dt * (1.0 + 1e-9))))
