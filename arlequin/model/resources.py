"""Stage "resources" of the builder: the memory a run will need, from the deck alone.

Before anything is allocated, :func:`check` counts what the deck asks for, part by part, and
refuses a deck (``DeckError``, exit 2) whose estimate exceeds the memory this machine has
(:func:`available_memory`: ``MemAvailable`` of /proc/meminfo, or what the cgroup limit leaves
when that is lower). ``arlequin validate`` prints the estimate and ``summary.json`` records it.

Counts (no array is built; a mesh *file* is read for its counts, after a check of its size)
---------------------------------------------------------------------------------------------
* FE box mesh ``cells: [nx, ny, nz]``: ne = nx ny nz elements, (nx+1)(ny+1)(nz+1) nodes,
  nq = 1 (hex8_reduced) or 8 (hex8_full) material points per element.
* SPH box region: the cell-centred lattice of :func:`arlequin.sph.particles.lattice_shape`,
  n = nx ny nz particles (exact). Other regions: volume / s^3 (a mesh region: its bounding box).
* Neighbour pairs: the lattice offsets d != 0 with |d| s < R = support x h (the search radius
  of :func:`arlequin.sph.zone.check_particles`, shrunk by the same 1e-9), q of them; in a box
  lattice the pairs are exactly sum_d prod_a max(0, n_a - |d_a|), elsewhere n q (the interior
  count, an upper bound). q is about (4/3) pi (R / s)^3 - 1 (26 for h = s, cubic spline).
* Coupling: the overlap elements (centroid inside) and their nodes, the multipliers, by axis for
  a box overlap on a box mesh (else the volume fraction); L_SPH non-zeros m ((2 l_e + 2 R) / s)^3
  at most, capped by the particles within R of the overlap; Gauss points ne_o max(2, ceil(l_e/s))^3.
* Steps: end / dt with dt = ``time.dt`` or safety x min(l_e / c_d over FE parts,
  :data:`SPH_DT_FACTOR` h / c_d over SPH parts), capped by ``time.max_steps``; probe samples
  every step or every ``every``; field frames end / every + 2 (written to disk, one frame held).

Bytes per item (the arrays each zone holds, listed in its class docstring; the unit test
tests/unit/test_resources.py checks them against :func:`arlequin.app.features.memory_bytes` of
built models) plus the build's transients (the temporaries of the pair coefficients, the MLS
matrices and the dense conditioning check of the coupling) and :data:`RUNTIME_BYTES`, the code a
run loads beyond ``import arlequin`` (numba's compiled kernels, the HDF5 writer). The sum is
checked against the measured peak resident memory of the shipped decks (benchmarks/memory.py,
within a factor of 2).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from arlequin.deck import DeckError

# ----------------------------------------------------------------------------- bytes per item
#: per FE node: ZoneState (X, u, v, a, f_int, f_ext, minv (n, 3); mass, weight, gid; free
#: (n, 3) bool) and FEZone (node_ptr, lumped mass)
FE_NODE = 7 * 24 + 3 * 8 + 3 + 2 * 8
#: per FE element: conn (8 int32), weight, volume, char_length, hg_kappa, detF, node_slot (8),
#: hg_c and Q (4, 3), element forces fe (8, 3), centroid (3)
FE_ELEMENT = 32 + 5 * 8 + 64 + 2 * 96 + 192 + 24
#: per FE material point: grad (8, 3), wV, F and P (3, 3), psi (+ 8 per history variable)
FE_POINT = 192 + 8 + 2 * 72 + 8
#: per FE element, transient while building (edge lengths, element coordinates, Jacobians)
FE_ELEMENT_BUILD = 400
#: per SPH particle: ZoneState (u, v, a, f_int, f_ext, minv, weight, gid, free) and SPHZone
#: (X, volume, weight, mass, alpha_volume, ptr; L, F, H, P, Q, T (3, 3); gsum, f_viscous (3);
#: psi, e_hg) (+ 8 per history variable)
SPH_PARTICLE = 6 * 24 + 2 * 8 + 3 + 24 + 5 * 8 + 8 + 6 * 72 + 2 * 24 + 2 * 8
#: per SPH neighbour pair: idx (int32), rev, row (int64), active (uint8), r, dw, k_hg, k_hg_rev,
#: c_visc, grad and grad_rev (3)
SPH_PAIR = 4 + 2 * 8 + 1 + 5 * 8 + 2 * 24
#: per SPH pair, transient while building: the kernel values (the temporaries of the pair
#: coefficient expressions are freed one by one)
SPH_PAIR_BUILD = 8
#: per SPH particle, transient while building: the cell list and the moment matrices
SPH_PARTICLE_BUILD = 3 * 24 + 72 + 2 * 8
#: per coupling non-zero (L_FE, L_SPH): the CSR matrices and the kernels' int64 copies, both ways
COUPLING_NNZ = 48
#: per multiplier: residual, right-hand side, FE inverse masses, last multipliers (3 each)
COUPLING_MULTIPLIER = 4 * 24 + 8
#: per coupled particle: ids and inverse masses
COUPLING_PARTICLE = 8 + 24
#: per (Gauss point, particle) pair of the MLS, transient: the pair arrays of one chunk of
#: arlequin.coupling.mls (distances, kernel values, basis, moment matrices per pair, gradients)
MLS_PAIR_BUILD = 200
#: Gauss points per chunk of the MLS (arlequin.coupling.mls._CHUNK)
MLS_CHUNK = 20000
#: largest multiplier count whose B is checked densely (arlequin.coupling.factor._DENSE_CHECK_MAX)
DENSE_CHECK_MAX = 2000
#: per probe sample: a Python float for the time and one per probe (lists of the recorder), and
#: the arrays of the history at the end
SAMPLE = 8 + 32 + 56 + 8
SAMPLE_PROBE = 8 + 32 + 8
#: the code a run loads beyond ``import arlequin``: numba's compiled kernels (per kind of zone
#: and coupling), the solver, the HDF5 writer (measured: benchmarks/memory.py)
RUNTIME_BYTES = 24 * 2**20
RUNTIME_KIND_BYTES = {"fe": 4 * 2**20, "sph": 8 * 2**20, "rigid": 2 * 2**20, "coupling": 8 * 2**20}
#: stable-step factor dt = factor h / c_d of an SPH zone used for the step count (the lowest of
#: the factors tabulated in benchmarks/sph_defaults.md is 0.86: more steps, a larger history)
SPH_DT_FACTOR = 0.8
#: reading a mesh file takes about this many times its size
MESH_FILE_FACTOR = 8
#: relative shave of the neighbour radius (as arlequin.sph.zone._SUPPORT_SHRINK)
_SHRINK = 1e-9

#: the phrase of every refusal (the sweep tells a memory refusal from another deck error by it)
REFUSAL = "more memory than this machine has"


@dataclass(frozen=True)
class Row:
    """One line of the estimate: a part, a coupling, an output or the runtime.

    ``counts`` holds what was counted (nodes, elements, points, particles, pairs, multipliers,
    samples, ...), ``bytes`` the resident bytes at the run's peak, ``path`` the deck key a
    refusal names.
    """

    name: str
    kind: str
    counts: dict
    bytes: int
    path: str = ""


@dataclass(frozen=True)
class MemoryEstimate:
    """Per-part rows and their total (bytes); ``fields_disk`` (bytes) is what fields.h5 takes
    on disk (not memory); ``steps`` the estimated step count."""

    rows: tuple[Row, ...]
    total: int
    fields_disk: int = 0
    steps: int = 0
    notes: tuple[str, ...] = field(default_factory=tuple)

    def largest(self) -> Row:
        """The row that needs the most (a part, coupling or output, not the runtime)."""
        rows = [r for r in self.rows if r.kind != "runtime"] or list(self.rows)
        return max(rows, key=lambda r: r.bytes)

    def as_dict(self) -> dict:
        """For summary.json: ``total_bytes``, ``fields_disk_bytes``, ``steps`` and the rows."""
        return {"total_bytes": int(self.total), "fields_disk_bytes": int(self.fields_disk),
                "steps": int(self.steps),
                "rows": [{"name": r.name, "kind": r.kind, "counts": dict(r.counts), "bytes": int(r.bytes)}
                         for r in self.rows]}

    def describe(self) -> list[str]:
        """One line per row: name, bytes and counts."""
        out = []
        for r in self.rows:
            if r.kind == "runtime":
                continue
            counts = ", ".join(f"{_count(v)} {k}" for k, v in r.counts.items())
            out.append(f"{r.name}: {size(r.bytes)} ({counts})")
        return out


def size(n: float) -> str:
    """Bytes as ``12.3 MiB``."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024.0 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024.0
    return f"{n:.3g} EiB"  # pragma: no cover


