"""A single pulse crossing an FE-SPH overlap: reflected and transmitted amplitudes (issue 4).

The scene (ν = 0, so the slender 3D bar has the exact 1D answer):

* a bar of square section ``b x b`` along x, E = 30 GPa, rho = 2300 kg/m^3, c = sqrt(E/rho);
* the face x = 0 moves with the prescribed axial velocity of a raised cosine
  v(t) = v0 (1 - cos(2 pi t / T)) / 2 for t < T and 0 after (the face is then fixed): a single
  smooth pulse of length c T travelling right;
* **coupled** run: FE hexahedra of length ``element`` on [0, x_fe] (``section_cells`` across the
  section), SPH particles of spacing element / ratio on [x_fe - overlap, x_end], constant
  Arlequin weights on the overlap [x_fe - overlap, x_fe];
* **FE reference**: the same FE mesh continued through [0, x_end], no SPH;
* **SPH reference** (optional): SPH only on [0, x_end], driven on its first particle plane.

Both references run with the coupled run's time step (``time.dt``), so the FE mesh has the same
Courant number and therefore the same dispersion, and every run is sampled at the same times.

Probes (axial velocity): the section mean at ``x_fe_probe`` (FE, left of the overlap), at
``x_sph_probe`` (SPH, right of it) and at ``x_fe`` (the overlap's far face; read in the FE
reference), and the section-centre point at the first two. The FE section mean is the mean of
four point probes at (b/4, 3b/4)^2 (exact for the bilinear field of a 1 x 1 or 2 x 2 element
section); the SPH section mean is the mean velocity of the two particle planes at x -/+ s/2.
With one element across the section (the default) the centre and the mean agree; with 2 x 2
elements the centre node line also shows the FE hourglass modes the overlap excites.

Measures (:func:`pulse_amplitudes`, on the section-mean signals unless said otherwise):

* incident amplitude A: the peak at the FE probe in the coupled run;
* reflection R = max |v_coupled - v_FE-ref| at the FE probe for t <= t_window, over A. The
  reference has the same mesh up to the overlap, so the difference holds the overlap's
  reflection only: the mesh's own dispersion tail, which trails the incident pulse into the
  window, cancels (``tail`` reports its size: the largest |v_FE-ref| after the reflection could
  first arrive, 2.4-2.8 % of A at 1:2 and 1:4). t_window ends before the reflection,
  re-reflected by the fixed face, or the right end's echo reaches the probe
  (:meth:`PulseScene.check` refuses a layout where not);
* transmission T = peak at the SPH probe (t <= t_transmitted) over the FE reference's peak at
  the same point. This removes the peak loss from the dispersion of the 1 mm mesh, which the
  pulse crossed on [0, x_fe - overlap] in both runs (about 0.15 % of the peak per mm for this
  10-element pulse). ``T_entry`` divides by the FE reference's peak at x_fe instead. The two
  bracket the overlap's own transmission as long as the SPH zone disperses the pulse less than
  the FE mesh and does not amplify it (true at 1:2 and 1:4, where the SPH-only reference keeps
  a higher peak than the FE one; not at 1:1): T charges the FE
  reference with 3 mm of FE dispersion that the coupled pulse crossed in SPH, T_entry does not
  charge it at all. ``T_incident`` divides by A, ``T_sph_ref`` by the SPH-only reference's
  peak (which crossed the whole bar in the less dispersive SPH: not a measure of the overlap),
  and ``T_rms`` = sqrt(int v^2 dt / int v_ref^2 dt) at the SPH probe compares the energies.

This module writes decks as YAML text and runs them with :func:`arlequin.runner.run_deck`
(result folders in a temporary directory unless ``out_dir`` is given): a measurement harness,
not a physics module. Used by tests/regression/test_overlap_pulse.py and
benchmarks/overlap_pulse.py.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: bar material (SI): the Table 1 concrete with nu = 0
YOUNG = 30.0e9
DENSITY = 2300.0
WAVE_SPEED = math.sqrt(YOUNG / DENSITY)

#: the four section points (fractions of b) whose FE velocities average to the section mean
_QUARTERS = ((0.25, 0.25), (0.25, 0.75), (0.75, 0.25), (0.75, 0.75))


@dataclass(frozen=True)
class PulseScene:
    """Geometry, loading and discretisation of the pulse scene (lengths m, velocity m/s).

    ``ratio``: SPH particles per element length (spacing = element / ratio). ``weights``:
    (w_sph, w_fe) on the overlap. ``pulse_length``: c T. ``gauss``: coupling quadrature order
    (None: the model's automatic choice). FE: ``fe_element``, ``fe_hourglass`` (the deck
    defaults). SPH settings as decks/bar_mixed.yaml: h = spacing, hourglass 1.0, viscosity
    linear 0, quadratic 1.5. ``operator``, ``length``: the coupling form and its length (the
    deck's ``couplings[].operator`` and ``length``; None: the model's default). ``lateral``:
    ``free`` (the 3D bar) or ``fixed`` (y and z velocities held at zero everywhere: 1D
    kinematics, a diagnostic that removes lateral and hourglass motion).
    """

    ratio: int = 2
    weights: tuple[float, float] = (0.999, 0.001)
    element: float = 1.0e-3
    section: float = 2.0e-3
    section_cells: int = 1
    x_fe: float = 40.0e-3
    overlap: float = 2.0e-3
    x_end: float = 60.0e-3
    x_fe_probe: float = 30.0e-3
    x_sph_probe: float = 43.0e-3
    pulse_length: float = 10.0e-3
    v0: float = 1.0
    safety: float = 0.9
    fe_element: str = "hex8_reduced"
    fe_hourglass: float = 0.05
    sph_hourglass: float = 1.0
    sph_viscosity: tuple[float, float] = (0.0, 1.5)
    sph_smoothing: float = 1.0
    gauss: int | None = None
    lateral: str = "free"
    operator: str | None = None
    length: float | None = None

    @property
    def spacing(self) -> float:
        """SPH particle spacing (m)."""
        return self.element / self.ratio

    @property
    def duration(self) -> float:
        """Pulse duration T (s)."""
        return self.pulse_length / WAVE_SPEED

    @property
    def t_arrival(self) -> float:
        """Earliest time the overlap's reflection can reach the FE probe (s)."""
        return (2 * (self.x_fe - self.overlap) - self.x_fe_probe) / WAVE_SPEED

    @property
    def t_window(self) -> float:
        """End of the reflection window at the FE probe (s).

        Halfway between the reflection's passage, (2 x_fe - x_p + c T) / c, and the first later
        arrival: the reflection re-reflected at the fixed face, (2 (x_fe - overlap) + x_p) / c,
        or the right end's echo, (2 x_end - x_p) / c. The half gap leaves room for the slow
        short waves of the reflection and keeps out the fronts of the later arrivals.
        """
        c = WAVE_SPEED
        passed = (2 * self.x_fe - self.x_fe_probe + self.pulse_length) / c
        later = min(2 * (self.x_fe - self.overlap) + self.x_fe_probe, 2 * self.x_end - self.x_fe_probe) / c
        return 0.5 * (passed + later)

    @property
    def t_transmitted(self) -> float:
        """End of the transmission window at the SPH probe (s): halfway between the pulse's
        passage (x_s + c T) / c and the right end's echo (2 x_end - x_s) / c."""
        return 0.5 * ((self.x_sph_probe + self.pulse_length) + (2 * self.x_end - self.x_sph_probe)) / WAVE_SPEED

    @property
    def t_end(self) -> float:
        """Simulated time (s): the later of the two windows."""
        return max(self.t_window, self.t_transmitted)

    def check(self) -> None:
        """Refuse a layout in which another arrival could enter a window (ValueError).

        Each window keeps at least two element transits between its end and the earliest later
        arrival; the incident pulse must have passed the FE probe when the reflection arrives.
        """
        c = WAVE_SPEED
        margin = 2.0 * self.element / c
        if not (self.x_fe_probe + self.pulse_length) / c + margin < self.t_arrival:
            raise ValueError("the incident pulse still covers the FE probe when the reflection arrives")
        later = min(2 * (self.x_fe - self.overlap) + self.x_fe_probe, 2 * self.x_end - self.x_fe_probe) / c
        if not later - self.t_window > margin:
            raise ValueError("a later arrival reaches the FE probe too soon: lengthen the FE zone or the bar")
        if not (2 * self.x_end - self.x_sph_probe) / c - self.t_transmitted > margin:
            raise ValueError("the right end's echo reaches the SPH probe too soon: lengthen the bar")
        if not self.x_fe + 2 * self.spacing <= self.x_sph_probe < self.x_end:
            raise ValueError("the SPH probe must lie beyond the overlap, inside the bar")
        if not 0.0 < self.x_fe_probe < self.x_fe - self.overlap:
            raise ValueError("the FE probe must lie between the driven face and the overlap")
        for x, x0 in ((self.x_sph_probe, self.x_fe - self.overlap), (self.x_sph_probe, 0.0),
                      (self.x_fe_probe, 0.0), (self.x_fe, 0.0)):
            k = (x - x0) / self.spacing
            if abs(k - round(k)) > 1e-6:
                raise ValueError("the probes must lie a whole number of particle spacings from the SPH zones' ends")


