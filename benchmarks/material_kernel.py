"""Material kernel speed: microseconds per point of the Mazars, elastic, HJC and J2 stress kernels.

Times ``Material.stress`` on ``--points`` material points (default 10^5) with random
deformation gradients F = I + s N(0, 1) (s = 1e-3: most points past the damage threshold, a mix
of tension and compression), 1 and 2 threads, the median (min-max) of ``--runs`` timed runs of
``--calls`` calls after a warm-up that compiles. Three kernels side by side: the Mazars update
(closed-form eigenvalues), the same update with the Jacobi eigenvalue iterations it replaced
(issue 14; the copy below is the reference, it is not in the package), and St Venant-Kirchhoff.
The material is the paper's concrete (E 30 GPa, nu 0.22, dynamic equivalent strain,
kappa0 7.05608e-4, At 1, Bt 1e4, Ac 1.2, Bc 201.42, delay a 1, tau_c 8 us, dt 10 ns).

    python benchmarks/material_kernel.py [--points 100000] [--calls 20] [--runs 9]
    python benchmarks/material_kernel.py --check [--samples 200000]

``--check`` compares the closed-form update with the Jacobi one on random strain tensors,
degenerate ones included (uniaxial, two or three equal eigenvalues, nearly equal ones, zero),
over three history-carrying calls, and prints the largest differences of stress and damage.
Target (issue 14): at most 0.15 us per point on 2 threads (0.44 with Jacobi, 0.04 elastic);
(issue 22) J2 at most 0.12 us per point on 2 threads.
"""

from __future__ import annotations

import argparse
import math
import time

import numba
import numpy as np
from numba import njit, prange

from arlequin.materials import hjc as H
from arlequin.materials import j2 as J2
from arlequin.materials import mazars as M
from arlequin.materials.elastic import elastic_stress, green_lagrange, svk_point

YOUNG, NU = 30.0e9, 0.22
PARAMS = M.pack_params(YOUNG, NU, 7.05608e-4, 1.0, 1.0e4, 1.2, 201.42, tau_c=8.0e-6)
PARAMS_MAZARS_STRAIN = M.pack_params(YOUNG, NU, 19.3e6 / YOUNG, 1.0, 1.0e4, 1.2, 444.785,
                                     equivalent_strain="mazars", tau_c=8.0e-6)  # fmt: skip
DT = 1.0e-8


# ------------------------------------------------------------------ reference: the Jacobi update
@njit(cache=True, inline="always")
def _jacobi_rotation(app, aqq, apq, arp, arq):
    """One Jacobi rotation zeroing a_pq of a symmetric 3x3 (Numerical Recipes, 3rd ed., 11.1)."""
    theta = (aqq - app) / (2.0 * apq)
    if abs(theta) > 1e150:
        t = 0.5 / theta
    else:
        t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
        if theta < 0.0:
            t = -t
    c = 1.0 / math.sqrt(t * t + 1.0)
    s = t * c
    return app - t * apq, aqq + t * apq, c * arp - s * arq, s * arp + c * arq


@njit(cache=True, inline="always")
def jacobi_eigenvalues(a00, a11, a22, a01, a02, a12):
    """The cyclic Jacobi eigenvalues the Mazars kernel used before issue 14 (16 sweeps at most)."""
    for _ in range(16):
        off = a01 * a01 + a02 * a02 + a12 * a12
        if off == 0.0 or off <= 1e-34 * (a00 * a00 + a11 * a11 + a22 * a22):
            break
        if a01 != 0.0:
            a00, a11, a02, a12 = _jacobi_rotation(a00, a11, a01, a02, a12)
            a01 = 0.0
        if a02 != 0.0:
            a00, a22, a01, a12 = _jacobi_rotation(a00, a22, a02, a01, a12)
            a02 = 0.0
        if a12 != 0.0:
            a11, a22, a01, a02 = _jacobi_rotation(a11, a22, a12, a01, a02)
            a12 = 0.0
    return a00, a11, a22