def _count(v) -> str:
    return f"{int(v)}" if v < 1e7 else f"{float(v):.3g}"


# ----------------------------------------------------------------------------- available memory
def _read_int(path: Path) -> int | None:
    try:
        text = path.read_text().split()[0]
    except (OSError, IndexError):
        return None
    return int(text) if text.isdigit() else None


def _cgroup_room() -> tuple[int | None, str]:
    """Bytes the cgroup limit leaves (limit - usage + inactive page cache), or None without one."""
    root = Path("/sys/fs/cgroup")
    dirs = []
    try:
        for line in Path("/proc/self/cgroup").read_text().splitlines():
            hier, _, rel = line.partition(":")[2].partition(":")
            if hier == "":  # cgroup v2
                dirs.append(root / rel.lstrip("/"))
    except OSError:
        pass
    dirs.append(root)
    for d in dirs:
        limit = _read_int(d / "memory.max")
        if limit is None:
            continue
        used = _read_int(d / "memory.current") or 0
        cache = 0
        try:
            for line in (d / "memory.stat").read_text().splitlines():
                key, _, value = line.partition(" ")
                if key == "inactive_file":
                    cache = int(value)
        except (OSError, ValueError):
            pass
        return max(0, limit - used + cache), f"cgroup limit {d / 'memory.max'}"
    v1 = root / "memory" / "memory.limit_in_bytes"
    limit = _read_int(v1)
    if limit is not None and limit < 2**60:
        used = _read_int(root / "memory" / "memory.usage_in_bytes") or 0
        return max(0, limit - used), f"cgroup limit {v1}"
    return None, ""