# ----------------------------------------------------------------------------- decks
def _history(scene: PulseScene) -> str:
    T = scene.duration
    return f"where(t < {T!r}, 0.5*(1 - cos(2*pi*t/{T!r})), 0)"


def _fe_part(x1: float, scene: PulseScene) -> str:
    n = int(round(x1 / scene.element))
    m = scene.section_cells
    b = scene.section
    return ("  bar_fe:\n    kind: fe\n    material: concrete\n"
            f"    element: {scene.fe_element}\n    hourglass: {scene.fe_hourglass!r}\n"
            f"    mesh: {{box: {{min: [0, 0, 0], max: [{x1!r}, {b!r}, {b!r}], cells: [{n}, {m}, {m}]}}}}\n")


def _sph_part(x0: float, scene: PulseScene) -> str:
    b = scene.section
    q1, q2 = scene.sph_viscosity
    return ("  bar_sph:\n    kind: sph\n    material: concrete\n"
            f"    region: {{box: {{min: [{x0!r}, 0, 0], max: [{scene.x_end!r}, {b!r}, {b!r}]}}}}\n"
            f"    spacing: {scene.spacing!r}\n    smoothing: {scene.sph_smoothing!r}\n"
            f"    hourglass: {scene.sph_hourglass!r}\n"
            f"    viscosity: {{linear: {q1!r}, quadratic: {q2!r}}}\n")