@njit(cache=True, inline="always")
def _mazars_point_jacobi(F, params, st, dt, P):
    """arlequin.materials.mazars.mazars_point as it was before issue 14 (Jacobi eigenvalues)."""
    lam = params[0]
    mu = params[1]
    young = params[2]
    nu = params[3]
    kappa0 = params[4]
    beta = params[9]
    a = params[11]
    tau_c = params[12]
    d_crit = params[13]
    E00, E11, E22, E01, E02, E12 = green_lagrange(F)
    tr = E00 + E11 + E22
    ee = E00 * E00 + E11 * E11 + E22 * E22 + 2.0 * (E01 * E01 + E02 * E02 + E12 * E12)
    psi_e = 0.5 * lam * tr * tr + mu * ee
    e0, e1, e2 = jacobi_eigenvalues(E00, E11, E22, E01, E02, E12)

    kappa = max(st[0], kappa0, M.equivalent_strain(e0, e1, e2, nu, params[10] > 0.5))
    alpha_t = M.tension_share(e0, e1, e2, lam, mu, young, nu)
    alpha_c = 1.0 - alpha_t
    d_t = M.branch_damage(kappa, kappa0, params[5], params[6])
    d_c = M.branch_damage(kappa, kappa0, params[7], params[8])
    d_nc = 0.0
    if alpha_t > 0.0:
        d_nc += alpha_t**beta * d_t
    if alpha_c > 0.0:
        d_nc += alpha_c**beta * d_c
    d_nc = min(max(d_nc, 0.0), 1.0)

    d_old = st[1]
    if d_old >= d_crit:
        d = d_crit
    elif tau_c > 0.0:
        d = d_old
        x = d_nc - d_old
        if x > 0.0 and dt > 0.0:
            d = min(d_old - dt / tau_c * math.expm1(-a * x), d_nc)
        if d >= d_crit:
            d = d_crit
    else:
        d = min(max(d_old, d_nc), d_crit)

    st[0] = kappa
    st[1] = d
    st[2] = d_nc
    st[3] += 0.5 * (st[4] + psi_e) * (d - d_old)
    st[4] = psi_e
    return svk_point(F, lam, mu, 1.0 - d, P)


@njit(cache=True, parallel=True)
def mazars_stress_jacobi(F, params, state, dt, P, psi):
    """The pre-issue-14 Mazars kernel (Jacobi eigenvalues), for timing and the check."""
    for q in prange(F.shape[0]):
        psi[q] = _mazars_point_jacobi(F[q], params, state[q], dt, P[q])


# ------------------------------------------------------------------------------------- timing
KERNELS = {
    "mazars": (M.mazars_stress, PARAMS, M.N_STATE),
    "mazars_jacobi": (mazars_stress_jacobi, PARAMS, M.N_STATE),
    "elastic": (elastic_stress, PARAMS[:2].copy(), 0),
    # the impact concrete's f_c and T, HJC 1993's other constants
    "hjc": (H.hjc_stress, H.pack_params(YOUNG, NU, 115e6, 19.3e6), H.N_STATE),
    # J2: the Taylor bar's copper (E 117 GPa, nu 0.35, 400 MPa, linear 100 MPa) below yield
    # (most points elastic at s = 1e-3), then every call plastic (F alternating between I + s N
    # and I - s N at s = 1e-2: each call reverses the flow), linear and Johnson-Cook (4340 steel,
    # Johnson & Cook 1983's A B n C m, adiabatic heating: the Newton iteration on the rate term)
    "j2_linear": (J2.j2_stress, J2.pack_params(117e9, 0.35, "linear", 400e6, 100e6), J2.N_STATE),
    "j2_linear_plastic": (J2.j2_stress, J2.pack_params(117e9, 0.35, "linear", 400e6, 100e6),
                          J2.N_STATE),
    "j2_jc_plastic": (J2.j2_stress, J2.pack_params(200e9, 0.29, "johnson_cook", 792e6, 510e6, n=0.26,
                                                    C=0.014, m=1.03, rate_ref=1.0, room=293.0,
                                                    melt=1793.0, heat=0.9 / (7830.0 * 477.0)),
                      J2.N_STATE),
}
#: kernels timed with every call past yield (module docstring): F alternates between I +- s N
PLASTIC_EVERY_CALL = {"j2_linear_plastic", "j2_jc_plastic"}


