"""The Mazars calibration and the delay law of the impact concrete, and the J2 metals (sections 4
and 5), shown through ``arlequin point``.

One material point of the paper's concrete (METHOD.md sections 7-8; the calibration of
tests/unit/test_mazars.py for the dynamic equivalent strain: E 30 GPa, nu 0.22,
kappa0 7.05608e-4, At 1, Bt 1e4, Ac 1.2, Bc 201.42, delay a 1, tau_c 8 us) driven in uniaxial
stress (E11 prescribed, S22 = S33 = 0):

1. tension and compression at 1e-2 /s, peaks against f_t = 19.3 MPa and f_c = 115 MPa
   (``materials_slow.png``);
2. the same at 1e2, 1e3, 1e4 /s, where the delay (dD/dt <= 1/tau_c) raises the apparent strength
   (``materials_rates.png``);
3. a strain reached at once and held: D(t) against the closed form of METHOD.md section 8,
   D = D_nc - (1/a) ln(1 + (exp(a D_nc) - 1) exp(-a t / tau_c)) (``materials_delay.png``).

And the J2 metals (arlequin/materials/j2.py), in uniaxial stress at a constant log strain rate:

4. the Taylor bar's copper (E 117 GPa, nu 0.35, sigma_y 400 MPa, linear hardening 100 MPa)
   loaded to a log strain of 0.3, unloaded and yielded in reverse to 0.1, against the closed form
   of 1D linear isotropic hardening in log strain (``materials_j2_linear.png``);
5. Johnson & Cook's 4340 steel (A 792 MPa, B 510 MPa, n 0.26, C 0.014, m 1.03, 293 / 1793 K)
   at 1e-2, 1e1, 1e3 and 1e5 /s, isothermal, against (A + B eps_p^n)(1 + C ln max(rate, 1)), and
   adiabatic (c 477 J/kg/K, chi 0.9) at 1e3 /s against the same law integrated with the heating
   ODE dT/d eps_p = chi sigma / (rho c) (``materials_j2_jc.png``).

Every run goes through the command's machinery (:func:`arlequin.app.point.point`: the deck file,
the path CSV, the default step, the output CSV), files in ``results/materials/``. Writes
benchmarks/materials.md and the three PNGs.

    python benchmarks/materials.py            # about 1 min on 2 cores
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from arlequin.app import point as PT  # noqa: E402
from arlequin.materials import mazars as M  # noqa: E402

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent / "results" / "materials"
YOUNG, NU, FT, FC = 30.0e9, 0.22, 19.3e6, 115.0e6
KAPPA0, BT, BC, TAU_C, A = 7.05608e-4, 1.0e4, 201.42, 8.0e-6, 1.0
E0_T = KAPPA0 / (1.0 + 2.0 * NU**2)  # uniaxial-stress strain at the threshold, tension
E0_C = KAPPA0 / (2.0 * math.sqrt(2.0) * NU)  # and compression (dynamic equivalent strain)
SLOW = 1.0e-2
RATES = (1.0e2, 1.0e3, 1.0e4)
HELD = (0.3, 0.6, 0.9)

METALS = """\
# The J2 metals of benchmarks/materials.py: the Taylor bar's copper (issue 22: Wilkins & Guinan's
# set-up, linear hardening) and Johnson & Cook's 4340 steel (A B n C m of Johnson & Cook 1983),
# isothermal and adiabatic.
materials:
  copper: {model: j2, density: 8930, young: 117 GPa, poisson: 0.35, yield_stress: 400 MPa,
           hardening: {linear: 100 MPa}}
  steel: {model: j2, density: 7830, young: 200 GPa, poisson: 0.29,
          hardening: {johnson_cook: {A: 792 MPa, B: 510 MPa, n: 0.26, C: 0.014, m: 1.03,
                                     rate_ref: 1 /s, room: 293 K, melt: 1793 K}}}
  steel_adiabatic: {model: j2, density: 7830, young: 200 GPa, poisson: 0.29,
                    hardening: {johnson_cook: {A: 792 MPa, B: 510 MPa, n: 0.26, C: 0.014, m: 1.03,
                                               rate_ref: 1 /s, room: 293 K, melt: 1793 K}},
                    specific_heat: 477 J/kg/K, heat_fraction: 0.9}