def _probes(scene: PulseScene, zones: tuple[str, str, str], parts: tuple) -> str:
    """Probe list: ``<loc>_c`` (section centre) and ``<loc>_m*`` (averaged into the section mean).

    ``loc`` is ``inc`` (FE probe position), ``tra`` (SPH probe position) or ``ent`` (x_fe, the
    end of the overlap); ``zones`` gives the zone kind read there, ``parts`` the part names. In an FE zone the mean is that of four point probes at the quarter
    points (b/4, 3b/4)^2, exact for the bilinear field of a 1x1 or 2x2 element section; in an
    SPH zone it is the mean velocity of the two particle planes at x -/+ s/2 (the probe position
    lies midway between two planes, see :meth:`PulseScene.check`).
    """
    b, s = scene.section, scene.spacing
    out = "  probes:\n"
    for loc, x, zone, part in (("inc", scene.x_fe_probe, zones[0], parts[0]),
                               ("tra", scene.x_sph_probe, zones[1], parts[1]),
                               ("ent", scene.x_fe, zones[2], parts[2])):
        extra = f", part: {part}" if part else ""
        out += (f"    - {{name: {loc}_c, point: [{x!r}, {0.5 * b!r}, {0.5 * b!r}], "
                f"quantity: velocity, component: x{extra}}}\n")
        if zone == "fe":
            for i, (fy, fz) in enumerate(_QUARTERS):
                out += (f"    - {{name: {loc}_m{i}, point: [{x!r}, {fy * b!r}, {fz * b!r}], "
                        f"quantity: velocity, component: x{extra}}}\n")
        else:
            lo, hi = x - 0.75 * s, x + 0.75 * s
            out += (f"    - {{name: {loc}_m, where: {{box: {{min: [{lo!r}, 0, 0], max: [{hi!r}, {b!r}, {b!r}]}}}}, "
                    f"reduce: mean, quantity: velocity, component: x{extra}}}\n")
    if zones[0] == "fe":
        # lateral velocity on the FE probe's node plane (zero in the exact nu = 0 answer)
        for red in ("max", "min"):
            out += (f"    - {{name: lat_{red}, where: {{plane: {{x: {scene.x_fe_probe!r}}}}}, reduce: {red}, "
                    f"quantity: velocity, component: y{', part: ' + parts[0] if parts[0] else ''}}}\n")
    return out


