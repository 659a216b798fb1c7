"""The explicit central-difference loop with the Arlequin multiplier correction (METHOD.md §5).

Orchestration only: the arithmetic is in the zones' kernels, :mod:`arlequin.stepping.central_difference`
and the coupling operators; sampling and writing go through the ``observer`` passed in.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from arlequin.stepping.central_difference import (
    free_acceleration,
    kick_drift,
    leapfrog_energy_momentum,
    trapezoid_work,
)

#: a run whose energy error exceeds this share of the energy put in is declared unstable
ENERGY_BOUND = 0.10
#: ... and so is one whose leapfrog kinetic energy falls below -NEGATIVE_KINETIC x that energy:
#: 1/2 v^{n-1/2}.m v^{n+1/2} < 0 means the velocities flip sign from step to step, the odd-even
#: mode of a step above the stable limit. (The leapfrog energy balance itself cannot see that
#: instability: kinetic + strain energy is an exact invariant of the scheme for a linear
#: system, stable or not, so it is the sign of the kinetic part that tells.)
NEGATIVE_KINETIC = 1e-3


class Instability(RuntimeError):
    """The run went unstable; ``diagnosis`` says where, when and the likely cause."""

    def __init__(self, diagnosis: str, step: int, time: float):
        super().__init__(diagnosis)
        self.diagnosis = diagnosis
        self.step = step
        self.time = time


@dataclass
class Balance:
    """Running energy balance (J) and weighted momentum (kg m/s) at t^n."""

    kinetic: float = 0.0
    internal: float = 0.0
    hourglass: float = 0.0
    viscous: float = 0.0
    damage: float = 0.0
    external_work: float = 0.0
    coupling_work: float = 0.0
    contact: float = 0.0
    momentum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    residual: float = 0.0

    @property
    def total(self) -> float:
        return (self.kinetic + self.internal + self.hourglass + self.viscous + self.damage + self.contact
                - self.external_work - self.coupling_work)


class PhaseTimer:
    """Wall time per phase of the step (s)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.seconds[phase] = self.seconds.get(phase, 0.0) + now - self._t
        self._t = now


def _external_forces(model, t: float, coarse: bool = True) -> None:
    """F_ext at time t: nodal loads times their history, gravity on the weighted masses.

    On the L nodes of a subcycled zone, weighted for the step's impulse (m at a coarse time, else 0).
    """
    for z in model.zones:
        z.f_ext[:] = 0.0
        for g in model.gravity:
            z.f_ext += z.mass[:, None] * g.g[None, :]
    for load in model.loads:
        z = model.zones[load.zone]
        z.f_ext[load.index] += load.share[:, None] * (load.force * load.history.value(t))[None, :]
    for z in model.zones:
        if z.subcycle is not None:
            z.subcycle.external_forces(coarse, z.f_ext)


def _internal_forces(model, dt: float, timer: PhaseTimer, full: bool = True) -> None:
    """F_int at the current u; a subcycled FE zone gives the step's kick force (arlequin/stepping/subcycling.py):
    its E_small elements, plus m times the others when ``full`` (a coarse time)."""
    for z in model.zones:
        if z.kind == "fe":
            if z.subcycle is None:
                z.physics.internal_forces(z.u, dt, z.f_int)
            elif full:
                # a subcycled zone's full evaluation closes a coarse step of m fine ones
                z.physics.internal_forces(z.u, model.substeps * dt, z.f_int)
                z.subcycle.coarse_forces(z.u, dt, z.f_int)
            else:
                z.subcycle.internal_forces(z.u, dt, z.f_int)
            timer.lap("fe_forces")
        elif z.kind == "sph":
            z.physics.internal_forces(z.u, z.v, dt, z.f_int)
            timer.lap("sph_forces")
        else:  # a rigid body: no internal force (its contact forces are added next)
            z.f_int[:] = 0.0


def _contact_forces(model, timer: PhaseTimer) -> None:
    """Penalty contact forces at the current positions, added to f_int of both sides (arlequin/contact/penalty.py)."""
    for c in model.contacts:
        c.apply(model.zones)
    if model.contacts:
        timer.lap("contact")


def _check_elements(model, step: int, t: float, dt: float, full: bool) -> None:
    for z in model.zones:
        if z.kind == "fe":
            phys = z.physics if full or z.subcycle is None else z.subcycle.physics
            det, elem = phys.min_det_F()
            if det <= 0.0:
                if phys is not z.physics:
                    elem = int(z.subcycle.small_elements[elem])
                raise _diagnose(model, step, t, dt, f"element {elem} of {z.name} inverted (det F = {det:.3g})")


