"""Penalty contact between a rigid body and the particles of an SPH zone (node-to-surface).

For each particle at x_i = X_i + u_i with signed distance g_i = g(x_i) < 0 (inside the body,
:mod:`arlequin.contact.rigid`) and outward normal n_i = grad g (x_i):

    f_i = -k_i g_i n_i          (on the particle, pushing it out along the body's normal)
    F_body = -sum_i f_i         (on the body: equal and opposite, so momentum is conserved)
    E_c = sum_i 1/2 k_i g_i^2   (the penalty energy; f_i = -dE_c/dx_i, F_body = -dE_c/dtip)

The force derives from E_c, which depends only on the relative position of particles and body
(translation only), so the central-difference scheme conserves kinetic + internal + E_c as it
does a strain energy. Frictionless (the normal force only): a deck with ``friction > 0`` is
refused until Coulomb friction is built.

Stiffness
---------
``stiffness: auto`` takes k_i = KAPPA_AUTO m_i / dt_stable^2 (m_i the particle's weighted mass,
dt_stable the model's stable-step estimate): a penetrating particle alone on the spring then
oscillates at w_c = sqrt(KAPPA_AUTO) / dt_stable, w_c dt_stable = 0.5, far below the
central-difference limit w dt < 2. The spring adds k_i/m_i to the particle's row of M^-1 K, so
by Gershgorin the highest frequency grows at most from w_max to sqrt(w_max^2 + k/m): with
w_max dt_stable = 2 (a sharp estimate, arlequin/sph/zone.py) the step at which the contact run
stays stable is at least 2 / sqrt(4 + KAPPA_AUTO) = 0.970 x dt_stable. Any time.safety <= 0.97
(the default 0.9 included) is then stable with contact; the model's dt_stable is left as it is.
The body's own frequency, sqrt(sum k_i / M), is smaller still whenever the penetrating particles
weigh less than the body. The penetration this allows is of order v dt_stable / sqrt(KAPPA_AUTO)
= 2 v dt_stable for a particle struck at speed v (0.8 mm at 664 m/s and dt = 0.6 us).
A number (N/m) is one k for every particle; when it exceeds the auto value of the lightest
particle, the model's stable step is lowered to 2 / sqrt(4 / dt_stable^2 + k / m_min) and a
warning says so.

Broad phase: a particle farther from the body's bounding-sphere centre than its radius plus a
margin is rejected with one distance test (an O(n) serial pass: no Python loop per particle,
and a fixed summation order, so the body's force is the same run after run).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from arlequin.contact.rigid import signed_distance

#: k_i = KAPPA_AUTO m_i / dt_stable^2 for ``stiffness: auto`` (see the module docstring)
KAPPA_AUTO = 0.25


@njit(cache=True)
def penalty_forces(X, u, mass, tip, axis, perp, code, params, centre, reach2, k_const, k_per_mass,
                   f_int, out, p, nn):
    """Add the contact forces of one rigid body on the particles to their resisting force.

    f_int (n, 3) (N) is the resisting force (a = (F_ext - f_int)/m), so the force f_i on a
    particle enters as f_int_i -= f_i. k_i = k_const + k_per_mass m_i (N/m). ``centre`` (3,) and
    ``reach2`` (m^2) are the broad-phase sphere. ``out`` (5,) receives
    [E_c (J), sum f_i (3,) (N, = minus the force on the body), number of penetrating particles].
    ``p``, ``nn`` (3,) are scratch (the point and the normal).
    """
    e = 0.0
    sx = 0.0
    sy = 0.0
    sz = 0.0
    count = 0
    for i in range(X.shape[0]):
        p[0] = X[i, 0] + u[i, 0]
        p[1] = X[i, 1] + u[i, 1]
        p[2] = X[i, 2] + u[i, 2]
        d0 = p[0] - centre[0]
        d1 = p[1] - centre[1]
        d2 = p[2] - centre[2]
        if d0 * d0 + d1 * d1 + d2 * d2 > reach2:
            continue
        g = signed_distance(p, tip, axis, perp, code, params, nn)
        if g >= 0.0:
            continue
        k = k_const + k_per_mass * mass[i]
        fx = -k * g * nn[0]
        fy = -k * g * nn[1]
        fz = -k * g * nn[2]
        f_int[i, 0] -= fx
        f_int[i, 1] -= fy
        f_int[i, 2] -= fz
        sx += fx
        sy += fy
        sz += fz
        e += 0.5 * k * g * g
        count += 1
    out[0] = e
    out[1] = sx
    out[2] = sy
    out[3] = sz
    out[4] = count


@dataclass
class RigidContact:
    """Penalty contact of rigid zone ``body`` on SPH zone ``target`` (indices into model.zones).

    ``k_const`` (N/m) and ``k_per_mass`` (N/m/kg): k_i = k_const + k_per_mass m_i.
    ``energy`` (J), ``force_on_body`` (3,) (N) and ``count`` are those of the last evaluation
    (at the current u); ``peak_force`` (N) the largest |force_on_body| so far.
    """

    name: str
    body: int
    target: int
    k_const: float
    k_per_mass: float
    energy: float = 0.0
    count: int = 0
    peak_force: float = 0.0

    def __post_init__(self):
        self._out = np.zeros(5)
        self._p = np.zeros(3)
        self._n = np.zeros(3)
        self.force_on_body = np.zeros(3)

    def apply(self, zones) -> None:
        """Add the contact forces at the current positions to both zones' f_int."""
        zb, zt = zones[self.body], zones[self.target]
        rb = zb.physics
        tip = zb.X[0] + zb.u[0]
        centre, radius = rb.bounding_sphere(tip)
        # the positions are the current ones: the margin only guards round-off at the sphere
        reach = radius + zt.spacing
        penalty_forces(zt.X, zt.u, zt.mass, tip, rb.axis, rb.perp, rb.shape.code, rb.shape.params,
                       centre, reach * reach, self.k_const, self.k_per_mass, zt.f_int, self._out,
                       self._p, self._n)
        self.energy = float(self._out[0])
        self.count = int(self._out[4])
        # the body's resisting force is the sum of the particle forces (minus the force on it)
        zb.f_int[0] += self._out[1:4]
        self.force_on_body[:] = -self._out[1:4]
        self.peak_force = max(self.peak_force, float(np.linalg.norm(self.force_on_body)))

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The last evaluation (energy J, count, force on the body N) and the peak force (N),
        for a checkpoint."""
        return {"energy": np.array(self.energy), "count": np.array(self.count, dtype=np.int64),
                "peak_force": np.array(self.peak_force), "force_on_body": self.force_on_body}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_arrays`."""
        for k in ("energy", "count", "peak_force", "force_on_body"):
            if k not in arrays:
                raise ValueError(f"contact {self.name}: the checkpoint has no array {k!r}")
        self.energy = float(arrays["energy"])
        self.count = int(arrays["count"])
        self.peak_force = float(arrays["peak_force"])
        self.force_on_body[:] = np.asarray(arrays["force_on_body"], dtype=np.float64).reshape(3)