def deck_text(scene: PulseScene, kind: str, dt: float | None = None) -> str:
    """The YAML deck of one run; ``kind`` is ``coupled``, ``fe`` or ``sph``; ``dt`` a fixed step (s)."""
    out = [f"title: pulse across the overlap ({kind}, ratio 1:{scene.ratio}, weights {list(scene.weights)})\n",
           f"materials:\n  concrete: {{model: elastic, density: {DENSITY!r}, young: {YOUNG!r}, poisson: 0.0}}\n",
           "parts:\n"]
    if kind == "coupled":
        x0, b = scene.x_fe - scene.overlap, scene.section
        ws, wf = scene.weights
        out += [_fe_part(scene.x_fe, scene), _sph_part(x0, scene),
                "couplings:\n  - parts: [bar_fe, bar_sph]\n"
                f"    overlap: {{box: {{min: [{x0!r}, 0, 0], max: [{scene.x_fe!r}, {b!r}, {b!r}]}}}}\n"
                f"    weights: {{bar_sph: {ws!r}, bar_fe: {wf!r}}}\n"
                + (f"    gauss: {scene.gauss}\n" if scene.gauss is not None else "")
                + (f"    operator: {scene.operator}\n" if scene.operator is not None else "")
                + (f"    length: {scene.length!r}\n" if scene.length is not None else "")]
        drive_x, drive, probes = 0.0, "bar_fe", _probes(scene, ("fe", "sph", "fe"), ("bar_fe", "bar_sph", "bar_fe"))
    elif kind == "fe":
        out.append(_fe_part(scene.x_end, scene))
        drive_x, drive, probes = 0.0, "bar_fe", _probes(scene, ("fe", "fe", "fe"), (None, None, None))
    elif kind == "sph":
        out.append(_sph_part(0.0, scene))
        drive_x, drive, probes = 0.5 * scene.spacing, "bar_sph", _probes(scene, ("sph", "sph", "sph"), (None, None, None))
    else:
        raise ValueError(f"kind must be coupled, fe or sph, got {kind!r}")
    out.append("constraints:\n"
               f"  - velocity: [{scene.v0!r}, null, null]\n    where: {{plane: {{x: {drive_x!r}}}}}\n"
               f"    parts: [{drive}]\n    history: \"{_history(scene)}\"\n")
    if scene.lateral == "fixed":
        out.append("  - fix: [y, z]\n    where: {box: {min: [-1.0, -1.0, -1.0], max: [1.0, 1.0, 1.0]}}\n")
    step = f", dt: {dt!r}" if dt is not None else ""
    out.append(f"time: {{end: {scene.t_end!r}, safety: {scene.safety!r}{step}}}\n")
    out.append("output:\n  fields: null\n  energy: {every: " + repr(scene.t_end) + "}\n" + probes)
    return "".join(out)