def _accelerations(model, t_half_next: float, dt: float, timer: PhaseTimer) -> None:
    """Free accelerations, prescribed components, then the multiplier correction.

    For a subcycled zone f_int and f_ext are the step's kick forces, so ``a`` is the kick
    acceleration (arlequin/stepping/subcycling.py).
    """
    for z in model.zones:
        free_acceleration(z.f_ext, z.f_int, z.minv, z.a)
    for p in model.prescribed:
        z = model.zones[p.zone]
        # the acceleration that brings v^{n+1/2} to the prescribed value at t^{n+1/2}
        z.a[p.index, p.component] = (p.value * p.history.value(t_half_next) - z.v[p.index, p.component]) / dt
    timer.lap("integrate")
    for c in model.couplings:
        zf, zs = model.zones[c.fe], model.zones[c.sph]
        c.operator.correct(zf.a, zs.a, zf.v, zs.v, dt)
    if model.couplings:
        timer.lap("coupling")


def _reaction_forces(model, f_eff: list) -> None:
    """External forces plus the reactions on prescribed components (for the external work)."""
    for z, f in zip(model.zones, f_eff):
        f[:] = z.f_ext
    for p in model.prescribed:
        z = model.zones[p.zone]
        i, c = p.index, p.component
        f_eff[p.zone][i, c] = z.mass[i] * z.a[i, c] + z.f_int[i, c]


def _diagnose(model, step: int, t: float, dt: float, reason: str) -> Instability:
    where = ""
    worst = -1.0
    for z in model.zones:
        speed = np.linalg.norm(np.nan_to_num(z.v, nan=np.inf), axis=1)
        i = int(np.argmax(speed))
        if speed[i] > worst:
            worst = float(speed[i])
            kind = {"fe": "node", "sph": "particle"}.get(z.kind, "body")
            where = f"{z.name} {kind} {i} at X = {np.array2string(z.X[i], precision=4)} m"
    ratio = dt / model.dt_stable
    cause = (
        f"the time step dt = {dt:.4g} s is {ratio:.3g} x the stable estimate {model.dt_stable:.4g} s; "
        "lower time.safety (or time.dt) below 1"
        if ratio > 0.999
        else f"dt = {dt:.4g} s is {ratio:.3g} x the stable estimate {model.dt_stable:.4g} s, so the step "
        "is not the likely cause: look for a too-small hourglass or viscosity coefficient, an extreme "
        "Arlequin weight, or an over-distorted element"
    )
    msg = f"unstable at step {step}, t = {t:.6g} s: {reason}; largest speed {worst:.4g} m/s at {where}. Likely cause: {cause}."
    return Instability(msg, step, t)


