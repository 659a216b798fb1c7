"""Kernels of the explicit central-difference scheme (explicit Newmark, gamma = 1/2, beta = 0).

State layout, for one zone of n points (FE nodes or SPH particles):
    u, v, a (n, 3) float64: displacement (m) at t^n, velocity (m/s) at t^{n-1/2},
    acceleration (m/s^2) at t^n; m (n,) lumped weighted mass (kg); minv (n, 3) 1/m on free
    components and 0 on fixed or prescribed ones.

These kernels are memory-bound single passes (tens of microseconds for 10^5 points): they run
serially on purpose. A parallel launch costs more than the pass whenever the other core is busy,
and serial sums are identical run after run whatever the thread count.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def kick_drift(u, v, a, dt):
    """v^{n+1/2} = v^{n-1/2} + dt a^n ;  u^{n+1} = u^n + dt v^{n+1/2}.

    Returns the largest squared speed, or NaN if any component is not finite (the caller stops
    the run before anything non-finite is written).
    """
    vmax2 = 0.0
    for i in range(u.shape[0]):
        s = 0.0
        for k in range(3):
            vk = v[i, k] + dt * a[i, k]
            v[i, k] = vk
            u[i, k] += dt * vk
            s += vk * vk
        if not (s <= vmax2):  # also true for NaN, which then sticks
            vmax2 = s
    return vmax2


@njit(cache=True)
def free_acceleration(f_ext, f_int, minv, a):
    """a* = m^-1 (F_ext - F_int) on free components, 0 on fixed or prescribed ones."""
    for i in range(a.shape[0]):
        for k in range(3):
            a[i, k] = minv[i, k] * (f_ext[i, k] - f_int[i, k])


@njit(cache=True)
def leapfrog_energy_momentum(v, a, m, dt, out):
    """Kinetic energy and momentum at t^n from v^{n-1/2} and a^n.

    K^n = 1/2 v^{n-1/2} . m v^{n+1/2}  (leapfrog product: with the strain energy at u^n it is
    conserved to round-off by the central-difference scheme in a linear elastic run),
    p^n = sum m (v^{n-1/2} + v^{n+1/2}) / 2.
    ``out`` (4,) receives [K, p_x, p_y, p_z].
    """
    k_e = 0.0
    px = 0.0
    py = 0.0
    pz = 0.0
    for i in range(v.shape[0]):
        mi = m[i]
        v0 = v[i, 0]
        v1 = v[i, 1]
        v2 = v[i, 2]
        w0 = v0 + dt * a[i, 0]
        w1 = v1 + dt * a[i, 1]
        w2 = v2 + dt * a[i, 2]
        k_e += 0.5 * mi * (v0 * w0 + v1 * w1 + v2 * w2)
        px += 0.5 * mi * (v0 + w0)
        py += 0.5 * mi * (v1 + w1)
        pz += 0.5 * mi * (v2 + w2)
    out[0] = k_e
    out[1] = px
    out[2] = py
    out[3] = pz


@njit(cache=True)
def trapezoid_work(v, f_old, f_new, dt):
    """Work of a force over one step: dt v^{n+1/2} . (f^n + f^{n+1}) / 2; then f_old <- f_new."""
    s = 0.0
    for i in range(v.shape[0]):
        for k in range(3):
            s += v[i, k] * (f_old[i, k] + f_new[i, k])
            f_old[i, k] = f_new[i, k]
    return 0.5 * dt * s
