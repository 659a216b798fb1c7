"""From a validated deck to arrays: zones, couplings, constraints, loads and probes.

Nothing here runs per step. Every user error found while building (an empty selection, an
overlap outside a part, an MLS point with too few particles) is raised as a ``DeckError`` naming
the deck key, as the deck's own validation does.

Conventions (documented for users in docs/deck.md):
- An element belongs to an overlap when its centroid lies in the overlap region; a particle
  when its reference position does. Without an explicit ``overlap:``, the overlap is the
  intersection of the two parts: the elements whose centroid lies in the SPH part's region and
  the particles that lie in an element of the FE part.
- A point probe reads the first part, in deck order, that contains the point, unless the probe
  names its ``part:``: the FE interpolation in an FE part, the first-order MLS interpolation of
  particle values in an SPH part, the body's motion in a rigid part (translation only, so any
  point of the body; with ``part:`` naming a rigid part the point may lie anywhere).
- A force load is spread uniformly over the selected nodes and particles, each share scaled by
  the point's Arlequin weight (its weighted over unweighted mass).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from arlequin.deck import DeckError
from arlequin.deck.errors import NO_VALUE, Issue
from arlequin.fe.hex8 import shape_functions
from arlequin.fe.kernels import lumped_masses
from arlequin.fe.mesh import box_mesh, read_mesh
from arlequin.fe.zone import FEZone
from arlequin.materials import build_material
from arlequin.model import geometry
from arlequin.sph.particles import lattice_points
from arlequin.sph.zone import SPHZone

_COMPONENT = {"x": 0, "y": 1, "z": 2, "magnitude": -1}


# ----------------------------------------------------------------------------- state arrays
@dataclass
class ZoneState:
    """The degrees of freedom of one part (FE nodes or SPH particles) and their physics.

    Attributes
    ----------
    name, kind : str
        Part name and ``"fe"``, ``"sph"`` or ``"rigid"`` (one point: the body's nose tip,
        arlequin/contact/rigid.py).
    physics : FEZone | SPHZone | RigidBody
        Internal-force kernels and their arrays.
    X : (n, 3) float64, m
        Reference positions.
    mass : (n,) float64, kg
        Lumped mass, weighted by beta in overlaps.
    weight : (n,) float64
        Arlequin weight of each point (weighted mass over unweighted mass).
    u, v, a : (n, 3) float64
        Displacement (m) at t^n, velocity (m/s) at t^{n-1/2}, acceleration (m/s^2) at t^n.
    f_int, f_ext : (n, 3) float64, N
        Internal (resisting) and external forces at t^n.
    free : (n, 3) bool
        False on fixed, symmetry or prescribed components.
    minv : (n, 3) float64, 1/kg
        1/mass on free components, 0 elsewhere.
    subcycle : Subcycle | None
        The partition of a subcycled FE zone; its ``a`` is then the kick acceleration of the step
        (arlequin/stepping/subcycling.py).
    """

    name: str
    kind: str
    physics: object
    X: np.ndarray
    mass: np.ndarray
    weight: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    f_int: np.ndarray
    f_ext: np.ndarray
    free: np.ndarray
    minv: np.ndarray
    spacing: float
    node_sets: dict = field(default_factory=dict)
    subcycle: object = None

    @property
    def n(self) -> int:
        return self.X.shape[0]


@dataclass(frozen=True)
class Prescribed:
    """Prescribed velocity ``value * history(t)`` on component ``component`` of points ``index``."""

    zone: int
    index: np.ndarray
    component: int
    value: float
    history: object


@dataclass(frozen=True)
class NodalLoad:
    """External force ``share[k] * force * history(t)`` on point ``index[k]`` of a zone."""

    zone: int
    index: np.ndarray
    share: np.ndarray
    force: np.ndarray
    history: object


@dataclass(frozen=True)
class Gravity:
    """Body acceleration g (m/s^2) on every weighted mass."""

    g: np.ndarray


@dataclass(frozen=True)
class Probe:
    """A probe: ``reduce_k(w_k q[index_k, component])`` of a zone's quantity ``q``."""

    name: str
    zone: int
    index: np.ndarray
    weights: np.ndarray
    quantity: str
    component: int
    reduce: str  # "dot" (interpolation, mean, sum) | "max" | "min"


