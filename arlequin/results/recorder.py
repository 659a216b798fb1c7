"""Sampling during a run: probes, energy balance rows and field frames.

The :class:`Recorder` is the solver's observer. It reads the state at t^n (u^n, v^{n-1/2},
a^n, so v^n = v^{n-1/2} + dt/2 a^n, the average of the two half-step velocities; on the coarse
nodes of a subcycled zone a^n is the kick acceleration of the coarse time, arlequin/stepping/subcycling.py)
and hands rows and frames to the writers; it does no physics beyond interpolation.
"""

from __future__ import annotations

import numpy as np

from arlequin.results.fields import Block

ENERGY_COLUMNS = [
    "time", "kinetic", "internal", "external_work", "coupling_work", "hourglass", "contact",
    "viscous", "damage", "total", "momentum_x", "momentum_y", "momentum_z", "constraint_residual",
]


def probe_value(probe, zone, dt: float) -> float:
    """One probe's value at t^n."""
    if probe.quantity == "displacement":
        q = zone.u[probe.index]
    elif probe.quantity == "velocity":
        q = zone.v[probe.index] + 0.5 * dt * zone.a[probe.index]
    elif probe.quantity == "acceleration":
        q = zone.a[probe.index]
    else:  # force: internal (resisting) force, e.g. a support reaction
        q = zone.f_int[probe.index]
    q = np.linalg.norm(q, axis=1) if probe.component < 0 else q[:, probe.component]
    if probe.reduce == "max":
        return float(np.max(q))
    if probe.reduce == "min":
        return float(np.min(q))
    return float(probe.weights @ q)


def zone_fields(zone, variables, dt: float) -> dict:
    """The requested output variables of one zone, as arrays keyed by variable name."""
    out = {}
    for var in variables:
        if var == "displacement":
            out[var] = zone.u
        elif var == "velocity":
            out[var] = zone.v + 0.5 * dt * zone.a
        elif var == "acceleration":
            out[var] = zone.a
        else:  # a material field of the zone (stress, damage)
            out[var] = zone.physics.field(var)[1]
    return out


def field_blocks(model, variables) -> list[Block]:
    """One field block per zone: its cells (hexahedra or points) and where each variable lives."""
    blocks = []
    for z in model.zones:
        var = {}
        for name in variables:
            if name in ("displacement", "velocity", "acceleration"):
                var[name] = ("node", 3)
            else:
                where, values = z.physics.field(name)
                var[name] = (where, 1 if values.ndim == 1 else values.shape[1])
        cells, conn = z.physics.field_mesh()
        blocks.append(Block(z.name, cells, z.X, conn, var))
    return blocks


class Recorder:
    """Collects probe histories (kept in memory for the extrema) and streams every output.

    Parameters
    ----------
    probes_table, energy_table : CSV writers with ``append(row)``, or None.
    fields : a FieldWriter or None; ``field_every`` (s) and ``field_variables``.
    probe_every, energy_every : sampling intervals (s); 0 means every step.
    """

    def __init__(self, model, probes_table, energy_table, fields, field_every, field_variables,
                 probe_every=0.0, energy_every=0.0):
        self.model = model
        self.probes_table = probes_table
        self.energy_table = energy_table
        self.fields = fields
        self.field_every = field_every
        self.field_variables = list(field_variables)
        self.probe_every = probe_every
        self.energy_every = energy_every
        self._next = {"probe": 0.0, "energy": 0.0, "field": 0.0}
        self.times: list[float] = []
        self.values: list[list[float]] = []
        self.max_residual = 0.0
        self.max_energy_error = 0.0
        self.peak_kinetic = 0.0
        self._total0 = None
        self.frames = 0
        #: deepest advance (m) of each rigid body's tip along its nose direction, by part name
        self.rigid_depth: dict[str, float] = {}
        #: smallest and largest displacement (m, (3,) each, per component) of each rigid body's
        #: tip over the run, by part name (the deepest tip position along a face normal)
        self.rigid_u_min: dict[str, np.ndarray] = {}
        self.rigid_u_max: dict[str, np.ndarray] = {}

    def _due(self, key: str, t: float, every: float, dt: float, last: bool) -> bool:
        if last or t >= self._next[key] - 1e-6 * dt:
            # the schedule is k * every, so frames do not drift by a fraction of a step each
            while every > 0 and self._next[key] <= t + 1e-6 * dt:
                self._next[key] += every
            return True
        return False

    def sample(self, step, t, model, bal, dt, last=False):
        last = last or step == model.n_steps
        self.max_residual = max(self.max_residual, bal.residual)
        self.peak_kinetic = max(self.peak_kinetic, bal.kinetic)
        if self._total0 is None:
            self._total0 = bal.total
        self.max_energy_error = max(self.max_energy_error, abs(bal.total - self._total0))
        for z in model.zones:
            if z.kind == "rigid":
                depth = float(z.u[0] @ z.physics.axis)
                self.rigid_depth[z.name] = max(self.rigid_depth.get(z.name, depth), depth)
                if z.name in self.rigid_u_min:
                    np.minimum(self.rigid_u_min[z.name], z.u[0], out=self.rigid_u_min[z.name])
                    np.maximum(self.rigid_u_max[z.name], z.u[0], out=self.rigid_u_max[z.name])
                else:
                    self.rigid_u_min[z.name] = z.u[0].copy()
                    self.rigid_u_max[z.name] = z.u[0].copy()
        if model.probes and self._due("probe", t, self.probe_every, dt, last):
            row = [probe_value(p, model.zones[p.zone], dt) for p in model.probes]
            self.times.append(t)
            self.values.append(row)
            if self.probes_table is not None:
                self.probes_table.append([t, *row])
        if self.energy_table is not None and self._due("energy", t, self.energy_every, dt, last):
            self.energy_table.append([
                t, bal.kinetic, bal.internal, bal.external_work, bal.coupling_work, bal.hourglass,
                bal.contact, bal.viscous, bal.damage, bal.total, *bal.momentum, bal.residual,
            ])
        if self.fields is not None and self._due("field", t, self.field_every, dt, last):
            data = {z.name: zone_fields(z, self.field_variables, dt) for z in model.zones}
            self.fields.write_frame(t, data)
            self.frames += 1
            for table in (self.probes_table, self.energy_table):
                if table is not None:
                    table.flush()

    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (m,), values (m, n_probes))."""
        if not self.times:  # a deck without probes
            return np.zeros(0), np.zeros((0, 0))
        return np.asarray(self.times), np.asarray(self.values).reshape(len(self.times), -1)