parts:
  cube: {kind: sph, material: copper, region: {box: {min: [0, 0, 0], max: [1 mm, 1 mm, 1 mm]}},
         spacing: 0.5 mm}
time: {end: 1 us}
"""
CU_E, CU_Y, CU_H = 117e9, 400e6, 100e6
JC_E, JC_A, JC_B, JC_N, JC_C, JC_M = 200e9, 792e6, 510e6, 0.26, 0.014, 1.03
JC_ROOM, JC_MELT, JC_RHO, JC_CP, JC_CHI = 293.0, 1793.0, 7830.0, 477.0, 0.9
JC_RATES = (1e-2, 1e1, 1e3, 1e5)

DECK = """\
# The impact concrete (METHOD.md 7-8, tests/unit/test_mazars.py: dynamic_scaled_kappa0); only
# materials.concrete is used by arlequin point, the part makes the deck complete.
materials:
  concrete: {model: mazars, density: 2300, young: 30 GPa, poisson: 0.22, kappa0: 7.05608e-4,
             At: 1.0, Bt: 1.0e4, Ac: 1.2, Bc: 201.42, delay: {a: 1.0, tau_c: 8 us}}
parts:
  cube: {kind: sph, material: concrete, region: {box: {min: [0, 0, 0], max: [1 mm, 1 mm, 1 mm]}},
         spacing: 0.5 mm}