# ----------------------------------------------------------------------------- analysis
def pulse_amplitudes(times, incident, incident_ref, transmitted, transmitted_ref,
                     t_arrival: float, t_window: float, t_transmitted: float) -> dict:
    """Reflected and transmitted amplitudes from probe histories sampled at the same times.

    Parameters
    ----------
    times : (n,) float64
        Sample times (s), shared by both runs.
    incident, incident_ref : (n,) float64
        Axial velocity (m/s) at the FE probe in the coupled run and in the reference run.
    transmitted, transmitted_ref : (n,) float64
        Axial velocity (m/s) at the SPH probe in the coupled run and in the reference run.
    t_arrival, t_window, t_transmitted : float
        Earliest arrival of the reflection at the FE probe, end of the reflection window, end of
        the transmission window (s).

    Returns
    -------
    dict
        ``incident`` A = max incident (m/s); ``reflection`` max_{t <= t_window}
        |incident - incident_ref| / A and its ``reflection_time`` (s); ``tail`` max |incident_ref|
        over [t_arrival, t_window] / A (the dispersion tail the subtraction removed);
        ``transmission`` max transmitted / max transmitted_ref (t <= t_transmitted);
        ``T_incident`` max transmitted / A; ``T_rms`` sqrt(sum transmitted^2 / sum
        transmitted_ref^2) over t <= t_transmitted.
    """
    t = np.asarray(times, dtype=np.float64)
    inc, inc_ref = np.asarray(incident), np.asarray(incident_ref)
    tra, tra_ref = np.asarray(transmitted), np.asarray(transmitted_ref)
    w = t <= t_window
    a = float(np.max(inc[w]))
    diff = np.abs(inc[w] - inc_ref[w])
    k = int(np.argmax(diff))
    late = w & (t >= t_arrival)
    wt = t <= t_transmitted
    peak = float(np.max(tra[wt]))
    return {
        "incident": a,
        "reflection": float(diff[k]) / a,
        "reflection_time": float(t[w][k]),
        "tail": float(np.max(np.abs(inc_ref[late]))) / a if np.any(late) else math.nan,
        "transmission": peak / float(np.max(tra_ref[wt])),
        "T_incident": peak / a,
        "T_rms": math.sqrt(float(np.sum(tra[wt] ** 2)) / float(np.sum(tra_ref[wt] ** 2))),
    }


@dataclass
class PulseResult:
    """What :func:`measure` found for one scene (amplitude ratios dimensionless).

    ``mean`` and ``centre``: :func:`pulse_amplitudes` of the section-mean and of the
    section-centre signals against the FE reference; ``T_entry``: section-mean transmitted peak
    over the FE reference's peak at x_fe (where the coupled pulse leaves the overlap);
    ``T_sph_ref``: section-mean transmitted peak over the SPH reference's (NaN without it);
    ``lateral``: the largest |v_y| on the FE probe's node plane (t <= t_window) over the incident
    peak (0 in the exact answer and in the FE reference); ``dt`` (s); ``wall`` (s) per run;
    ``signals``: times and the (n, 2) [FE probe, SPH probe] section-mean histories per run.
    """

    scene: PulseScene
    mean: dict
    centre: dict
    T_entry: float
    T_sph_ref: float
    lateral: float
    dt: float
    wall: dict
    energy_error: float
    signals: dict = field(default_factory=dict, repr=False)

    @property
    def reflection(self) -> float:
        return self.mean["reflection"]

    @property
    def transmission(self) -> float:
        return self.mean["transmission"]


def _run(text: str, out: Path):
    from arlequin.app.runner import run_deck
    from arlequin.deck import load_deck_text

    t0 = time.perf_counter()
    deck = load_deck_text(text, out)
    s = run_deck(deck, out, quiet=True)
    if not s["finished"]:
        raise RuntimeError(f"pulse run did not finish: {s['error']}")
    times, values = s["_history"]
    names = [p.name for p in deck.output.probes]
    return s, np.asarray(times), _split(names, np.asarray(values)), time.perf_counter() - t0