@dataclass
class CouplingState:
    name: str
    fe: int
    sph: int
    operator: object
    overlap_elements: np.ndarray
    overlap_particles: np.ndarray


@dataclass
class Model:
    zones: list
    couplings: list
    prescribed: list
    loads: list
    gravity: list
    probes: list
    dt_stable: float
    dt: float
    n_steps: int
    warnings: list
    #: fine steps per coarse step of the subcycled FE zones (1: no subcycling)
    substeps: int = 1
    #: penalty contacts rigid body <-> SPH zone (arlequin/contact/penalty.py)
    contacts: list = field(default_factory=list)

    def subcycling(self) -> dict:
        """The subcycling ratio and each subcycled zone's partition sizes (for summary.json)."""
        return {"substeps": self.substeps, "coarse_dt": self.substeps * self.dt,
                "zones": {z.name: z.subcycle.sizes() for z in self.zones if z.subcycle is not None}}

    def sizes(self) -> dict:
        out = {"nodes": 0, "elements": 0, "particles": 0, "neighbours": 0, "multipliers": 0}
        for z in self.zones:
            if z.kind == "fe":
                out["nodes"] += z.n
                out["elements"] += z.physics.n_elements
            elif z.kind == "rigid":
                out["rigid_bodies"] = out.get("rigid_bodies", 0) + 1
            else:
                out["particles"] += z.n
                out["neighbours"] += int(np.sum(z.physics.neighbour_counts()))
        for c in self.couplings:
            out["multipliers"] += int(c.operator.n_multipliers)
        return out


# ----------------------------------------------------------------------------- helpers
def _issue(deck, path: str, value, rule: str) -> Issue:
    return deck.issue(path, NO_VALUE if value is None else value, rule)


def _vec(values) -> np.ndarray:
    return np.asarray([float(v) for v in values], dtype=np.float64)


def region_from_spec(spec, base_dir=None):
    """A geometry region (with ``contains``) from a deck Region spec."""
    if getattr(spec, "box", None) is not None:
        return geometry.Box(_vec(spec.box.min), _vec(spec.box.max))
    if getattr(spec, "sphere", None) is not None:
        return geometry.Sphere(_vec(spec.sphere.centre), float(spec.sphere.radius))
    if getattr(spec, "cylinder", None) is not None:
        c = spec.cylinder
        return geometry.Cylinder(_vec(c.centre), _vec(c.axis), float(c.radius), float(c.length))
    if getattr(spec, "mesh", None) is not None:
        X, conn, _ = read_mesh(str(spec.mesh) if base_dir is None else str(base_dir / spec.mesh))
        return _MeshRegion(X, conn)
    raise AssertionError("region spec with no shape passed validation")


@dataclass(frozen=True)
class _MeshRegion:
    X: np.ndarray
    conn: np.ndarray

    def contains(self, p):
        e, _ = geometry.point_in_hexahedra(p, self.X, self.conn)
        return e >= 0

    def bounds(self):
        return self.X.min(axis=0), self.X.max(axis=0)


def _min_edge(X: np.ndarray, conn: np.ndarray) -> float:
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)]
    d = [np.linalg.norm(X[conn[:, i]] - X[conn[:, j]], axis=1) for i, j in edges]
    return float(np.min(d))


