"""The explicit central-difference loop with the Arlequin multiplier correction (METHOD.md §5).

The step may change along the run (``model.step_policy``, arlequin/model/timestep.py
StepPolicy): the variable-step central difference of Belytschko, Liu & Moran (2000, section
6.2, Box 6.1). With the half steps dt^{n+1/2} = t^{n+1} - t^n, the kick step
dt^n = t^{n+1/2} - t^{n-1/2} = (dt^{n-1/2} + dt^{n+1/2}) / 2:

    v^{n+1/2} = v^{n-1/2} + dt^n a^n,    u^{n+1} = u^n + dt^{n+1/2} v^{n+1/2},

and what uses "the step" uses the one its equation needs (:class:`Clock`): the kick step for the
prescribed-velocity accelerations, the coupling correction and the leapfrog kinetic energy (they
bring or read v^{n+1/2}); the half step just taken for the work trapezoids and the material's
rate (the time from the last evaluation); the half step before t^n for v^n = v^{n-1/2} +
dt^{n-1/2}/2 a^n (the observers). dt^{n+3/2} is chosen from u^{n+1}, v^{n+1/2} before the forces
at u^{n+1} are evaluated, since a^{n+1} (prescribed, coupled) depends on it. While the step does
not change every one of these is the fixed step, to the bit.

Orchestration only: the arithmetic is in the zones' kernels (called through
:class:`arlequin.model.zone.ZonePhysics`, never by kind), :mod:`arlequin.stepping.central_difference`
and the coupling operators; sampling and writing go through the ``observer`` passed in.
"""

from __future__ import annotations

import math
import time

import numpy as np

from arlequin.stepping import balance
from arlequin.stepping.balance import Balance, Instability
from arlequin.stepping.central_difference import (
    PARALLEL_MIN_POINTS,
    chunk_buffer,
    free_acceleration,
    free_acceleration_parallel,
    kick_drift,
    kick_drift_parallel,
    trapezoid_work,
)
from arlequin.stepping.checkpoint import RunControl

__all__ = ["Clock", "Instability", "Observer", "Stepper", "run"]


class Clock:
    """The time of each step on a piecewise-constant step, and the run's last step.

    t^n = ``t_origin`` + (n - ``origin``) ``dt`` since the last step change (origin 0, t 0 for a
    run whose step never changes: t^n = n dt, the fixed-step times to the bit).

    Attributes
    ----------
    dt_prev, dt : float
        dt^{n-1/2} and dt^{n+1/2} (s) at the top of step n (dt: the coming step).
    origin : int
        The step of the last change, at time ``t_origin`` (s).
    last : int
        The run's last step as planned on the current step (``model.n_steps``).
    changes : int
        Step changes so far; ``dt_min``, ``dt_max`` (s): the smallest and largest step taken.
    estimate : float
        The last stable-step estimate (s) (the model's initial one until the first).
    """

    #: the fields a checkpoint saves (``clock.<name>``), floats then integers
    FLOATS = ("dt_prev", "dt", "t_origin", "dt_min", "dt_max", "estimate")
    INTS = ("origin", "last", "changes")

    def __init__(self, dt: float, last: int, estimate: float):
        self.dt_prev = self.dt = self.dt_min = self.dt_max = float(dt)
        self.t_origin = 0.0
        self.origin = 0
        self.last = int(last)
        self.changes = 0
        self.estimate = float(estimate)

    @property
    def kick(self) -> float:
        """dt^n = (dt^{n-1/2} + dt^{n+1/2}) / 2 (s): dt itself while the step does not change."""
        return 0.5 * (self.dt_prev + self.dt)

    def time(self, step: int) -> float:
        """t^step (s), for a step at or after the last change."""
        return self.t_origin + (step - self.origin) * self.dt

    def change(self, step: int, t: float, dt: float, last: int) -> None:
        """From ``step`` at time t (s) on, the step is dt (s) and the run ends at ``last``."""
        self.dt, self.origin, self.t_origin, self.last = float(dt), int(step), float(t), int(last)
        self.changes += 1
        self.dt_min = min(self.dt_min, self.dt)
        self.dt_max = max(self.dt_max, self.dt)

    def state_arrays(self) -> dict[str, np.ndarray]:
        out = {f"clock.{k}": np.array(getattr(self, k)) for k in self.FLOATS}
        out.update({f"clock.{k}": np.array(getattr(self, k), dtype=np.int64) for k in self.INTS})
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        for k in self.FLOATS:
            setattr(self, k, float(arrays[f"clock.{k}"]))
        for k in self.INTS:
            setattr(self, k, int(arrays[f"clock.{k}"]))