def available_memory() -> tuple[int, str]:
    """(bytes, where from): ``MemAvailable`` of /proc/meminfo, or the room the cgroup limit
    leaves when that is lower; ``os.sysconf`` physical pages where /proc is missing."""
    avail, source = None, ""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail, source = int(line.split()[1]) * 1024, "MemAvailable in /proc/meminfo"
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
            source = "free physical pages"
        except (ValueError, OSError, AttributeError):
            avail, source = 2**62, "unknown"
    room, where = _cgroup_room()
    if room is not None and room < avail:
        return room, where
    return avail, source


# ----------------------------------------------------------------------------- counting
def _vec(values) -> np.ndarray:
    return np.asarray([float(v) for v in values], dtype=np.float64)


def lattice_offsets(radius_over_s: float) -> np.ndarray:
    """(q, 3) int64: the lattice offsets d != 0 with |d| < radius / s (the neighbour stencil)."""
    k = int(math.floor(radius_over_s)) + 1
    r = np.arange(-k, k + 1)
    d = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    n2 = (d * d).sum(axis=1)
    keep = (n2 > 0) & (np.sqrt(n2) < radius_over_s)
    return d[keep]


def lattice_pairs(shape, offsets: np.ndarray) -> int:
    """Ordered neighbour pairs of a box lattice of ``shape`` (nx, ny, nz) for ``offsets``."""
    n = np.asarray(shape, dtype=np.float64)
    return int(np.prod(np.maximum(0.0, n[None, :] - np.abs(offsets)), axis=1).sum())


def _material(deck, name):
    from arlequin.materials import build_material

    return build_material(deck.materials[name])