def selection_mask(spec, zone_X: np.ndarray, spacing: float, node_sets: dict) -> np.ndarray:
    """Boolean mask of the points of one zone picked by a deck Selection spec."""
    if getattr(spec, "plane", None) is not None:
        plane = spec.plane
        items = plane.items() if isinstance(plane, dict) else [
            (k, getattr(plane, k)) for k in ("x", "y", "z") if getattr(plane, k, None) is not None
        ]
        (axis, value), = list(items)
        tol = getattr(spec, "tolerance", None)
        tol = 0.5 * spacing if tol is None else float(tol)
        return geometry.Plane(geometry.axis_index(axis), float(value), tol).contains(zone_X)
    if getattr(spec, "set", None) is not None:
        ids = node_sets.get(spec.set)
        mask = np.zeros(zone_X.shape[0], dtype=bool)
        if ids is not None:
            mask[ids] = True
        return mask
    return region_from_spec(spec).contains(zone_X)


def _zones_for(item, zones, name_to_zone, rigid: bool = True):
    """The zones an item names in ``parts``, else every zone (rigid zones only if ``rigid``)."""
    names = getattr(item, "parts", None)
    if names:
        return [name_to_zone[n] for n in names]
    return [i for i, z in enumerate(zones) if rigid or z.kind != "rigid"]