def run(model, observer, progress=None) -> dict:
    """Integrate the model from t = 0 to n_steps * dt.

    ``observer.sample(step, t, model, balance, dt)`` is called at t^n before each step (with
    u^n, v^{n-1/2}, a^n (the kick acceleration on subcycled nodes), so v^n = v^{n-1/2} + dt/2 a^n)
    and once at the end. With subcycling (model.substeps = m > 1) it is called at the coarse
    times only (step % m == 0), where every node is synchronised.
    Returns the phase timers and counters; raises :class:`Instability`.
    """
    dt = model.dt
    m = model.substeps
    timer = PhaseTimer()
    bal = Balance()
    zones = model.zones
    work_ext = [np.zeros_like(z.f_ext) for z in zones]
    work_ext_new = [np.zeros_like(z.f_ext) for z in zones]
    visc_old = [np.zeros_like(z.f_int) if z.kind == "sph" else None for z in zones]
    em = np.zeros(4)

    # a^0 from the initial state (t = 0 is a coarse time)
    _internal_forces(model, dt, timer)
    _contact_forces(model, timer)
    _external_forces(model, 0.0)
    _accelerations(model, 0.5 * dt, dt, timer)
    _reaction_forces(model, work_ext)
    for z, vo in zip(zones, visc_old):
        if vo is not None and getattr(z.physics, "f_viscous", None) is not None:
            vo[:] = z.physics.f_viscous
    energy_scale = 0.0
    total0 = None
    row_scale = [float(np.max(abs(c.operator.L_fe).sum(axis=1))) for c in model.couplings]
    speed = max((float(np.max(np.linalg.norm(z.v, axis=1), initial=0.0)) for z in zones), default=0.0)
    residual = 0.0
    t = 0.0
    for step in range(model.n_steps + 1):
        t = step * dt
        # the constraint residual, relative to (integral of N_a) x (the largest speed so far),
        # is checked at every fine step; the rest of the balance at the (coarse) sampling times
        residual = max(residual, max((c.operator.last_residual / (rs * max(speed, 1e-300))
                                      for c, rs in zip(model.couplings, row_scale)), default=0.0))
        if step % m == 0:
            # observe: energies and probes at t^n (leapfrog product with the kick acceleration)
            bal.kinetic = 0.0
            bal.momentum[:] = 0.0
            for z in zones:
                leapfrog_energy_momentum(z.v, z.a, z.mass, dt, em)
                bal.kinetic += em[0]
                bal.momentum += em[1:]
            bal.internal = sum(z.physics.strain_energy() for z in zones)
            bal.hourglass = sum(z.physics.hourglass_energy() for z in zones)
            bal.damage = sum(z.physics.damage_dissipation() for z in zones)
            bal.contact = sum(c.energy for c in model.contacts)
            # the largest residual since the last sample
            bal.residual = residual
            residual = 0.0
            total = bal.total
            if total0 is None:
                total0 = total
            # the energy put in so far (initial energy, work of the loads and supports): a stored
            # or kinetic energy beyond it is not physics
            energy_scale = max(energy_scale, abs(total0) + abs(bal.external_work))
            # (not at t = 0: under a step load the leapfrog product there is -dt^2/8 a.m a, by construction)
            if energy_scale > 0 and step > 0:
                if bal.kinetic < -NEGATIVE_KINETIC * energy_scale:
                    raise _diagnose(model, step, t, dt, "the leapfrog kinetic energy went negative "
                                    f"({bal.kinetic / energy_scale:.3g} of the energy put in): velocities flip sign every step")
                if not abs(total - total0) <= ENERGY_BOUND * energy_scale:  # NaN included
                    raise _diagnose(model, step, t, dt, f"the energy error grew to {abs(total - total0) / energy_scale:.3g} of the energy put in")
                stored = bal.internal + bal.hourglass + bal.contact
                if stored > (1.0 + ENERGY_BOUND) * energy_scale + abs(bal.coupling_work):
                    raise _diagnose(model, step, t, dt, f"the stored energy grew to {stored / energy_scale:.3g} "
                                    "of the energy put in")
            observer.sample(step, t, model, bal, dt)
            timer.lap("observe")
            if progress is not None:
                progress(step, t)
        if step == model.n_steps:
            break
        # 1. v^{n+1/2} = v^{n-1/2} + dt a^n ;  u^{n+1} = u^n + dt v^{n+1/2}  (every node, every fine step)
        for z in zones:
            vmax2 = kick_drift(z.u, z.v, z.a, dt)
            if not math.isfinite(vmax2):
                raise _diagnose(model, step + 1, t + dt, dt, "a velocity became non-finite")
            speed = max(speed, math.sqrt(vmax2))
        timer.lap("integrate")
        # 2. internal forces F_int^{n+1} from u^{n+1} (subcycled zones: E_small, and m x E_large at a coarse time)
        coarse = (step + 1) % m == 0
        _internal_forces(model, dt, timer, coarse)
        _check_elements(model, step + 1, t + dt, dt, coarse)
        # 2b. penalty contact rigid body <-> particles at u^{n+1}, into both sides' f_int
        _contact_forces(model, timer)
        # 3. external forces and free accelerations a* = m^-1 (F_ext - F_int)
        _external_forces(model, t + dt, coarse)
        # 4-5. multipliers B lambda = W and corrected accelerations (in _accelerations)
        _accelerations(model, t + 1.5 * dt, dt, timer)
        # work of the external forces, the viscosity and the coupling over the step
        _reaction_forces(model, work_ext_new)
        for zi, z in enumerate(zones):
            bal.external_work += trapezoid_work(z.v, work_ext[zi], work_ext_new[zi], dt)
            if visc_old[zi] is not None and getattr(z.physics, "f_viscous", None) is not None:
                bal.viscous += trapezoid_work(z.v, visc_old[zi], z.physics.f_viscous, dt)
        for c in model.couplings:
            bal.coupling_work += dt * c.operator.last_power
        timer.lap("integrate")
    return {"phases": timer.seconds, "steps": model.n_steps, "final_time": t, "energy_scale": energy_scale,
            "energy_error": abs(bal.total - (total0 or 0.0))}