def _bounds(spec):
    """(lo, hi, volume) of a deck RegionSpec (a mesh region: its bounding box), or None."""
    kind = spec.kind
    if kind == "box":
        lo, hi = _vec(spec.box.min), _vec(spec.box.max)
        return lo, hi, float(np.prod(hi - lo))
    from arlequin.model import selections

    reg = selections.region(spec) if kind != "mesh" else None
    if kind == "sphere":
        r = float(spec.sphere.radius)
        lo, hi = reg.bounds()
        return lo, hi, 4.0 / 3.0 * math.pi * r**3
    if kind == "cylinder":
        lo, hi = reg.bounds()
        return lo, hi, math.pi * float(spec.cylinder.radius) ** 2 * float(spec.cylinder.length)
    return None


@dataclass
class _FECount:
    nodes: int
    elements: int
    points: int
    state: int
    lo: np.ndarray
    hi: np.ndarray
    cells: np.ndarray | None  # (3,) of a box mesh
    edge: float  # smallest element edge (m)
    longest: float  # longest element edge (m)


@dataclass
class _SPHCount:
    particles: int
    pairs: int
    q: int
    state: int
    lo: np.ndarray
    hi: np.ndarray
    shape: tuple | None  # lattice cells of a box region
    spacing: float
    h: float
    radius: float


def _fe_count(deck, name, part, available: int, notes: list) -> _FECount:
    nq = 8 if part.element == "hex8_full" else 1
    mat = _material(deck, part.material)
    box = part.mesh.box
    if box is not None:
        c = np.asarray([int(v) for v in box.cells], dtype=np.int64)
        lo, hi = _vec(box.min), _vec(box.max)
        ne = int(np.prod(c.astype(object)))
        nn = int(np.prod((c + 1).astype(object)))
        h = (hi - lo) / c
        return _FECount(nn, ne, ne * nq, mat.n_state, lo, hi, c, float(h.min()), float(h.max()))
    path = Path(deck.base_dir) / part.mesh.file
    try:
        nbytes = path.stat().st_size
    except OSError:
        nbytes = 0
    if MESH_FILE_FACTOR * nbytes > available:
        raise DeckError([deck.issue(f"parts.{name}.mesh.file", part.mesh.file, (
            f"part {name}: reading this {size(nbytes)} mesh file needs about "
            f"{size(MESH_FILE_FACTOR * nbytes)}, {REFUSAL} ({size(available)} available)"))])
    from arlequin.fe.mesh import MeshError, read_mesh

    try:
        X, conn, _ = read_mesh(str(path), float(part.mesh.scale))
    except (MeshError, OSError, ValueError) as err:
        raise DeckError([deck.issue(f"parts.{name}.mesh.file", part.mesh.file, str(err))]) from None
    notes.append(f"part {name}: counts read from {part.mesh.file}")
    xe = X[conn[:, [0, 1, 3, 4]]]
    edges = np.linalg.norm(xe[:, 1:] - xe[:, :1], axis=2)
    return _FECount(X.shape[0], conn.shape[0], conn.shape[0] * nq, mat.n_state, X.min(axis=0), X.max(axis=0),
                    None, float(edges.min()), float(edges.max()))


def _sph_count(deck, name, part, available: int, notes: list) -> _SPHCount:
    from arlequin.sph.kernels import KERNELS
    from arlequin.sph.particles import lattice_shape

    s = float(part.spacing)
    h = float(part.smoothing) * s
    radius = KERNELS[part.kernel][2] * h * (1.0 - _SHRINK)
    offsets = lattice_offsets(radius / s)
    q = int(offsets.shape[0])
    mat = _material(deck, part.material)
    spec = part.region
    if spec.kind == "box":
        lo, hi = _vec(spec.box.min), _vec(spec.box.max)
        try:
            shape = lattice_shape(lo, hi, s)
        except (ValueError, OverflowError):
            shape = (0, 0, 0)
        n = int(np.prod(np.asarray(shape, dtype=object)))
        pairs = lattice_pairs(shape, offsets) if n else 0
        return _SPHCount(n, pairs, q, mat.n_state, lo, hi, shape, s, h, radius)
    b = _bounds(spec)
    if b is None:  # a mesh region: its bounding box
        from arlequin.model import selections

        lo, hi = selections.region(spec, deck.base_dir).bounds()
        vol = float(np.prod(hi - lo))
        notes.append(f"part {name}: the region's bounding box stands for its volume")
    else:
        lo, hi, vol = b
    n = int(vol / s**3)
    return _SPHCount(n, n * q, q, mat.n_state, lo, hi, None, s, h, radius)