time: {end: 1 us}
"""


def run(name: str, rows) -> tuple[PT.PointResult, float, Path]:
    """Write the uniaxial-stress path ``rows`` [(t, E11)] as results/materials/<name>.csv, run
    ``arlequin point`` on it; (result, wall seconds, path file)."""
    path = RESULTS / f"{name}.csv"
    path.write_text("time,E11,S22,S33\n" + "".join(f"{t!r},{e!r},0,0\n" for t, e in rows))
    t0 = time.perf_counter()
    res, _ = PT.point(RESULTS / "concrete.yaml", "concrete", path, RESULTS / f"{name}_out.csv")
    return res, time.perf_counter() - t0, path


def slow_rows(sign: float, e_end: float) -> list[tuple[float, float]]:
    """An elastic jump to 0.95 of the threshold in 1 us (nothing depends on the rate below it),
    then 1e-2 /s to e_end."""
    e1 = 0.95 * (E0_T if sign > 0 else E0_C)
    return [(0.0, 0.0), (1e-6, sign * e1), (1e-6 + (e_end - e1) / SLOW, sign * e_end)]


def ramp_past_peak(name: str, sign: float, rate: float, e_end: float):
    """A constant-rate ramp from 0, lengthened (x 2) until the stress has fallen below half its
    peak (or |E11| = 0.4)."""
    while True:
        res, wall, path = run(name, [(0.0, 0.0), (e_end / rate, sign * e_end)])
        s = np.abs(res.stress[:, 0])
        if s[-1] < 0.5 * s.max() or e_end >= 0.4:
            return res, wall, path
        e_end = min(2.0 * e_end, 0.4)


def peak(res: PT.PointResult) -> tuple[float, float, int]:
    """|S11| peak (Pa), |E11| there, row."""
    i = int(np.argmax(np.abs(res.stress[:, 0])))
    return abs(res.stress[i, 0]), abs(res.strain[i, 0]), i


def closed_form(t, d_nc, a=A, tau=TAU_C):
    """Held strain from D = 0 at t = 0 (METHOD.md section 8)."""
    return d_nc - np.log1p((math.exp(a * d_nc) - 1.0) * np.exp(-a * t / tau)) / a


def log_strain_rows(eps_nodes, rate: float, per_segment: int) -> list[tuple[float, float]]:
    """(t, E11) rows along the piecewise-linear log strain path through ``eps_nodes`` at |d eps/dt|
    = ``rate``, ``per_segment`` rows per segment (E11 = (exp(2 eps) - 1) / 2 between them)."""
    rows, t = [(0.0, 0.0)], 0.0
    for a, b in zip(eps_nodes[:-1], eps_nodes[1:]):
        for k in range(1, per_segment + 1):
            e = a + (b - a) * k / per_segment
            rows.append((t + abs(b - a) / rate * k / per_segment, 0.5 * math.expm1(2.0 * e)))
        t += abs(b - a) / rate
    return rows


def run_metal(name: str, material: str, rows, dt: float) -> tuple[PT.PointResult, float]:
    """``arlequin point`` on material ``material`` of the metals deck along uniaxial-stress rows."""
    path = RESULTS / f"{name}.csv"
    path.write_text("time,E11,S22,S33\n" + "".join(f"{t!r},{e!r},0,0\n" for t, e in rows))
    t0 = time.perf_counter()
    res, _ = PT.point(RESULTS / "metals.yaml", material, path, RESULTS / f"{name}_out.csv", dt=dt)
    return res, time.perf_counter() - t0


def linear_hardening_1d(eps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """tau and eps_p of 1D rate-independent linear isotropic hardening in log strain along the
    samples ``eps`` (exact for any path monotone between samples: the return is exact)."""
    ep, alpha = 0.0, 0.0
    tau, eq = np.zeros_like(eps), np.zeros_like(eps)
    for i, e in enumerate(eps):
        trial = CU_E * (e - ep)
        over = abs(trial) - (CU_Y + CU_H * alpha)
        if over > 0.0:
            d = over / (CU_E + CU_H)
            ep += math.copysign(d, trial)
            alpha += d
        tau[i] = CU_E * (e - ep)
        eq[i] = alpha
    return tau, eq


def jc_flow(ep, rate, heating=0.0):
    """Johnson-Cook flow stress (Pa) at plastic strain ``ep``, rate ``rate`` (1/s), T - room."""
    t = np.clip(heating / (JC_MELT - JC_ROOM), 0.0, 1.0)
    return (JC_A + JC_B * ep**JC_N) * (1.0 + JC_C * np.log(np.maximum(rate, 1.0))) * (1.0 - t**JC_M)


def jc_adiabatic(ep_end: float, rate: float, n: int = 200_000) -> tuple[np.ndarray, np.ndarray]:
    """(eps_p, sigma) of the adiabatic JC law at a constant plastic rate: RK4 on
    dT/d eps_p = chi sigma(eps_p, T) / (rho c), from eps_p = 0 (T = room)."""
    h = ep_end / n
    ep = np.linspace(0.0, ep_end, n + 1)
    heat = np.zeros(n + 1)
    k = JC_CHI / (JC_RHO * JC_CP)

    def f(e, T):
        return k * jc_flow(e, rate, T)

    for i in range(n):
        e, T = ep[i], heat[i]
        k1 = f(e, T)
        k2 = f(e + h / 2, T + h / 2 * k1)
        k3 = f(e + h / 2, T + h / 2 * k2)
        k4 = f(e + h, T + h * k3)
        heat[i + 1] = T + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ep, jc_flow(ep, rate, heat)


def j2_sections(md: list[str]) -> None:
    """Sections 4 and 5 (module docstring) appended to ``md``, with their figures."""
    from arlequin.materials import j2 as J2

    # 4. linear hardening, load / unload / reverse -----------------------------------------------
    nodes = (0.0, 0.3, 0.1)
    rate = 1.0e3
    res, wall = run_metal("j2_copper_cycle", "copper", log_strain_rows(nodes, rate, 100), dt=1e-6)
    lam2 = 1.0 + 2.0 * res.strain[:, 0]
    eps = 0.5 * np.log(lam2)
    tau = res.stress[:, 0] * lam2  # Kirchhoff tau11 = lambda^2 S11 (F = diag)
    exact, ep_exact = linear_hardening_1d(eps)
    err = np.abs(tau - exact)
    ep = res.state[:, J2.PLASTIC]
    md += ["## 4. J2, linear hardening: uniaxial stress against the closed form (`materials_j2_linear.png`)", "",
           "Copper of the Taylor bar (deck `results/materials/metals.yaml`, material `copper`), "
           "uniaxial stress (E11 prescribed, S22 = S33 = 0), the log strain ε = ln λ at 1e3 /s "
           "from 0 to 0.3 and back to 0.1 (yield in reverse near 0.29). Closed form: 1D linear "
           "isotropic hardening in log strain, τ = E (ε − ε_p), |τ| ≤ σ_y + H ᾱ (ᾱ the "
           "accumulated plastic strain); in uniaxial stress the J2 return of the Hencky law at "
           "large strain is exactly this 1D law (coaxial, isochoric flow), at any step. "
           "τ11 = λ² S11 is the Kirchhoff stress.", "",
           r"| path | steps | dt (s) | max \|τ − closed form\| (Pa) | / σ_y | max \|ᾱ − closed form\| | ᾱ at the end | wall (s) |",
           "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    md.append(f"| 0 → 0.3 → 0.1 | {len(res.time) - 1} | {res.dt:.3g} | {err.max():.3g} | "
              f"{err.max() / CU_Y:.2e} | {np.abs(ep - ep_exact).max():.2e} | {ep[-1]:.5f} | {wall:.1f} |")
    md += ["", "tests/unit/test_j2.py asserts the loading branch to 1e-9 σ_y (the point driver's "
           "Newton tolerance on the lateral stresses is 1e-12 of the stiffness).", ""]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.plot(eps, tau / 1e6, lw=2.5, alpha=0.5, label="arlequin point (j2, linear)")
    ax.plot(eps, exact / 1e6, "k--", lw=0.8, label="closed form (1D, log strain)")
    ax.set_xlabel("log strain ε11")
    ax.set_ylabel("Kirchhoff τ11 (MPa)")
    ax.set_title("copper, σ_y 400 MPa, H 100 MPa: load, unload, reverse")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "materials_j2_linear.png", dpi=120)
    plt.close(fig)

    # 5. Johnson-Cook at constant rates ----------------------------------------------------------
    md += ["## 5. Johnson–Cook flow stress at constant strain rate (`materials_j2_jc.png`)", "",
           "4340 steel (materials `steel`, `steel_adiabatic`), uniaxial stress at a constant log "
           "strain rate to ε = 0.6, 400 steps. Past the elastic transient the plastic rate is "
           "the imposed one to within (dσ/dε_p)/E; the column 'own rate' compares τ with JC at "
           "the step's own plastic rate Δε_p/Δt read from the output (backward Euler: the "
           "kernel's equation), 'nominal' with JC at the imposed rate, for ε_p > 0.05. The "
           "adiabatic row compares with the JC law integrated with the heating ODE (RK4, "
           "2e5 steps); the kernel heats after each step (explicit), an error of first order in "
           "the step.", "",
           "| rate (1/s) | heating | max rel. error, own rate | max rel. error, nominal | ε_p at the end | T at the end (K) | wall (s) |",
           "|---|---|---|---|---|---|---|"]  # fmt: skip
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for rate, adiabatic in [(r, False) for r in JC_RATES] + [(1e3, True)]:
        material = "steel_adiabatic" if adiabatic else "steel"
        span = 0.6 / rate
        res, wall = run_metal(f"j2_jc_{rate:g}{'_adiabatic' if adiabatic else ''}", material,
                              log_strain_rows((0.0, 0.6), rate, 400), dt=span / 400)
        lam2 = 1.0 + 2.0 * res.strain[:, 0]
        tau = res.stress[:, 0] * lam2
        ep = res.state[:, J2.PLASTIC]
        heat = res.state[:, J2.HEATING]
        dep = np.diff(ep)
        rows = np.flatnonzero(dep > 0.0) + 1
        late = rows[ep[rows] > 0.05]
        own_rate = dep[late - 1] / np.diff(res.time)[late - 1]
        own = jc_flow(ep[late], own_rate, heat[late - 1])
        e_own = np.abs(tau[late] / own - 1.0).max()
        if adiabatic:
            ode_ep, ode_sig = jc_adiabatic(float(ep[-1]), rate)
            nominal = np.interp(ep[late], ode_ep, ode_sig)
        else:
            nominal = jc_flow(ep[late], rate)
        e_nom = np.abs(tau[late] / nominal - 1.0).max()
        md.append(f"| {rate:.0e} | {'adiabatic' if adiabatic else 'isothermal'} | {e_own:.2e} | "
                  f"{e_nom:.2e} | {ep[-1]:.4f} | {JC_ROOM + heat[-1]:.1f} | {wall:.1f} |")
        ax.plot(ep, tau / 1e6, lw=2.5, alpha=0.5,
                label=f"{rate:g} /s" + (" adiabatic" if adiabatic else ""))
        ref_ep = np.linspace(0.0, ep[-1], 200)
        ref = np.interp(ref_ep, *jc_adiabatic(float(ep[-1]), rate, 20_000)) if adiabatic else jc_flow(ref_ep, rate)
        ax.plot(ref_ep, ref / 1e6, "k--", lw=0.7)
    ax.plot([], [], "k--", lw=0.7, label="Johnson–Cook (closed form / heating ODE)")
    ax.set_xlabel("equivalent plastic strain ε_p")
    ax.set_ylabel("Kirchhoff τ11 (MPa)")
    ax.set_title("4340 steel, Johnson–Cook, uniaxial stress")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "materials_j2_jc.png", dpi=120)
    plt.close(fig)
    md += ["", "The isothermal rows at and above the reference rate match the closed form at the "
           "step's own rate to round-off (the return solves the JC equation); at 1e-2 /s the rate "
           "term is 1 (rate* is clipped at 1). tests/unit/test_j2.py asserts the own-rate match "
           "to 1e-9 and the nominal one to 1e-3 at 1e3 /s.", "",
           "![j2 linear](materials_j2_linear.png)", "", "![j2 jc](materials_j2_jc.png)", ""]


def main() -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "metals.yaml").write_text(METALS)
    (RESULTS / "concrete.yaml").write_text(DECK)
    load = Path("/proc/loadavg").read_text().split()[0]
    md = ["# The Mazars concrete and the J2 metals at one material point (`arlequin point`)", "",
          "    python benchmarks/materials.py", "",
          "\n\n".join(__doc__.split("\n\n")[1:3]).strip(), "",
          "Deck (`results/materials/concrete.yaml`):", "", "```yaml", DECK.strip(), "```", "",
          "Each row below is one `arlequin point` run at its default step (`dt` = the step, found "
          "by halving until halving it changes D by < 1e-4 everywhere; `ΔD(dt/2)` is that "
          "change), e.g.", "",
          "    arlequin point results/materials/concrete.yaml --material concrete \\",
          "        --path results/materials/slow_tension.csv -o results/materials/slow_tension_out.csv", "",
          f"Wall times: the default-step search included (about 3 x the steps shown), the first "
          f"run's with numba compilation or cache loading; 2-core machine shared with other jobs, "
          f"load average {load} at the start.", ""]  # fmt: skip

    # 1. slow rate -----------------------------------------------------------------------------
    slow = {"tension": run("slow_tension", slow_rows(+1, 1.3 * E0_T)),
            "compression": run("slow_compression", slow_rows(-1, 1.2e-2))}  # fmt: skip
    md += ["## 1. Calibration: uniaxial stress at 1e-2 /s (`materials_slow.png`)", "",
           "| branch | peak (MPa) | target | rel. error | strain at peak | rate-independent strain at peak | steps | dt (s) | ΔD(dt/2) | wall (s) |",
           "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    theory = {"tension": (FT, E0_T, "threshold κ0 / (1 + 2ν²)"),
              "compression": (FC, 1.0 / (2 * math.sqrt(2) * NU * BC), "1 / (2√2 ν B_c)")}  # fmt: skip
    for branch, (res, wall, _) in slow.items():
        p, e, _ = peak(res)
        f, e_star, how = theory[branch]
        md.append(f"| {branch} | {p / 1e6:.4f} | {f / 1e6:.1f} | {p / f - 1:+.1e} | {e:.5e} | "
                  f"{e_star:.5e} ({how}) | {len(res.time) - 1} | {res.dt:.3g} | "
                  f"{res.halving_change:.1e} | {wall:.1f} |")  # fmt: skip
    md += ["", "At 1e-2 /s the delay lags the static damage by about rate × τ_c = 8e-8 in strain "
           "(1e-4 of the tensile threshold strain), so the peaks are the rate-independent "
           "calibration's (tests/unit/test_mazars.py: 19.300 / 115.000 MPa within 2e-6). The "
           "tension peak is the threshold itself (a kink: brittle softening, B_t κ0 = 7); the "
           "compression peak is smooth, on the hardening branch.", ""]  # fmt: skip

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, (branch, (res, _, _)) in zip(axes, slow.items()):
        f = theory[branch][0]
        ax.plot(np.abs(res.strain[:, 0]) * 1e3, np.abs(res.stress[:, 0]) / 1e6, lw=1.5, label="|S11|")
        ax.axhline(f / 1e6, color="0.5", ls="--", lw=0.8, label=f"f = {f / 1e6:g} MPa")
        ax2 = ax.twinx()
        ax2.plot(np.abs(res.strain[:, 0]) * 1e3, res.state[:, M.DAMAGE], color="C3", lw=1, label="D")
        ax2.set_ylim(0, 1)
        ax2.set_ylabel("damage D")
        ax.set_xlabel("|E11| (1e-3)")
        ax.set_ylabel("|S11| (MPa)")
        ax.set_title(f"uniaxial {branch}, 1e-2 /s")
        lines = ax.get_legend_handles_labels()
        lines2 = ax2.get_legend_handles_labels()
        ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="center right", fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "materials_slow.png", dpi=120)
    plt.close(fig)

    # 2. rates ---------------------------------------------------------------------------------
    md += ["## 2. Rate: the delay raises the apparent strength (`materials_rates.png`)", "",
           "Constant-rate ramps from zero, run until the stress has fallen below half its peak. "
           "DIF = apparent strength / static strength.", "",
           "| branch | rate (1/s) | peak (MPa) | DIF | strain at peak | D at peak | steps | dt (s) | ΔD(dt/2) | wall (s) |",
           "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    curves = {}
    for branch, sign, e_end, f in (("tension", +1, 2.0e-3, FT), ("compression", -1, 1.5e-2, FC)):
        res0 = slow[branch][0]
        p0, e0, i0 = peak(res0)
        md.append(f"| {branch} | 1e-2 | {p0 / 1e6:.2f} | {p0 / f:.3f} | {e0:.3e} | "
                  f"{res0.state[i0, M.DAMAGE]:.3f} | {len(res0.time) - 1} | {res0.dt:.3g} | "
                  f"{res0.halving_change:.1e} | {slow[branch][1]:.1f} |")  # fmt: skip
        curves[branch] = [(SLOW, res0)]
        for rate in RATES:
            res, wall, _ = ramp_past_peak(f"{branch}_{rate:g}", sign, rate, e_end * (1 + rate * 4 * TAU_C / e_end))
            p, e, i = peak(res)
            md.append(f"| {branch} | {rate:g} | {p / 1e6:.2f} | {p / f:.3f} | {e:.3e} | "
                      f"{res.state[i, M.DAMAGE]:.3f} | {len(res.time) - 1} | {res.dt:.3g} | "
                      f"{res.halving_change:.1e} | {wall:.1f} |")  # fmt: skip
            curves[branch].append((rate, res))
    md += ["", "dD/dt never exceeds 1/τ_c (1.25e5 /s), and the damage lags the static damage by "
           "about τ_c / a in time: at 1e2 /s the strain grows by 8e-4 in τ_c, more than the "
           "tensile threshold strain (6.4e-4), so the stress overshoots; at 1e4 /s the peak comes "
           "about 1.2 τ_c after the threshold, at 10 % strain, with D near 0.6 on both branches "
           "(the same time scale: the apparent strength grows about linearly with the rate, "
           "E × rate × τ_c / 2). These are the law's own values with the paper's a and τ_c; the "
           "delay has no other rate dependence, so compare them with measured dynamic increase "
           "factors before trusting the fast end.", ""]  # fmt: skip

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, branch in zip(axes, ("tension", "compression")):
        for rate, res in curves[branch]:
            ax.plot(np.abs(res.strain[:, 0]) * 1e3, np.abs(res.stress[:, 0]) / 1e6, lw=1.2,
                    label=f"{rate:g} /s")  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(left=1e-1)
        ax.set_ylim(bottom=1.0)
        ax.set_xlabel("|E11| (1e-3)")
        ax.set_ylabel("|S11| (MPa)")
        ax.set_title(f"uniaxial {branch}: strain rate")
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "materials_rates.png", dpi=120)
    plt.close(fig)

    # 3. held strain -----------------------------------------------------------------------------
    md += ["## 3. Delay law: held strain against the closed form (`materials_delay.png`)", "",
           "Tension E11 reached in 1e-6 τ_c from zero, then held 6 τ_c; D_nc is constant "
           "(D_t(κ), α_t = 1). Closed form D = D_nc − (1/a) ln(1 + (e^{a D_nc} − 1) e^{−a t/τ_c}) "
           "(METHOD.md §8). The kernel's update is one explicit Euler step per call, so the "
           "error is first order in dt; the default step keeps it near 1e-4.", "",
           "| D_nc | E11 | max \\|D − closed form\\| | at t / τ_c | D(6 τ_c) | closed form | steps | dt (s) | dt / τ_c | ΔD(dt/2) | wall (s) |",
           "|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    held = []
    for d_nc in HELD:
        kappa = KAPPA0 - math.log1p(-d_nc) / BT
        e = kappa / (1.0 + 2.0 * NU**2)
        res, wall, _ = run(f"held_{d_nc:g}", [(0.0, 0.0), (1e-6 * TAU_C, e), (6.0 * TAU_C, e)])
        exact = closed_form(res.time, d_nc)
        err = np.abs(res.state[:, M.DAMAGE] - exact)
        k = int(np.argmax(err))
        md.append(f"| {d_nc:g} | {e:.5e} | {err[k]:.2e} | {res.time[k] / TAU_C:.2f} | "
                  f"{res.state[-1, M.DAMAGE]:.6f} | {exact[-1]:.6f} | {len(res.time) - 1} | "
                  f"{res.dt:.3g} | {res.dt / TAU_C:.2e} | {res.halving_change:.1e} | {wall:.1f} |")  # fmt: skip
        held.append((d_nc, res, exact, err))
    md += ["", "tests/unit/test_point.py asserts the peaks (1e-3 relative), the closed form "
           "(2e-3 absolute on D at the default step) and the halving property.", ""]  # fmt: skip

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for d_nc, res, exact, err in held:
        t = res.time / TAU_C
        axes[0].plot(t, res.state[:, M.DAMAGE], lw=2, alpha=0.6, label=f"arlequin point, D_nc = {d_nc:g}")
        axes[0].plot(t, exact, "k--", lw=0.8)
        axes[1].semilogy(t[1:], np.maximum(err[1:], 1e-12), lw=1, label=f"D_nc = {d_nc:g}")
    axes[0].plot([], [], "k--", lw=0.8, label="closed form")
    axes[0].set_xlabel("t / τ_c")
    axes[0].set_ylabel("D")
    axes[0].set_title("held strain: damage delay (a = 1, τ_c = 8 µs)")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t / τ_c")
    axes[1].set_ylabel("|D − closed form|")
    axes[1].set_title("error at the default step")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "materials_delay.png", dpi=120)
    plt.close(fig)

    md += ["![slow](materials_slow.png)", "", "![rates](materials_rates.png)", "",
           "![delay](materials_delay.png)", ""]  # fmt: skip
    j2_sections(md)
    (HERE / "materials.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