# ----------------------------------------------------------------------------- build
def build_model(deck) -> Model:
    """Build every array the solver needs from a validated deck."""
    issues: list[Issue] = []
    warnings: list[str] = []
    materials = {name: build_material(spec) for name, spec in deck.materials.items() if spec.model != "rigid"}

    # 1. geometry of every part
    geom = {}
    for name, part in deck.parts.items():
        if part.kind == "fe":
            if part.mesh.box is not None:
                X, conn = box_mesh(_vec(part.mesh.box.min), _vec(part.mesh.box.max), [int(c) for c in part.mesh.box.cells])
                sets = {}
            else:
                X, conn, sets = read_mesh(str(deck.base_dir / part.mesh.file), float(part.mesh.scale))
            geom[name] = {"X": X, "conn": conn, "sets": sets, "spacing": _min_edge(X, conn)}
        elif part.kind == "sph":
            region = region_from_spec(part.region, deck.base_dir)
            lo, hi = region.bounds()
            try:
                P = lattice_points(lo, hi, float(part.spacing))
            except ValueError:  # the region is thinner than one spacing
                P = np.zeros((0, 3))
            P = P[region.contains(P)] if P.size else P
            if P.shape[0] == 0:
                issues.append(_issue(deck, f"parts.{name}.region", None, f"holds no particle at spacing {float(part.spacing):g} m"))
            geom[name] = {"X": P, "region": region, "spacing": float(part.spacing)}
    if issues:
        raise DeckError(issues)

    # 2. overlaps and weights
    elem_weight = {n: np.ones(g["conn"].shape[0]) for n, g in geom.items() if "conn" in g}
    part_weight = {n: np.ones(g["X"].shape[0]) for n, g in geom.items() if "region" in g}
    overlaps = []
    for ci, cpl in enumerate(deck.couplings):
        a, b = cpl.parts
        fe_name, sph_name = (a, b) if deck.parts[a].kind == "fe" else (b, a)
        g_fe, g_sph = geom[fe_name], geom[sph_name]
        centroids = g_fe["X"][g_fe["conn"]].mean(axis=1)
        if cpl.overlap is not None:
            region = region_from_spec(cpl.overlap, deck.base_dir)
            elems = np.nonzero(region.contains(centroids))[0]
            parts_in = np.nonzero(region.contains(g_sph["X"]))[0]
        else:
            elems = np.nonzero(g_sph["region"].contains(centroids))[0]
            owner, _ = geometry.point_in_hexahedra(g_sph["X"], g_fe["X"], g_fe["conn"])
            parts_in = np.nonzero(owner >= 0)[0]
        path = f"couplings.{ci}.overlap"
        if elems.size and parts_in.size:
            # every overlap element must hold particles: the overlap lies inside both parts
            owner, _ = geometry.point_in_hexahedra(g_sph["X"][parts_in], g_fe["X"], g_fe["conn"][elems])
            empty = np.setdiff1d(np.arange(elems.size), owner[owner >= 0])
            if empty.size:
                e = int(elems[empty[0]])
                issues.append(_issue(deck, path, NO_VALUE, (
                    f"element {e} of {fe_name} (centroid {np.array2string(centroids[e], precision=5)} m) "
                    f"holds no particle of {sph_name}, and {empty.size - 1} more: the overlap must lie "
                    f"inside both parts")))
        if elems.size == 0:
            issues.append(_issue(deck, path, None, f"contains no element of {fe_name} (by centroid)"))
        if parts_in.size == 0:
            issues.append(_issue(deck, path, None, f"contains no particle of {sph_name}"))
        w = cpl.weights
        elem_weight[fe_name][elems] = float(w[fe_name])
        part_weight[sph_name][parts_in] = float(w[sph_name])
        overlaps.append((f"{fe_name}+{sph_name}", fe_name, sph_name, elems, parts_in, cpl))
    if issues:
        raise DeckError(issues)

    # 3. zones
    zones: list[ZoneState] = []
    name_to_zone = {}
    for name, part in deck.parts.items():
        if part.kind == "rigid":
            zones.append(_rigid_zone(name, part, deck.materials[part.material]))
            name_to_zone[name] = len(zones) - 1
            continue
        if name not in geom:
            continue
        g = geom[name]
        mat = materials[part.material]
        if part.kind == "fe":
            phys = FEZone.build(g["X"], g["conn"], part.element, mat, elem_weight[name], float(part.hourglass))
            mass = phys.lumped_mass()
            full = lumped_masses(g["X"], g["conn"], np.full(g["conn"].shape[0], mat.density), g["X"].shape[0])
        else:
            n = g["X"].shape[0]
            vol = np.full(n, float(part.spacing) ** 3)
            h = float(part.smoothing) * float(part.spacing)
            visc = (float(part.viscosity.linear), float(part.viscosity.quadratic))
            try:
                phys = SPHZone.build(g["X"], vol, h, part.kernel, mat, part_weight[name], float(part.hourglass), visc)
            except ValueError as err:
                raise DeckError([_issue(deck, f"parts.{name}", None, str(err))]) from None
            mass = phys.mass
            full = mat.density * vol
        n = g["X"].shape[0]
        zones.append(
            ZoneState(
                name=name, kind=part.kind, physics=phys, X=g["X"], mass=mass, weight=mass / full,
                u=np.zeros((n, 3)), v=np.zeros((n, 3)), a=np.zeros((n, 3)),
                f_int=np.zeros((n, 3)), f_ext=np.zeros((n, 3)),
                free=np.ones((n, 3), dtype=bool), minv=np.zeros((n, 3)),
                spacing=g["spacing"], node_sets=g.get("sets", {}),
            )
        )
        name_to_zone[name] = len(zones) - 1

    # 4. constraints
    prescribed: list[Prescribed] = []
    for ci, con in enumerate(deck.constraints):
        path = f"constraints.{ci}"
        hits = 0
        for zi in _zones_for(con, zones, name_to_zone, rigid=False):
            z = zones[zi]
            if z.kind == "rigid" and getattr(con, "symmetry", None) is not None:
                hits += 1  # a named rigid part: _rigid_symmetry applies the plane to it
                continue
            idx = np.nonzero(selection_mask(con.where, z.X, z.spacing, z.node_sets))[0]
            hits += idx.size
            if getattr(con, "fix", None) is not None:
                comps = [0, 1, 2] if con.fix == "all" else [geometry.axis_index(c) for c in con.fix]
                for c in comps:
                    z.free[idx, c] = False
            elif getattr(con, "symmetry", None) is not None:
                z.free[idx, geometry.axis_index(con.symmetry)] = False
            else:
                for c, val in enumerate(con.velocity):
                    if val is not None:
                        z.free[idx, c] = False
                        prescribed.append(Prescribed(zi, idx, c, float(val), con.history))
        if hits == 0:
            issues.append(_issue(deck, f"{path}.where", None, "selects no node or particle"))
    _rigid_symmetry(deck, zones)
    for z in zones:
        z.minv[:] = np.where(z.free, 1.0 / z.mass[:, None], 0.0)

    # 5. initial velocities
    # (a rigid part's initial velocity is its own `velocity` key: an initial entry without
    # `parts` does not reach it)
    for init in deck.initial:
        for zi in _zones_for(init, zones, name_to_zone, rigid=False):
            z = zones[zi]
            x, y, zc = z.X[:, 0], z.X[:, 1], z.X[:, 2]
            for c, comp in enumerate(init.velocity):
                if hasattr(comp, "evaluate"):
                    z.v[:, c] = np.broadcast_to(comp.evaluate(x, y, zc, 0.0), (z.n,))
                else:
                    z.v[:, c] = float(comp)
    for z in zones:
        z.v[~z.free] = 0.0
    for p in prescribed:
        zones[p.zone].v[p.index, p.component] = p.value * p.history.value(0.0)

    # 6. couplings (operators assembled once, initial velocities projected onto the constraint)
    from arlequin.coupling.arlequin import Coupling
    from arlequin.coupling.mls import MLSError

    couplings = []
    for ci, (label, fe_name, sph_name, elems, parts_in, cpl) in enumerate(overlaps):
        zf, zs = zones[name_to_zone[fe_name]], zones[name_to_zone[sph_name]]
        sph_part = deck.parts[sph_name]
        try:
            op = Coupling.build(
                zf.X, geom[fe_name]["conn"], elems, zs.X,
                float(sph_part.smoothing) * float(sph_part.spacing), sph_part.kernel,
                zf.mass, zs.mass, ~zf.free, ~zs.free, cpl.gauss,
                operator=cpl.operator, length=None if cpl.length is None else float(cpl.length),
            )
        except MLSError as err:
            issues.append(_issue(deck, f"couplings.{ci}", None, str(err)))
            continue
        op.project_velocities(zf.v, zs.v)
        couplings.append(CouplingState(label, name_to_zone[fe_name], name_to_zone[sph_name], op, elems, parts_in))

    # 7. loads
    loads: list[NodalLoad] = []
    gravity: list[Gravity] = []
    for li, load in enumerate(deck.loads):
        if getattr(load, "gravity", None) is not None:
            gravity.append(Gravity(_vec(load.gravity)))
            continue
        picks = []
        for zi in _zones_for(load, zones, name_to_zone):
            z = zones[zi]
            idx = np.nonzero(selection_mask(load.where, z.X, z.spacing, z.node_sets))[0]
            if idx.size:
                picks.append((zi, idx))
        total = sum(idx.size for _, idx in picks)
        if total == 0:
            issues.append(_issue(deck, f"loads.{li}.where", None, "selects no node or particle"))
            continue
        for zi, idx in picks:
            share = zones[zi].weight[idx] / total
            loads.append(NodalLoad(zi, idx, share, _vec(load.force), load.history))

    # 8. probes
    probes: list[Probe] = []
    for pi, spec in enumerate(deck.output.probes):
        path = f"output.probes.{pi}"
        comp = _COMPONENT[spec.component]
        if getattr(spec, "point", None) is not None:
            probe = _point_probe(spec, comp, zones, geom, name_to_zone, deck)
            if probe is None:
                issues.append(_issue(deck, f"{path}.point", list(spec.point), "lies in no part"))
                continue
            probes.append(probe)
        else:
            found = False
            for zi in _zones_for(spec if getattr(spec, "part", None) is None else type("P", (), {"parts": [spec.part]})(), zones, name_to_zone):
                z = zones[zi]
                idx = np.nonzero(selection_mask(spec.where, z.X, z.spacing, z.node_sets))[0]
                if idx.size == 0:
                    continue
                found = True
                red = spec.reduce
                w = np.full(idx.size, 1.0 / idx.size if red == "mean" else 1.0)
                probes.append(Probe(spec.name, zi, idx, w, spec.quantity, comp, "dot" if red in ("mean", "sum") else red))
                break
            if not found:
                issues.append(_issue(deck, f"{path}.where", None, "selects no node or particle"))
    if issues:
        raise DeckError(issues)

    # 9. time step
    dts = []
    for z in zones:
        dts.append(z.physics.stable_dt() if z.kind == "fe" else z.physics.stable_dt(z.v))
    if not any(z.kind != "rigid" for z in zones):
        raise DeckError([_issue(deck, "parts", None, "needs at least one fe or sph part")])
    dt_stable = float(min(dts))
    contacts, dt_stable = _contacts(deck, zones, name_to_zone, dt_stable, warnings)
    dt = float(deck.time.dt) if deck.time.dt is not None else float(deck.time.safety) * dt_stable
    n_steps = int(np.ceil(float(deck.time.end) / dt - 1e-9))
    if deck.time.max_steps is not None:
        n_steps = min(n_steps, int(deck.time.max_steps))
    if dt > dt_stable:
        warnings.append(f"dt = {dt:.4g} s exceeds the stable estimate {dt_stable:.4g} s")
    substeps = 1
    if deck.time.subcycling:
        substeps, n_steps = _subcycle(deck, zones, couplings, prescribed, dts, dt, n_steps)
    return Model(zones, couplings, prescribed, loads, gravity, probes, dt_stable, dt, n_steps, warnings, substeps,
                 contacts)