class Observer:
    """What the loop calls at t^n: ``track`` every coarse step, then ``sample`` (with the
    measured balance) when ``due``. This base samples every step and tracks nothing; the
    program's observer is :class:`arlequin.results.recorder.Recorder`."""

    def track(self, model) -> None:
        pass

    def due(self, step: int, t: float, model, dt: float) -> bool:
        return True

    def sample(self, step: int, t: float, model, bal, dt: float) -> None:
        raise NotImplementedError


class PhaseTimer:
    """Wall time per phase of the step (s)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.seconds[phase] = self.seconds.get(phase, 0.0) + now - self._t
        self._t = now


def largest_speed2(zones) -> float:
    """max |v|^2 over every row of every zone (NaN if some v is not finite), summed per row in
    the order of :func:`arlequin.stepping.central_difference.kick_drift`, so the same bits."""
    out = 0.0
    for z in zones:
        if z.v.shape[0]:
            s = float(np.max((z.v * z.v).sum(axis=1)))
            if s != s:
                return s
            out = max(out, s)
    return out


class Stepper:
    """The state of one run between steps: the model's arrays, the balance, the work buffers.

    ``evaluate`` is stages 2-5 of METHOD.md §5 at the current u (the state before the first
    step is made by the same call); ``advance`` is one whole step. ``clock`` holds the steps
    (:class:`Clock`); ``policy`` (``model.step_policy``) re-estimates them.
    """

    def __init__(self, model):
        self.model = model
        self.policy = model.step_policy
        self.every = 0 if self.policy is None else int(self.policy.every)
        self.clock = Clock(model.dt, model.n_steps, model.dt_stable)
        self.timer = PhaseTimer()
        self.balance = Balance()
        zones = model.zones
        # external force plus support reactions (their work), at t^n and t^{n+1}
        self._ext_old = [np.zeros_like(z.f_ext) for z in zones]
        self._ext_new = [np.zeros_like(z.f_ext) for z in zones]
        # a zone with no load, gravity or prescribed motion does no external work
        loaded = {ld.zone for ld in model.loads} | {p.zone for p in model.prescribed}
        loaded |= {zi for g in model.gravity for zi in g.zones}
        self._works = [zi in loaded for zi in range(len(zones))]
        self._visc_old = [None] * len(zones)
        # element-wise passes in parallel on large zones (the same bits as the serial ones)
        self._parallel = [z.n >= PARALLEL_MIN_POINTS for z in zones]
        self._chunks = chunk_buffer()
        self._row_scale = [float(np.max(abs(c.operator.L_fe).sum(axis=1))) for c in model.couplings]
        self._rubbing = [c for c in model.contacts if getattr(c, "friction", 0.0) > 0.0]  # contacts with friction
        self.speed = max((float(np.max(np.linalg.norm(z.v, axis=1), initial=0.0)) for z in zones), default=0.0)
        #: this rank's part of a decomposed run (arlequin/parallel), None in a serial run
        self.parts = model.decomposition
        if self.parts is not None:
            self.speed = self.parts.max_value(self.speed)
        self.residual = 0.0

    # ------------------------------------------------------------------ stages 2-5
    @property
    def dt(self) -> float:
        """The coming step dt^{n+1/2} (s)."""
        return self.clock.dt

    def evaluate(self, step: int, t: float, t_half: float) -> None:
        """Forces at u^n (t = t^n) and the corrected accelerations a^n, with the prescribed
        velocities reached at t_half = t^{n+1/2} by the kick step dt^n; the reactions f_eff^n.
        The material's step is dt^{n-1/2}, the time since the last evaluation."""
        model, timer = self.model, self.timer
        dt, dt_rate = self.clock.kick, self.clock.dt_prev
        for z in model.zones:  # 2. internal forces F_int from u (FE, SPH, rigid)
            z.physics.internal_forces(z.u, z.v, dt_rate, z.f_int)
            timer.lap(f"forces:{z.name}")
        if self.parts is not None:  # a reference update the ranks agree on: the zone cut anew
            for zi in self.parts.update_references(model, dt_rate):
                self._fit(zi)
        for z in model.zones:
            broken = z.physics.health()
            if self.parts is not None and z.physics.point_name == "node":  # an FE zone's report:
                broken = self.parts.broken(broken)  # what one rank finds, every rank reports
            if broken is not None:
                raise self.diagnose(step, t, f"{z.name}: {broken}")
        for c in model.contacts:  # 2b. penalty contact at u, into both sides' f_int
            c.apply(model.zones)
        if model.contacts:
            timer.lap("contact")
        self._external_forces(t)  # 3. F_ext and free accelerations a* = m^-1 (F_ext - F_int)
        for z, par in zip(model.zones, self._parallel):
            (free_acceleration_parallel if par else free_acceleration)(z.f_ext, z.f_int, z.minv, z.a)
        for p in model.prescribed:  # the acceleration that brings v^{n+1/2} to its prescribed value
            z = model.zones[p.zone]
            z.a[p.index, p.component] = (p.value * p.history.value(t_half) - z.v[p.index, p.component]) / dt
        timer.lap("integrate")
        for c in model.couplings:  # 4-5. multipliers B lambda = W, corrected accelerations
            zf, zs = model.zones[c.fe], model.zones[c.sph]
            c.operator.correct(zf.a, zs.a, zf.v, zs.v, dt)
        if model.couplings:
            timer.lap("coupling")
        self._reactions()

    def _fit(self, zi: int) -> None:
        """Zone zi's buffers to its new size after a new cut (its owned rows, first, kept)."""
        z = self.model.zones[zi]
        k = z.n_owned
        for buffers in (self._ext_old, self._ext_new, self._visc_old):
            old = buffers[zi]
            if old is not None:
                buffers[zi] = np.zeros_like(z.f_int)
                buffers[zi][:k] = old[:k]
        self._parallel[zi] = z.n >= PARALLEL_MIN_POINTS

    def _external_forces(self, t: float) -> None:
        """F_ext at t: nodal loads times their history, gravity on the weighted masses, then
        each zone's kick share (a subcycled zone's coarse nodes)."""
        model = self.model
        for z in model.zones:
            z.f_ext[:] = 0.0
        for g in model.gravity:
            acceleration = g.g * g.history.value(t)
            for zi in g.zones:
                z = model.zones[zi]
                z.f_ext += z.mass[:, None] * acceleration[None, :]
        for load in model.loads:
            z = model.zones[load.zone]
            z.f_ext[load.index] += load.share[:, None] * (load.force * load.history.value(t))[None, :]
        for z in model.zones:
            z.physics.kick_external(z.f_ext)

    def _reactions(self) -> None:
        """External forces plus the reactions on prescribed components (for the external work)."""
        model = self.model
        for zi, z in enumerate(model.zones):
            if self._works[zi]:
                self._ext_new[zi][:] = z.f_ext
        for p in model.prescribed:
            z = model.zones[p.zone]
            i, c = p.index, p.component
            self._ext_new[p.zone][i, c] = z.mass[i] * z.a[i, c] + z.f_int[i, c]

    def start(self) -> None:
        """a^0 from the initial state (t = 0 is a coarse time): the first evaluation, with
        dt^{-1/2} = dt^{1/2} = model.dt (the initial estimate is that of this state)."""
        self.evaluate(0, 0.0, 0.5 * self.dt)
        for zi, z in enumerate(self.model.zones):
            self._ext_old[zi][:] = self._ext_new[zi]
            visc = z.physics.viscous_forces()
            self._visc_old[zi] = None if visc is None else visc.copy()

    # ------------------------------------------------------------------ one step
    def advance(self, step: int) -> bool:
        """From t^n to t^{n+1}: kick-drift, the next step, evaluate at u^{n+1}, the work over
        the step. True when the step changed (from step n+1 on)."""
        model, clock = self.model, self.clock
        dt, dt_kick = clock.dt, clock.kick
        t = clock.time(step)
        t_next = t + dt
        vmax2 = 0.0
        for z, par in zip(model.zones, self._parallel):  # 1. v^{n+1/2} = v^{n-1/2} + dt^n a^n ;  u^{n+1} = u^n + dt^{n+1/2} v^{n+1/2}
            zone_vmax2 = (kick_drift_parallel(z.u, z.v, z.a, dt_kick, dt, self._chunks) if par
                          else kick_drift(z.u, z.v, z.a, dt_kick, dt))
            vmax2 = zone_vmax2 if not math.isfinite(zone_vmax2) else max(vmax2, zone_vmax2)
            if not math.isfinite(vmax2):
                break
        for zi in model.rotating:  # 1a. a rigid body's turn: L^{n+1/2} = L^{n-1/2} + dt^n M^n ; q^{n+1}
            model.zones[zi].physics.advance_rotation(dt_kick, dt)
        if self.parts is not None:  # the owners' u, v onto the ghosts; the largest speed of all
            self.timer.lap("integrate")
            self.parts.forward(model.zones)
            # taken again after the forward: a ghost's kick used its own (incomplete) force, and
            # its v is now its owner's (tet4's outer ghost ring would otherwise report 260 m/s
            # where the serial run has 1: the constraint residual is relative to this speed)
            vmax2 = self.parts.max_speed(largest_speed2(model.zones))
            self.timer.lap("exchange")
        if not math.isfinite(vmax2):
            raise self.diagnose(step + 1, t_next, "a velocity became non-finite")
        self.speed = max(self.speed, math.sqrt(vmax2))
        self.timer.lap("integrate")
        changed = self.resize(step + 1, t_next)  # 1b. dt^{n+3/2} from u^{n+1}, v^{n+1/2}
        t_half = t_next + 0.5 * clock.dt if changed else t + 1.5 * dt
        self.evaluate(step + 1, t_next, t_half)  # 2-5 at u^{n+1}
        bal = self.balance  # work of the external forces, the viscosity and the coupling over dt^{n+1/2}
        for zi, z in enumerate(model.zones):  # (over the owned points: this rank's share)
            own = z.owned
            if self._works[zi]:
                bal.external_work += trapezoid_work(z.v[own], self._ext_old[zi][own], self._ext_new[zi][own], dt)
            if self._visc_old[zi] is not None:
                bal.viscous += trapezoid_work(z.v[own], self._visc_old[zi][own], z.physics.viscous_forces()[own], dt)
        for c in model.couplings:
            bal.coupling_work += dt * c.operator.last_power
        for c in self._rubbing:  # friction dissipated over the step (arlequin/contact/penalty.py)
            bal.friction += dt * c.friction_power
        self.timer.lap("integrate")
        return changed

    def resize(self, step: int, t: float) -> bool:
        """At the top of ``step`` (time t, s), after the drift: dt_prev <- the step just taken;
        every ``policy.every`` steps, the stable step of the current state is estimated again
        and the coming step set from it (:meth:`StepPolicy.target`), the last step re-planned.
        Not at the last step (no step follows). True when the step changed."""
        clock = self.clock
        clock.dt_prev = clock.dt
        if self.every <= 0 or step % self.every or step >= clock.last:
            return False
        policy = self.policy
        clock.estimate = policy.estimate(self.model)
        dt = policy.target(clock.estimate, clock.dt)
        self.timer.lap("step size")
        if dt == clock.dt:
            return False
        clock.change(step, t, dt, policy.last_step(step, t, dt))
        self.model.n_steps = clock.last
        return True

    def diagnose(self, step: int, t: float, reason: str) -> Instability:
        """:func:`balance.diagnose` with the current step (and the current state's estimate)."""
        return balance.diagnose(self.model, step, t, self.clock.dt, reason)

    # ------------------------------------------------------------------ checkpoint
    def state_arrays(self) -> dict[str, np.ndarray]:
        """The stepper's own state between steps: balance sums, largest speed, residual since the
        last sample, the external and viscous force buffers of t^n (the work trapezoids)."""
        out = {f"balance.{k}": a for k, a in self.balance.state_arrays().items()}
        out["speed"] = np.array(self.speed)
        out["residual"] = np.array(self.residual)
        out.update(self.clock.state_arrays())
        for zi in range(len(self.model.zones)):
            out[f"ext_old.{zi}"] = self._ext_old[zi]
            out[f"ext_new.{zi}"] = self._ext_new[zi]
            if self._visc_old[zi] is not None:
                out[f"visc_old.{zi}"] = self._visc_old[zi]
        if self.parts is not None:  # the whole model's balance of a decomposed run
            out.update({f"parts.{k}": x for k, x in self.parts.state_arrays().items()})
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays`: in place of :meth:`start` when a run resumes."""
        self.balance.load_state_arrays({k[8:]: a for k, a in arrays.items() if k.startswith("balance.")})
        self.speed = float(arrays["speed"])
        self.residual = float(arrays["residual"])
        self.clock.load_state_arrays(arrays)
        self.model.n_steps = self.clock.last
        for zi in range(len(self.model.zones)):  # (a piece cut anew at the restore: its sizes)
            self._ext_old[zi] = np.array(arrays[f"ext_old.{zi}"], dtype=np.float64)
            self._ext_new[zi] = np.array(arrays[f"ext_new.{zi}"], dtype=np.float64)
            self._parallel[zi] = self.model.zones[zi].n >= PARALLEL_MIN_POINTS
            visc = arrays.get(f"visc_old.{zi}")
            self._visc_old[zi] = None if visc is None else np.array(visc, dtype=np.float64)
        if self.parts is not None:
            self.parts.load_state_arrays({k[6:]: x for k, x in arrays.items() if k.startswith("parts.")})

    # ------------------------------------------------------------------ observe
    def track_residual(self) -> None:
        """The constraint residual of the last correction, relative to (integral of N_a) x (the
        largest speed so far): checked at every fine step, reported at the sampling times."""
        for c, rs in zip(self.model.couplings, self._row_scale):
            self.residual = max(self.residual, c.operator.last_residual / (rs * max(self.speed, 1e-300)))

    def observe(self, step: int, t: float, observer) -> None:
        """Energies and checks at t^n, then the observer's sample (probes, rows, frames), when the
        observer has something due: nothing is written that the checks have not passed. The
        observer's dt is dt^{n-1/2} (v^n = v^{n-1/2} + dt^{n-1/2}/2 a^n); the leapfrog kinetic
        energy takes the kick step dt^n (v^{n+1/2} = v^{n-1/2} + dt^n a^n)."""
        observer.track(self.model)
        clock = self.clock
        if not observer.due(step, t, self.model, clock.dt_prev):
            return
        bal = self.balance
        balance.measure(self.model, bal, clock.kick)
        bal.residual, self.residual = self.residual, 0.0  # the largest since the last sample
        if self.parts is not None:  # this rank's sums and works -> the whole model's
            bal = self.parts.global_balance(bal)
        balance.check(self.model, bal, step, t, clock.dt)
        observer.sample(step, t, self.model, bal, clock.dt_prev)
        self.timer.lap("observe")


def run(model, observer, progress=None, control=None) -> dict:
    """Integrate the model from t = 0 to the first step at or after time.end (``model.n_steps``,
    re-planned when the step changes; ``model.step_policy``).

    At t^n (u^n, v^{n-1/2}, a^n, so v^n = v^{n-1/2} + dt^{n-1/2}/2 a^n), before each step and once
    at the end (with subcycling, model.substeps = m > 1, at the coarse times only, where every
    node is synchronised), ``observer.track(model)`` is called, then, if ``observer.due(step, t,
    model, dt)``, the balance is measured and checked and ``observer.sample(step, t, model,
    balance, dt)`` is called, with dt = dt^{n-1/2}.
    ``control`` (:class:`arlequin.stepping.checkpoint.RunControl`) starts or resumes the run,
    writes its checkpoints and stops it on request, between two steps.
    Returns the phase timers and counters (the steps: dt_min, dt_max, dt_changes); raises
    :class:`Instability`.
    """
    control = RunControl() if control is None else control
    stepper = Stepper(model)
    clock = stepper.clock
    first = step = control.begin(stepper, observer)   # a^0 from u^0, v^{-1/2}, or a checkpoint
    while True:
        t = clock.time(step)                          # t^n = t_origin + (n - origin) dt
        if model.decomposition is not None:           # a stop asked of one rank stops them all here
            model.decomposition.agree_stop(control)
        if step >= control.due and control.act(step, stepper, observer):  # checkpoint; stop
            break
        stepper.track_residual()
        for g in model.guards:                        # e.g. fe_damage (arlequin/coupling/fe_damage.py)
            g.check(model, step, t)
        if step % model.substeps == 0:                # observe at t^n (coarse times)
            stepper.observe(step, t, observer)
            if progress is not None:
                progress(step, t)
        if step >= clock.last:                        # t^n at or past time.end (or time.max_steps)
            break
        if stepper.advance(step):                     # kick-drift, next step, forces, a^{n+1}, work
            control.retime(step + 1, clock)           # a new step: the checkpoints' steps again
        step += 1
    bal = stepper.balance
    return {"phases": stepper.timer.seconds, "steps": model.n_steps, "final_time": t,
            "energy_scale": bal.energy_scale, "energy_error": bal.error, "first_step": first,
            "stopped": control.stopped, "stopped_at": control.last_step if control.stopped else None,
            "dt_min": clock.dt_min, "dt_max": clock.dt_max, "dt_changes": clock.changes,
            "dt_final": clock.dt_prev}