def _centres_in(start: float, step: float, n: int, lo: float, hi: float, tol: float) -> int:
    """How many of the n centres start + (i + 1/2) step lie in [lo - tol, hi + tol] (no array)."""
    if n <= 0 or not step > 0:
        return 0
    i0 = max(0, math.ceil((lo - tol - start) / step - 0.5))
    i1 = min(n - 1, math.floor((hi + tol - start) / step - 0.5))
    return max(0, i1 - i0 + 1)


def _axis_count(lo_part, hi_part, cells, lo, hi) -> tuple[int, int]:
    """(elements with their centre in [lo, hi], nodes of those elements) along one axis of a box
    mesh of ``cells`` cells on [lo_part, hi_part]."""
    tol = 1e-9 * (hi_part - lo_part)
    ne = _centres_in(lo_part, (hi_part - lo_part) / cells, cells, lo, hi, tol)
    return ne, ne + 1 if ne else 0


def _lattice_in(c: _SPHCount, lo, hi) -> int:
    """Particles of an SPH part inside the box [lo, hi] (lattice of a box region: by axis)."""
    if c.shape is not None:
        n = 1
        for a in range(3):
            side = c.hi[a] - c.lo[a]
            off = 0.5 * (side - c.shape[a] * c.spacing)
            n *= _centres_in(c.lo[a] + off, c.spacing, c.shape[a], lo[a], hi[a], 1e-9 * side)
        return n
    inter = np.clip(np.minimum(hi, c.hi) - np.maximum(lo, c.lo), 0.0, None)
    return int(np.prod(inter) / c.spacing**3)


def _row_support(lo_o: float, hi_o: float, n_e: int, lo_s: float, hi_s: float, radius: float) -> tuple[float, int]:
    """Along one axis of a box overlap of ``n_e`` elements on [lo_o, hi_o]: the summed length
    (m) over the multiplier nodes of the particles' interval a row of L_SPH reaches (the node's
    element patch dilated by the MLS radius, within the SPH part [lo_s, hi_s]), and the summed
    node count of the patches (the rows of L_FE)."""
    if n_e <= 0:
        return 0.0, 0
    if n_e > 10**6:  # no per-node sum: interior patches only
        return (n_e + 1) * min(2.0 * (hi_o - lo_o) / n_e + 2.0 * radius, hi_s - lo_s), 3 * (n_e + 1) - 2
    le = (hi_o - lo_o) / n_e
    total = 0.0
    for i in range(n_e + 1):
        x = lo_o + i * le
        a, b = max(x - le, lo_o) - radius, min(x + le, hi_o) + radius
        total += max(0.0, min(b, hi_s) - max(a, lo_s))
    return total, 3 * (n_e + 1) - 2