def _rigid_zone(name, part, material_spec) -> ZoneState:
    """A rigid part as a zone of one point, its nose tip (arlequin/contact/rigid.py)."""
    from arlequin.contact.rigid import RigidBody

    body = RigidBody.from_spec(part, float(material_spec.density))
    X = body.tip0[None, :].copy()
    v = np.asarray([[float(c) for c in part.velocity]])
    return ZoneState(
        name=name, kind="rigid", physics=body, X=X, mass=np.array([body.full_mass]), weight=np.ones(1),
        u=np.zeros((1, 3)), v=v, a=np.zeros((1, 3)), f_int=np.zeros((1, 3)), f_ext=np.zeros((1, 3)),
        free=np.ones((1, 3), dtype=bool), minv=np.zeros((1, 3)),
        # selections (e.g. a symmetry plane) pick the tip within half of this
        spacing=1e-6 * body.shape.length,
    )


def _rigid_symmetry(deck, zones) -> None:
    """Symmetry planes through a rigid body's axis: the model holds its share of the body.

    A ``symmetry`` constraint whose ``where`` is a plane containing the body's tip and axis
    (whichever parts it names) holds the body's velocity normal to the plane and halves its mass:
    the deck's ``mass`` is the whole body's (DECK.md).
    """
    for z in zones:
        if z.kind != "rigid":
            continue
        body = z.physics
        for con in deck.constraints:
            plane = getattr(getattr(con, "where", None), "plane", None)
            if getattr(con, "symmetry", None) is None or plane is None:
                continue
            items = plane.items() if isinstance(plane, dict) else [
                (k, getattr(plane, k)) for k in ("x", "y", "z") if getattr(plane, k, None) is not None]
            (axis_name, value), = list(items)
            c = geometry.axis_index(con.symmetry)
            if geometry.axis_index(axis_name) != c:
                continue
            tol = 1e-9 * body.shape.length
            if abs(z.X[0, c] - float(value)) <= tol and abs(body.axis[c]) <= 1e-12 and z.free[0, c]:
                z.free[0, c] = False
                z.mass *= 0.5


