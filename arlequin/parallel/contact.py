"""The penalty contact of a rigid body in a decomposed run (arlequin/contact/penalty.py).

Every rank holds the whole body (a few numbers: its translation, attitude and angular momentum)
and steps it the same way from the same force and moment. Each rank evaluates the contact on
the points it owns only; the body's force and moment are the sums of the particles' terms,
which the serial kernels add in particle order: here each rank sends the terms of its
penetrating particles with their global ids, and every rank adds them in global order, so the
body's force and moment, hence its motion, are the serial ones bit for bit.

Friction: a penetrating point's friction force and its history (the previous evaluation's list
and forces, which the trapezoid of the dissipation reads) live with the point on its owner,
indexed by owned row; the body's share (force and moment) is added in global order as the
normal part is, after it, as in the serial call. The contact energy, the penetration count and
the friction power are this rank's share (summed over the ranks with the balance).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np


def _ordered_sum(comm, gid: np.ndarray, terms: np.ndarray) -> np.ndarray:
    """sum over every rank's rows of ``terms`` (k, c), added one after the other in the order of
    their global ids ``gid`` (k,) (the serial kernel's particle order); (c,) zeros when none."""
    gathered = comm.allgather((gid, terms))
    gids = np.concatenate([g for g, _ in gathered])
    rows = np.concatenate([t for _, t in gathered])
    total = np.zeros(terms.shape[1])
    if gids.size:
        total += np.add.accumulate(rows[np.argsort(gids, kind="stable")], axis=0)[-1]
    return total


class GatheredRigidContact:
    """A :class:`arlequin.contact.penalty.RigidContact` (with or without friction) for one rank."""

    def __init__(self, inner, comm):
        self.inner = inner
        self.comm = comm
        self.name, self.body, self.target = inner.name, inner.body, inner.target
        self.k_const, self.friction = inner.k_const, inner.friction

    @property
    def energy(self) -> float:
        return self.inner.energy

    @property
    def count(self) -> int:
        return self.inner.count

    @property
    def force_on_body(self) -> np.ndarray:
        return self.inner.force_on_body

    @property
    def moment_on_body(self) -> np.ndarray:
        return self.inner.moment_on_body

    @property
    def friction_force(self) -> np.ndarray:
        return self.inner.friction_force

    @property
    def friction_power(self) -> float:
        return self.inner.friction_power

    @property
    def peak_force(self) -> float:
        return self.inner.peak_force

    def apply(self, zones) -> None:
        """The contact on this rank's owned target points; the body's force and moment added
        over all ranks' penetrating points in global order."""
        zb, zt = zones[self.body], zones[self.target]
        rb = zb.physics
        own = zt.owned
        view = SimpleNamespace(X=zt.X[own], u=zt.u[own], v=zt.v[own], mass=zt.mass[own],
                               f_int=zt.f_int[own], n=int(zt.X[own].shape[0]), spacing=zt.spacing)
        local = list(zones)
        local[self.target] = view
        before, before_m, peak = zb.f_int[0].copy(), rb.moment.copy(), self.inner.peak_force
        self.inner.apply(local)  # this rank's particles' forces, and their local sums on the body
        c = self.inner
        k = c.count
        gid = zt.gid[c._hit[:k]]
        # f_i = (-k g) n_i: the kernel's own product, so the same bits as its sum's terms; the
        # moments (x_i - c) x f_i are the kernel's own rows
        total = _ordered_sum(self.comm, gid, np.concatenate([c._hit_fn[:k, None] * c._hit_n[:k], c._hit_m[:k]], axis=1))
        zb.f_int[0] = before
        zb.f_int[0] += total[:3]
        c.force_on_body[:] = -total[:3]
        c.moment_on_body[:] = -total[3:]
        if c.friction > 0.0:  # the friction rows of this evaluation: forces c._prev_ft (swapped in), moments
            rows = np.concatenate([c._prev_ft[:k], c._hit_mt[:k]], axis=1)
            fric = _ordered_sum(self.comm, gid, rows)
            zb.f_int[0] += fric[:3]
            c.friction_force[:] = -fric[:3]
            c.force_on_body -= fric[:3]
            c.moment_on_body -= fric[3:]
        rb.moment[:] = before_m
        rb.moment += c.moment_on_body
        c.peak_force = max(peak, float(np.linalg.norm(c.force_on_body)))  # of the whole force

    def state_arrays(self) -> dict:
        return self.inner.state_arrays()

    def load_state_arrays(self, arrays: dict) -> None:
        self.inner.load_state_arrays(arrays)