def _coupling_row(deck, ci, cpl, fe_c: dict, sph_c: dict) -> Row:
    a, b = cpl.parts
    fe, sph = (a, b) if deck.parts[a].kind == "fe" else (b, a)
    f, s = fe_c[fe], sph_c[sph]
    if cpl.overlap is not None and cpl.overlap.kind == "box":
        lo, hi = _vec(cpl.overlap.box.min), _vec(cpl.overlap.box.max)
    elif cpl.overlap is not None and _bounds(cpl.overlap) is not None:
        lo, hi, _ = _bounds(cpl.overlap)
    else:  # the intersection of the two parts (a mesh overlap: its bounding box, same)
        lo, hi = np.maximum(f.lo, s.lo), np.minimum(f.hi, s.hi)
    hi = np.maximum(hi, lo)
    p_near = _lattice_in(s, lo - s.radius, hi + s.radius)
    if f.cells is not None:
        counts = [_axis_count(f.lo[k], f.hi[k], int(f.cells[k]), lo[k], hi[k]) for k in range(3)]
        ne = int(np.prod([c[0] for c in counts]))
        m = int(np.prod([c[1] for c in counts])) if ne else 0
        # the overlap elements span [e_lo, e_hi] along each axis; rows of L are products by axis
        nnz_sph, nnz_fe = 1.0, 1
        for k in range(3):
            step = (f.hi[k] - f.lo[k]) / int(f.cells[k])
            i0 = math.ceil((lo[k] - f.lo[k]) / step - 0.5 - 1e-9)
            e_lo = f.lo[k] + max(0, i0) * step
            length, nodes = _row_support(e_lo, e_lo + counts[k][0] * step, counts[k][0], s.lo[k], s.hi[k], s.radius)
            nnz_sph *= length / s.spacing
            nnz_fe *= nodes
        nnz_sph = int(min(nnz_sph, m * p_near))
    else:
        frac = float(np.prod(hi - lo) / max(np.prod(f.hi - f.lo), 1e-300))
        ne, m = int(frac * f.elements), int(frac * f.nodes)
        nnz_sph = int(m * min(((2.0 * f.longest + 2.0 * s.radius) / s.spacing) ** 3, p_near))
        nnz_fe = 27 * m
    order = max(2, math.ceil(f.longest / s.spacing * (1.0 - 1e-9))) if cpl.gauss is None else int(cpl.gauss)
    gauss = ne * order**3
    per_point = 4.0 / 3.0 * math.pi * (s.radius / s.spacing) ** 3  # particles in an MLS support
    mls = MLS_PAIR_BUILD * min(gauss, MLS_CHUNK) * per_point + (4 if cpl.operator == "h1" else 1) * 16 * gauss * per_point
    dense = 3 * 8 * m * m if m <= DENSE_CHECK_MAX else 0
    lu = 3 * 16 * m * min(m, 729)
    persistent = COUPLING_NNZ * (nnz_sph + nnz_fe) + COUPLING_MULTIPLIER * m + COUPLING_PARTICLE * p_near + lu
    return Row(f"coupling {fe}+{sph}", "coupling",
               {"multipliers": m, "elements": ne, "particles": p_near, "nonzeros": int(nnz_sph + nnz_fe),
                "gauss points": gauss}, int(persistent + max(mls, dense)), f"couplings.{ci}")


def _wave_speed(mat) -> float:
    try:
        return float(mat.dilatational_wave_speed)
    except (AttributeError, ValueError, ZeroDivisionError):
        return 0.0


def _steps(deck, fe_c: dict, sph_c: dict) -> int:
    """The step count: end / dt (see the module docstring), capped by time.max_steps."""
    if deck.time.dt is not None:
        dt = float(deck.time.dt)
    else:
        dts = []
        for name, c in fe_c.items():
            cd = _wave_speed(_material(deck, deck.parts[name].material))
            dts.append(c.edge / cd if cd > 0 else math.inf)
        for name, c in sph_c.items():
            cd = _wave_speed(_material(deck, deck.parts[name].material))
            dts.append(SPH_DT_FACTOR * c.h / cd if cd > 0 else math.inf)
        dt = float(deck.time.safety) * min(dts, default=math.inf)
    steps = float(deck.time.end) / dt if dt > 0 else math.inf
    if deck.time.max_steps is not None:
        steps = min(steps, int(deck.time.max_steps))
    return int(min(steps, 2**62))


def _output_rows(deck, fe_c: dict, sph_c: dict, steps: int) -> tuple[list[Row], int]:
    rows = []
    probes = deck.output.probes
    end = float(deck.time.end)
    if probes:
        every = min((float(p.every) for p in probes if p.every is not None), default=0.0)
        if any(p.every is None for p in probes):
            every = 0.0
        samples = steps + 1 if not every else min(steps + 1, int(end / every) + 2)
        k = len(probes)
        rows.append(Row("probe history", "output", {"samples": samples, "probes": k},
                        samples * (SAMPLE + SAMPLE_PROBE * k), "output.probes"))
    disk = 0
    spec = deck.output.fields
    if spec is not None:
        frames = int(min(end / float(spec.every), 2**62)) + 2
        values = 0
        for c in fe_c.values():
            values += _frame_values(spec.variables, c.nodes, c.elements)
        for c in sph_c.values():
            values += _frame_values(spec.variables, c.particles, c.particles)
        disk = 8 * frames * values
        # one frame is gathered (and copied by the writer) at a time
        rows.append(Row("field frame", "output", {"frames": frames, "values": values}, 2 * 8 * values,
                        "output.fields"))
    return rows, disk