def _split(names: list[str], values: np.ndarray) -> np.ndarray:
    """Probe columns -> (n, 6): [inc mean, tra mean, inc centre, tra centre, ent mean, lateral]
    (m/s); lateral = max |v_y| on the FE probe's node plane, NaN where not probed."""
    cols = []
    for pattern in ("inc_m", "tra_m", "inc_c", "tra_c", "ent_m"):
        idx = [j for j, n in enumerate(names) if n.startswith(pattern)]
        cols.append(values[:, idx].mean(axis=1))
    if "lat_max" in names:
        cols.append(np.maximum(values[:, names.index("lat_max")], -values[:, names.index("lat_min")]))
    else:
        cols.append(np.full(values.shape[0], np.nan))
    return np.stack(cols, axis=1)


def _reference_key(scene: PulseScene, kind: str, dt: float):
    # a reference run depends neither on the weights nor on the gauss order (nor, for FE, on SPH)
    keep = dataclasses.replace(scene, weights=(0.999, 0.001), gauss=None, operator=None, length=None)
    if kind == "fe":
        keep = dataclasses.replace(keep, ratio=1, sph_hourglass=0.0, sph_viscosity=(0.0, 0.0), sph_smoothing=1.0)
    return (kind, dt, keep)


def measure(scene: PulseScene, out_dir: str | Path | None = None, sph_reference: bool = False,
            cache: dict | None = None) -> PulseResult:
    """Run the coupled scene and its reference runs (same fixed step); measure R and T.

    ``cache`` (a dict kept by the caller) reuses reference runs between scenes that share the
    time step and the geometry (the two weights of one ratio). Raises ValueError for a bad
    layout, RuntimeError for a run that did not finish.
    """
    scene.check()
    cache = {} if cache is None else cache
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(out_dir) if out_dir is not None else Path(tmp)
        tag = f"r{scene.ratio}_w{scene.weights[0]:g}"
        s, t, vc, w_c = _run(deck_text(scene, "coupled"), root / f"{tag}_coupled")
        dt = float(s["dt"])
        wall = {"coupled": w_c}
        refs = {}
        for kind in ("fe", "sph") if sph_reference else ("fe",):
            key = _reference_key(scene, kind, dt)
            if key not in cache:
                _, tr, vr, w_r = _run(deck_text(scene, kind, dt), root / f"{tag}_{kind}")
                if tr.shape != t.shape or np.max(np.abs(tr - t)) > 1e-6 * dt:
                    raise RuntimeError(f"the {kind} reference was not sampled at the coupled run's times")
                cache[key] = (vr, w_r)
                wall[kind] = w_r
            refs[kind] = cache[key][0]
    c = vc
    f = refs["fe"]
    windows = (scene.t_arrival, scene.t_window, scene.t_transmitted)
    mean = pulse_amplitudes(t, c[:, 0], f[:, 0], c[:, 1], f[:, 1], *windows)
    centre = pulse_amplitudes(t, c[:, 2], f[:, 2], c[:, 3], f[:, 3], *windows)
    wt = t <= scene.t_transmitted
    lateral = float(np.max(c[t <= scene.t_window, 5])) / mean["incident"]
    t_entry = float(np.max(c[wt, 1])) / float(np.max(f[wt, 4]))
    t_sph = math.nan
    if "sph" in refs:
        t_sph = pulse_amplitudes(t, c[:, 0], refs["sph"][:, 0], c[:, 1], refs["sph"][:, 1], *windows)["transmission"]
    err = float(s["energy"]["max_total_energy_error_over_peak_kinetic"])
    signals = {"time": t, "coupled": c[:, :2], **{k: v[:, :2] for k, v in refs.items()}}
    return PulseResult(scene, mean, centre, t_entry, t_sph, lateral, dt, wall, err, signals)