def bench(name: str, n: int, calls: int, runs: int, threads: int) -> tuple[float, ...]:
    """Median, min, max wall microseconds per point and call of kernel ``name``, and the median
    CPU microseconds (all threads) per point and call: the work, which a shared machine
    inflates less than the wall time."""
    numba.set_num_threads(threads)
    kernel, params, n_state = KERNELS[name]
    rng = np.random.default_rng(5)
    N = rng.normal(size=(n, 3, 3))
    F = np.eye(3) + 1.0e-3 * N
    Fs = (F, F)
    if name in PLASTIC_EVERY_CALL:
        Fs = (np.eye(3) + 1.0e-2 * N, np.eye(3) - 1.0e-2 * N)
    P = np.zeros((n, 3, 3))
    psi = np.zeros(n)
    times, cpu = [], []
    for r in range(runs + 1):
        state = np.zeros((n, n_state))
        c0 = time.process_time()
        t0 = time.perf_counter()
        for c in range(calls if r else 1):
            kernel(Fs[c % 2], params, state, DT, P, psi)
        t1 = time.perf_counter()
        c1 = time.process_time()
        if r:  # run 0 compiles and touches the memory
            times.append((t1 - t0) / (calls * n) * 1e6)
            cpu.append((c1 - c0) / (calls * n) * 1e6)
    t = np.array(times)
    return float(np.median(t)), float(t.min()), float(t.max()), float(np.median(cpu))


# -------------------------------------------------------------------------------------- check
def _random_rotations(rng, n):
    """n uniformly distributed rotation matrices (QR of Gaussian matrices, sign-fixed)."""
    Q, R = np.linalg.qr(rng.normal(size=(n, 3, 3)))
    Q = Q * np.sign(np.diagonal(R, axis1=1, axis2=2))[:, None, :]
    Q[np.linalg.det(Q) < 0, :, 0] *= -1.0
    return Q