def _frame_values(variables, points, cells) -> int:
    per = {"displacement": 3 * points, "velocity": 3 * points, "acceleration": 3 * points,
           "stress": 9 * cells, "damage": cells}  # tensors: nine components (results/fields.py)
    return sum(per.get(v, 0) for v in variables)


def estimate(deck, available: int | None = None) -> MemoryEstimate:
    """The memory a run of ``deck`` needs, per part (see the module docstring), in bytes.

    ``available`` (bytes) is only used to refuse reading a mesh file that would not fit.
    """
    if available is None:
        available = available_memory()[0]
    rows: list[Row] = []
    notes: list[str] = []
    fe_c, sph_c = {}, {}
    kinds = set()
    for name, part in deck.parts.items():
        kinds.add(part.kind)
        if part.kind == "fe":
            c = fe_c[name] = _fe_count(deck, name, part, available, notes)
            path = f"parts.{name}.mesh." + ("box.cells" if part.mesh.box is not None else "file")
            b = (FE_NODE * c.nodes + (FE_ELEMENT + FE_ELEMENT_BUILD) * c.elements
                 + (FE_POINT + 8 * c.state) * c.points)
            rows.append(Row(name, "fe", {"nodes": c.nodes, "elements": c.elements, "points": c.points}, b, path))
        elif part.kind == "sph":
            c = sph_c[name] = _sph_count(deck, name, part, available, notes)
            b = ((SPH_PARTICLE + SPH_PARTICLE_BUILD + 8 * c.state) * c.particles
                 + (SPH_PAIR + SPH_PAIR_BUILD) * c.pairs)
            rows.append(Row(name, "sph", {"particles": c.particles, "pairs": c.pairs}, b, f"parts.{name}.spacing"))
        else:
            rows.append(Row(name, part.kind, {"points": 1}, 0, f"parts.{name}"))
    for ci, cpl in enumerate(deck.couplings):
        a, b = cpl.parts
        if {deck.parts[a].kind, deck.parts[b].kind} == {"fe", "sph"}:
            rows.append(_coupling_row(deck, ci, cpl, fe_c, sph_c))
            kinds.add("coupling")
    steps = _steps(deck, fe_c, sph_c)
    out_rows, disk = _output_rows(deck, fe_c, sph_c, steps)
    rows += out_rows
    runtime = RUNTIME_BYTES + sum(RUNTIME_KIND_BYTES.get(k, 0) for k in kinds)
    rows.append(Row("runtime", "runtime", {}, runtime))
    return MemoryEstimate(tuple(rows), int(sum(r.bytes for r in rows)), int(disk), steps, tuple(notes))


def check(deck, available: int | None = None) -> MemoryEstimate:
    """The estimate of ``deck``; raises DeckError when it exceeds ``available`` bytes
    (default: :func:`available_memory`). The message names the largest part, its counts and
    the estimate against what the machine has."""
    source = "given"
    if available is None:
        available, source = available_memory()
    est = estimate(deck, available)
    if est.total > available:
        r = est.largest()
        counts = ", ".join(f"{_count(v)} {k}" for k, v in r.counts.items())
        raise DeckError([deck.issue(r.path, _key_value(deck, r.path), (
            f"{r.name} ({counts}) needs about {size(r.bytes)}, and the run {size(est.total)} in all: "
            f"{REFUSAL} ({size(available)} available, {source})"))])
    return est


def _key_value(deck, path: str):
    """The deck's value at a refusal's key (cells, spacing), for the message."""
    from arlequin.deck.errors import NO_VALUE

    node = deck.parts if path.startswith("parts.") else None
    if node is None:
        return NO_VALUE
    obj = node
    for key in path.split(".")[1:]:
        obj = obj.get(key) if isinstance(obj, dict) else getattr(obj, key, None)
        if obj is None:
            return NO_VALUE
    return list(obj) if isinstance(obj, tuple) else obj