def _contacts(deck, zones, name_to_zone, dt_stable: float, warnings: list):
    """The penalty contacts and the stable step they allow (arlequin/contact/penalty.py)."""
    from arlequin.contact.penalty import KAPPA_AUTO, RigidContact

    out = []
    for spec in deck.contacts:
        a, b = (name_to_zone[n] for n in spec.parts)
        body, target = (a, b) if zones[a].kind == "rigid" else (b, a)
        zt = zones[target]
        label = f"{zones[body].name}+{zt.name}"
        if spec.stiffness == "auto":
            out.append(RigidContact(label, body, target, 0.0, KAPPA_AUTO / dt_stable**2))
            continue
        k = float(spec.stiffness)
        m_min = float(np.min(zt.mass))
        if k > KAPPA_AUTO * m_min / dt_stable**2:
            lowered = 2.0 / np.sqrt(4.0 / dt_stable**2 + k / m_min)
            warnings.append(f"contact {label}: stiffness {k:.4g} N/m lowers the stable step from "
                            f"{dt_stable:.4g} s to {lowered:.4g} s")
            dt_stable = float(lowered)
        out.append(RigidContact(label, body, target, k, 0.0))
    return out, dt_stable


def _subcycle(deck, zones, couplings, prescribed, dts, dt, n_steps) -> tuple[int, int]:
    """Partition every coupled FE zone for one common ratio m (arlequin/stepping/subcycling.py).

    m = min over those zones of max(1, floor(safety dt_zone / dt)); the step count is rounded
    up to a multiple of m (down, to at least m, under time.max_steps) so the run ends at a
    coarse time. Returns (m, n_steps).
    """
    from arlequin.stepping.subcycling import Subcycle, substep_ratio

    coupled = sorted({c.fe for c in couplings})
    if not coupled:
        return 1, n_steps
    for zi in coupled:
        mat = zones[zi].physics.material
        if mat.n_state:
            raise DeckError([_issue(deck, "time.subcycling", True, (
                f"part {zones[zi].name} has a material with history variables ({mat.n_state}); "
                "subcycling evaluates the elements near the overlap twice per coarse step and needs a "
                "material without history"))])
    m = min(substep_ratio(float(deck.time.safety), dts[zi], dt) for zi in coupled)
    for zi in coupled:
        z = zones[zi]
        overlap = np.unique(np.concatenate([c.overlap_elements for c in couplings if c.fe == zi]))
        held = [p.index for p in prescribed if p.zone == zi]
        held = np.unique(np.concatenate(held)) if held else np.zeros(0, dtype=np.int64)
        z.subcycle = Subcycle.build(z, overlap, held, m)
    n_steps = -(-n_steps // m) * m
    if deck.time.max_steps is not None:
        n_steps = min(n_steps, max(m, int(deck.time.max_steps) // m * m))
    return m, n_steps


def _point_probe(spec, comp, zones, geom, name_to_zone, deck):
    from arlequin.coupling.mls import mls_shape_functions

    point = _vec(spec.point)[None, :]
    names = [spec.part] if getattr(spec, "part", None) else list(name_to_zone)
    for name in names:
        zi = name_to_zone[name]
        z = zones[zi]
        if z.kind == "rigid":
            # translation only: every point of the body moves as its tip; a probe reads the body
            # when it names the part or when its point lies in the body (reference position)
            if getattr(spec, "part", None) or z.physics.signed_distance(point)[0][0] <= 0.0:
                return Probe(spec.name, zi, np.zeros(1, dtype=np.int64), np.ones(1), spec.quantity, comp, "dot")
            continue
        g = geom[name]
        if z.kind == "fe":
            e, xi = geometry.point_in_hexahedra(point, g["X"], g["conn"])
            if e[0] < 0:
                continue
            return Probe(spec.name, zi, g["conn"][e[0]].astype(np.int64), shape_functions(xi)[0], spec.quantity, comp, "dot")
        if g["region"].contains(point)[0]:
            part = deck.parts[name]
            M = mls_shape_functions(point, z.X, float(part.smoothing) * float(part.spacing), part.kernel).tocsr()
            return Probe(spec.name, zi, M.indices.astype(np.int64), M.data.copy(), spec.quantity, comp, "dot")
    return None