def strain_samples(n: int, seed: int = 2) -> dict[str, np.ndarray]:
    """Families of Green-Lagrange strains (n, 3, 3), generic and degenerate, around 1e-4..1e-2."""
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.uniform(-4.0, -2.0, size=n)

    def rotated(d):
        Q = _random_rotations(rng, n)
        return np.einsum("nij,nj,nkj->nik", Q, d * scale[:, None], Q)

    sign = rng.choice([-1.0, 1.0], size=n)
    a, b = rng.normal(size=n), rng.normal(size=n)
    families = {
        "generic": rotated(rng.normal(size=(n, 3))),
        "uniaxial stress": rotated(np.stack([sign, -NU * sign, -NU * sign], axis=1)),
        "uniaxial strain": rotated(np.stack([sign, 0 * sign, 0 * sign], axis=1)),
        "two equal": rotated(np.stack([a, a, b], axis=1)),
        "nearly equal (1e-9)": rotated(np.stack([a, a * (1 + 1e-9), b], axis=1)),
        "nearly equal (1e-14)": rotated(np.stack([a, a * (1 + 1e-14), b], axis=1)),
        "three equal": rotated(np.stack([a, a, a], axis=1)),
        "pure shear": rotated(np.stack([sign, -sign, 0 * sign], axis=1)),
        "axis-aligned diagonal": np.einsum("ni,ij->nij", rng.normal(size=(n, 3)) * scale[:, None], np.eye(3)),
    }
    zero = np.zeros((n, 3, 3))
    zero[n // 2 :] = 1e-17 * rng.normal(size=(n - n // 2, 3, 3))  # half exact zero, half round-off
    families["zero"] = 0.5 * (zero + zero.transpose(0, 2, 1))
    return families


def stretch_of(E: np.ndarray) -> np.ndarray:
    """F = U = sqrt(I + 2E) for symmetric E (n, 3, 3), by eigen-decomposition."""
    w, Q = np.linalg.eigh(np.eye(3) + 2.0 * E)
    return np.ascontiguousarray(np.einsum("nij,nj,nkj->nik", Q, np.sqrt(w), Q))


def compare(E: np.ndarray, params: np.ndarray) -> tuple[float, float, float]:
    """Largest differences, closed form vs Jacobi, over three history-carrying calls at E, 1.5 E
    and 0.5 E: stress (|dP| / max |P_ij| per point), damage (absolute) and damage (relative,
    where D > 1e-3: just past the threshold the law's own condition number kappa D'/D is
    unbounded, and a relative difference there measures that, not the eigenvalues)."""
    n = len(E)
    out = []
    for kernel in (M.mazars_stress, mazars_stress_jacobi):
        state = np.zeros((n, M.N_STATE))
        P = np.zeros((n, 3, 3))
        psi = np.zeros(n)
        Ps, Ds = [], []
        for f in (1.0, 1.5, 0.5):
            kernel(stretch_of(f * E), params, state, 2.0e-6, P, psi)
            Ps.append(P.copy())
            Ds.append(state[:, M.DAMAGE].copy())
        out.append((np.array(Ps), np.array(Ds)))
    (P1, D1), (P0, D0) = out
    norm = np.abs(P0).max(axis=(2, 3))
    dP = np.abs(P1 - P0).max(axis=(2, 3))
    rel_P = np.max(np.where(norm > 0, dP / np.where(norm > 0, norm, 1.0), dP))
    dD = np.abs(D1 - D0)
    big = D0 > 1e-3  # near the threshold D = 1 - exp(-B (kappa - kappa0)) magnifies round-off
    rel_D = np.max(dD[big] / D0[big], initial=0.0)
    return float(rel_P), float(dD.max()), float(rel_D)


def check(n: int) -> None:
    print(f"closed form vs Jacobi, {n} strains per family, 3 calls (E, 1.5 E, 0.5 E; dt 2 us)")
    print(f"{'family':24s} {'equivalent strain':>17s} {'max |dP|/|P|':>13s} {'max |dD|':>10s} "
          f"{'max |dD|/D, D > 1e-3':>21s}")
    worst = [0.0, 0.0, 0.0]
    for fam, E in strain_samples(n).items():
        for label, params in (("dynamic", PARAMS), ("mazars", PARAMS_MAZARS_STRAIN)):
            r = compare(E, params)
            worst = [max(w, x) for w, x in zip(worst, r)]
            print(f"{fam:24s} {label:>17s} {r[0]:13.2e} {r[1]:10.2e} {r[2]:21.2e}")
    print(f"{'all':24s} {'':>17s} {worst[0]:13.2e} {worst[1]:10.2e} {worst[2]:21.2e}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--points", type=int, default=100_000)
    p.add_argument("--calls", type=int, default=20)
    p.add_argument("--runs", type=int, default=9)
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    p.add_argument("--kernels", nargs="+", default=list(KERNELS))
    p.add_argument("--check", action="store_true", help="compare closed form and Jacobi instead")
    p.add_argument("--samples", type=int, default=200_000)
    args = p.parse_args()
    if args.check:
        check(args.samples)
        return
    with open("/proc/loadavg") as fh:
        load = fh.read().split()[:3]
    print(f"{args.points} points, {args.calls} calls x {args.runs} runs; load average {' '.join(load)}")
    print(f"{'kernel':14s} {'threads':>7s} {'median us/point':>16s} {'min':>8s} {'max':>8s} {'cpu us/point':>13s}")
    for name in args.kernels:
        for th in args.threads:
            if th > numba.config.NUMBA_NUM_THREADS:
                continue
            med, lo, hi, cpu = bench(name, args.points, args.calls, args.runs, th)
            print(f"{name:14s} {th:7d} {med:16.4f} {lo:8.4f} {hi:8.4f} {cpu:13.4f}")
    with open("/proc/loadavg") as fh:
        print(f"load average after: {' '.join(fh.read().split()[:3])}")


if __name__ == "__main__":
    main()
