"""The running energy balance of a run and the checks that declare it unstable.

Energies (J) at t^n: kinetic by the leapfrog product 1/2 v^{n-1/2} . m v^{n+1/2}, plus the
turning rigid bodies' 1/2 L^{n-1/2} . I^-1 L^{n+1/2} (with the
strain energy at u^n it is an exact invariant of central differences in a linear elastic run,
METHOD.md §5), strain, hourglass, viscous, damage, fracture and friction dissipation, contact,
and the work of the external forces and of the coupling. ``total`` = stored + dissipated - work in,
constant in an exact run.

Instability checks: the leapfrog balance alone cannot see a linear instability (it is an exact
invariant of the scheme for any step), so a run is declared unstable when the leapfrog kinetic
energy turns negative (velocities flipping sign every step: the odd-even mode of a step above
the stable limit), when the energy error exceeds :data:`ENERGY_BOUND` of the energy put in, or
when more energy is stored than was put in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from arlequin.stepping.central_difference import leapfrog_energy_momentum

#: a run whose energy error exceeds this share of the energy put in is declared unstable
ENERGY_BOUND = 0.10
#: ... and so is one whose leapfrog kinetic energy falls below -NEGATIVE_KINETIC x that energy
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
    """Running energy balance (J) and weighted momentum (kg m/s) at t^n.

    ``total0`` is the total at the first measure and ``energy_scale`` the largest energy put in
    so far (initial energy plus the work of loads and supports), both set by :func:`measure`.
    """

    kinetic: float = 0.0
    internal: float = 0.0
    hourglass: float = 0.0
    viscous: float = 0.0
    damage: float = 0.0
    #: energy released by fracture (removed SPH bonds, hourglass stiffness lost to damage)
    fracture: float = 0.0
    #: energy dissipated by contact friction (summed by the stepper, arlequin/contact/penalty.py)
    friction: float = 0.0
    external_work: float = 0.0
    coupling_work: float = 0.0
    contact: float = 0.0
    momentum: np.ndarray = field(default_factory=lambda: np.zeros(3))
    residual: float = 0.0
    total0: float | None = None
    energy_scale: float = 0.0
    _em: np.ndarray = field(default_factory=lambda: np.zeros(4), repr=False)

    #: the sums a run carries from step to step (the rest is measured again at each sample)
    SUMS = ("kinetic", "internal", "hourglass", "viscous", "damage", "fracture", "friction", "external_work", "coupling_work",
            "contact", "residual", "energy_scale")

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The running sums, ``total0`` (NaN before the first measure) and the momentum."""
        out = {k: np.array(getattr(self, k)) for k in self.SUMS}
        out["total0"] = np.array(np.nan if self.total0 is None else self.total0)
        out["momentum"] = self.momentum
        return out

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays` (KeyError on a missing name)."""
        for k in self.SUMS:
            setattr(self, k, float(arrays[k]))
        t0 = float(arrays["total0"])
        self.total0 = None if t0 != t0 else t0
        self.momentum[:] = arrays["momentum"]

    @property
    def total(self) -> float:
        return (self.kinetic + self.internal + self.hourglass + self.viscous + self.damage + self.fracture + self.friction + self.contact
                - self.external_work - self.coupling_work)

    @property
    def error(self) -> float:
        """|total - total0| (J)."""
        return abs(self.total - (self.total0 or 0.0))


def measure(model, bal: Balance, dt: float) -> None:
    """The stored and kinetic energies and the momentum at t^n (the work terms are summed by
    the stepper); sets ``total0`` at the first call and raises ``energy_scale``. ``dt`` (s) is
    the kick step dt^n = (dt^{n-1/2} + dt^{n+1/2}) / 2 that makes v^{n+1/2} from v^{n-1/2}."""
    em = bal._em
    bal.kinetic = 0.0
    bal.momentum[:] = 0.0
    for z in model.zones:  # over the owned points (all of them in a serial run)
        own = z.owned
        leapfrog_energy_momentum(z.v[own], z.a[own], z.mass[own], dt, em)
        bal.kinetic += em[0]
        bal.momentum += em[1:]
    for zi in model.rotating:  # a turning rigid body's leapfrog product (arlequin/contact/attitude.py)
        z = model.zones[zi]
        if z.mass[z.owned].size:  # counted once: by the rank that owns the body
            bal.kinetic += z.physics.rotational_energy(dt)
    bal.internal = sum(z.physics.strain_energy() for z in model.zones)
    bal.hourglass = sum(z.physics.hourglass_energy() for z in model.zones)
    bal.damage = sum(z.physics.damage_dissipation() for z in model.zones)
    bal.fracture = sum(z.physics.fracture_dissipation() for z in model.zones)
    bal.contact = sum(c.energy for c in model.contacts)
    total = bal.total
    if bal.total0 is None:
        bal.total0 = total
    bal.energy_scale = max(bal.energy_scale, abs(bal.total0) + abs(bal.external_work))


def check(model, bal: Balance, step: int, t: float, dt: float, dt_stable: float | None = None) -> None:
    """Raise :class:`Instability` when the balance says the run is no longer physics (``dt``,
    ``dt_stable``: the current step and stable estimate, s, for the diagnosis).

    Not at t = 0: under a step load the leapfrog product there is -dt^2/8 a.m a by construction.
    """
    scale = bal.energy_scale
    if not (scale > 0 and step > 0):
        return
    if bal.kinetic < -NEGATIVE_KINETIC * scale:
        raise diagnose(model, step, t, dt, "the leapfrog kinetic energy went negative "
                       f"({bal.kinetic / scale:.3g} of the energy put in): velocities flip sign every step",
                       dt_stable=dt_stable)
    if not bal.error <= ENERGY_BOUND * scale:  # NaN included
        raise diagnose(model, step, t, dt, f"the energy error grew to {bal.error / scale:.3g} of the energy put in",
                       dt_stable=dt_stable)
    stored = bal.internal + bal.hourglass + bal.contact
    if stored > (1.0 + ENERGY_BOUND) * scale + abs(bal.coupling_work):
        raise diagnose(model, step, t, dt, f"the stored energy grew to {stored / scale:.3g} of the energy put in",
                       dt_stable=dt_stable)


def diagnose(model, step: int, t: float, dt: float, reason: str, dt_stable: float | None = None) -> Instability:
    """An :class:`Instability` naming the fastest point and the likely cause; ``dt_stable`` (s):
    the estimate to compare dt with (default: that of the current state where it is finite,
    ``model.step_policy``, else the model's initial one)."""
    if dt_stable is None:
        policy = getattr(model, "step_policy", None)
        with np.errstate(all="ignore"):
            now = policy.estimate(model) if policy is not None else math.nan
        dt_stable = now if 0.0 < now < math.inf else model.dt_stable
    where = ""
    worst = -1.0
    for z in model.zones:
        speed = np.linalg.norm(np.nan_to_num(z.v, nan=np.inf), axis=1)
        i = int(np.argmax(speed))
        if speed[i] > worst:
            worst = float(speed[i])
            where = f"{z.name} {z.physics.point_name} {int(z.gid[i])} at X = {np.array2string(z.X[i], precision=4)} m"
    if getattr(model, "decomposition", None) is not None:  # the fastest point of all the ranks
        worst, where = model.decomposition.fastest(worst, where)
    ratio = dt / dt_stable
    cause = (
        f"the time step dt = {dt:.4g} s is {ratio:.3g} x the stable estimate {dt_stable:.4g} s; "
        "lower time.safety (or time.dt) below 1"
        if ratio > 0.999
        else f"dt = {dt:.4g} s is {ratio:.3g} x the stable estimate {dt_stable:.4g} s, so the step "
        "is not the likely cause: look for a too-small hourglass or viscosity coefficient, an extreme "
        "Arlequin weight, or an over-distorted element"
    )
    msg = f"unstable at step {step}, t = {t:.6g} s: {reason}; largest speed {worst:.4g} m/s at {where}. Likely cause: {cause}."
    return Instability(msg, step, t)
