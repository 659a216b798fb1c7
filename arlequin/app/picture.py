"""A picture of a run without ParaView: a plane section of the parts at one field frame (PNG).

``arlequin plot DIR`` and the ``result.png`` an impact deck writes at the end of its run
(``output.picture``) both come from :func:`draw`. It reads only the run's own files: the field
frames (``fields.h5`` / ``fields.xdmf``, or a decomposed run's rank files,
:mod:`arlequin.results.frame_read`), ``summary.json`` (the deck's validated settings in SI: title,
spacings, the rigid bodies' motion, the crater spec), ``probes.csv`` and ``crater.csv``.

What is drawn (:mod:`arlequin.analysis.section` for the geometry) is a *material* section: the
cells and particles the plane cuts in the reference configuration, drawn where they are at that
frame, x = X + u, when ``displacement`` was written (else in the reference configuration, and the
picture says so). A material section keeps exactly one lattice layer whatever the motion (a
section of the moved particles would drop a layer lying on the slab's bound, as the first layer
off a symmetry plane does, as soon as it moves by a nanometre), and shows the crater and the
ejected material as they are:

* an FE part: the cells the plane cuts, each its section polygon with its vertices displaced by
  the displacement interpolated there (linear along each edge, as the hexahedron's own field),
  coloured by the cell value (a cell field: stress, damage) or by the node field interpolated the
  same way and linearly on a fan of triangles inside (displacement, velocity, ...), drawn as
  filled bands one colour-map entry wide, so that each pixel has the colour of its value;
* an SPH part: the particles with -s/2 < d <= s/2 (one lattice layer), each a disc of diameter s;
* a rigid body: the outline where the plane cuts its surface (the triangulated shell the field
  files hold, at its position at that frame: its own ``displacement`` in the fields; without it, the
  rigid part's displacement probes in ``probes.csv``, and for the components no probe gives, the
  final tip displacement of ``summary.json`` at the last frame or free flight at the initial
  velocity before it; the picture says which);
* for an impact (a deck with ``output.crater``): the crater region of ``crater.csv`` (end of the
  run, arlequin/analysis/crater.py): on the struck face, the crater diameter centred on the shot
  line, down to the crater depth, and the depth of penetration on the shot line.

Colours: matplotlib's ``viridis``, over [0, 1] for damage, else over the values drawn (or the
``value_range`` given). Lengths are drawn in mm, stress in MPa, displacement in mm. The PNG has
exactly the pixels asked for and carries a text chunk ``arlequin`` (JSON: the section axes' box
in pixels, its limits in mm, the field, its unit and colour range, the frame and time), so that a
reader can map a pixel to a point of the section (the tests do), and, as every result file, the
deck text (``arlequin-deck``), the settings (``arlequin-settings``) and the version (``Software``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path

import numpy as np

from arlequin.analysis.section import hexahedron_section, in_plane, particles_near, surface_section
from arlequin.results.frame_read import NoFields, RunFields
from arlequin.results.summary import atomic_write_bytes

AXES = "xyz"
#: the colour map of every field, and its number of entries (matplotlib's)
CMAP = "viridis"
CMAP_ENTRIES = 256
#: variable -> (unit drawn, factor from SI to it)
UNITS = {"displacement": ("mm", 1e3), "velocity": ("m/s", 1.0), "acceleration": ("m/s^2", 1.0),
         "stress": ("MPa", 1e-6), "damage": ("-", 1.0), "broken_bonds": ("bonds", 1.0)}
_VECTOR = {"magnitude": None, "x": 0, "y": 1, "z": 2}
_TENSOR = {"xx": 0, "xy": 1, "xz": 2, "yy": 4, "yz": 5, "zz": 8}  # of the stored row-major 3 x 3
#: the file :func:`result_picture` writes into a run folder
RESULT_PNG = "result.png"
DEFAULT_SIZE = (1200, 800)
#: the cut cells' edges are drawn for up to this many cells
EDGES_UP_TO = 4000
_MM = 1e3


class PictureError(ValueError):
    """A request the files cannot answer (no fields, a bad slice, a time outside the run): the
    command line exits 2 with this message."""


@dataclass(frozen=True)
class Plane:
    """The section plane ``x[axis] = position`` (m)."""

    axis: int
    position: float

    def __str__(self) -> str:
        return f"{AXES[self.axis]} = {self.position * _MM:.6g} mm"


@dataclass
class Picture:
    """What :func:`draw` drew: the file, the frame, and one line per choice it made."""

    path: Path
    frame: int
    frames: int
    time: float
    field: str
    plane: Plane
    notes: list[str] = dataclass_field(default_factory=list)


def parse_slice(text: str) -> Plane:
    """``x=VALUE``, ``y=VALUE`` or ``z=VALUE``; VALUE in metres or with a length unit ("150 mm")."""
    m = re.fullmatch(r"\s*([xyzXYZ])\s*=\s*(.+?)\s*", text or "")
    if m is None:
        raise PictureError(f"--slice {text!r}: write x=VALUE, y=VALUE or z=VALUE (metres, or with a unit: y=2.5mm)")
    return Plane(AXES.index(m.group(1).lower()), _quantity(m.group(2), "length", f"--slice {text!r}"))


def parse_time(text: str) -> float:
    """A time in seconds, or with a unit ("12 us")."""
    return _quantity(text, "time", f"--time {text!r}")


def _quantity(text: str, dimension: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        from arlequin.deck.units import to_si  # pint only when a unit is written

        try:
            value = float(to_si(text, dimension))
        except Exception as err:  # noqa: BLE001 - pint's errors are many; the message says why
            raise PictureError(f"{what}: not a {dimension} ({err})") from None
    if not math.isfinite(value):
        raise PictureError(f"{what}: not a finite {dimension}")
    return value


# ------------------------------------------------------------------------------- the run's files
@dataclass
class _Run:
    """The files of a run folder the picture reads."""

    out: Path
    fields: RunFields
    settings: dict
    summary: dict

    @classmethod
    def read(cls, out) -> _Run:
        out = Path(out)
        if not out.is_dir():
            raise PictureError(f"{out}: not a run folder")
        try:
            fields = RunFields(out)
        except NoFields as err:
            raise PictureError(str(err)) from None
        summary = {}
        if (out / "summary.json").exists():
            try:
                summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
            except ValueError:
                summary = {}
        settings = summary.get("settings")
        if not isinstance(settings, dict):  # the fields file carries the same record
            settings = json.loads(fields.metadata.get("settings", "{}"))
        return cls(out, fields, settings, summary)

    def part(self, name: str) -> dict:
        return (self.settings.get("parts") or {}).get(name) or {}

    def crater(self) -> dict | None:
        """The crater figures (m) of crater.csv (summary.json's where the table is missing)."""
        path = self.out / "crater.csv"
        if path.exists():
            with path.open(newline="", encoding="utf-8") as f:
                rows = list(csv.DictReader(f))
            if rows:
                return {k: float(v) for k, v in rows[0].items() if k != "method"}
        figures = self.summary.get("crater")
        return figures if isinstance(figures, dict) else None

    def probes(self) -> tuple[list[str], np.ndarray] | None:
        path = self.out / "probes.csv"
        if not path.exists():
            return None
        with path.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        if len(rows) < 2:
            return None
        return rows[0], np.array(rows[1:], dtype=np.float64)


# ------------------------------------------------------------------------------- fields
def _field_name(requested: str | None, written: dict, impact: bool) -> tuple[str, str | None]:
    """(variable, component or None) of ``--field NAME[.COMPONENT]``; the default: damage for an
    impact, else stress, velocity, displacement, whichever is written first."""
    names = sorted({v for block in written.values() for v in block})
    if requested is None:
        order = ("damage", "stress", "velocity", "displacement") if impact else ("stress", "velocity", "displacement")
        var = next((v for v in order if v in names), names[0] if names else None)
        if var is None:
            raise PictureError("the fields hold no variable to draw")
        return var, None
    var, _, component = requested.partition(".")
    if var not in names:
        raise PictureError(f"--field {requested}: the run wrote no {var!r} field (it wrote {', '.join(names)})")
    shapes = {shape for block in written.values() for v, (_, shape) in block.items() if v == var}
    width = max((s[1] if len(s) > 1 else 1) for s in shapes)
    allowed = {1: (), 3: tuple(_VECTOR), 9: ("von_mises", "pressure", *_TENSOR)}[width]
    if component and component not in allowed:
        raise PictureError(f"--field {requested}: {var} has "
                           + (f"the components {', '.join(allowed)}" if allowed else "no components"))
    return var, component or None


def _scalar(values: np.ndarray, component: str | None) -> np.ndarray:
    """The scalar drawn of a (rows,), (rows, 3) or (rows, 9) array (SI): a vector's magnitude or
    component; a tensor's von Mises stress sqrt(3/2 s:s) (s the deviator), its pressure -tr/3,
    or a component."""
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 1:
        return a
    if a.shape[1] == 3:
        return np.linalg.norm(a, axis=1) if _VECTOR.get(component or "magnitude") is None else a[:, _VECTOR[component]]
    if component in _TENSOR:
        return a[:, _TENSOR[component]]
    trace = a[:, 0] + a[:, 4] + a[:, 8]
    if component == "pressure":
        return -trace / 3.0
    dev = a.copy()
    dev[:, [0, 4, 8]] -= trace[:, None] / 3.0
    return np.sqrt(1.5 * np.einsum("ij,ij->i", dev, dev))


def _label(var: str, component: str | None) -> str:
    if var == "stress":
        word = {None: "von Mises stress", "von_mises": "von Mises stress", "pressure": "pressure"}.get(
            component, f"stress {component}")
    elif component is None or component == "magnitude":
        word = var.replace("_", " ") + (" magnitude" if var in ("displacement", "velocity", "acceleration") else "")
    else:
        word = f"{var} {component}"
    return f"{word} ({UNITS.get(var, ('', 1.0))[0]})"


# ------------------------------------------------------------------------------- choices
def _impact(run: _Run) -> dict | None:
    crater = (run.settings.get("output") or {}).get("crater")
    return crater if isinstance(crater, dict) else None


def _default_plane(run: _Run, frame, impact: dict | None) -> Plane:
    """An impact: the plane through the projectile's shot line normal to the axis the line has
    least of (y before x before z); otherwise the mid-plane normal to the model's thinnest extent."""
    prefer = (1, 0, 2)
    if impact is not None and impact.get("projectile") in frame:
        part = run.part(impact["projectile"])
        direction = np.abs(_shot_direction(part))
        least = min(prefer, key=lambda k: (round(direction[k], 12), prefer.index(k)))
        on_axis = part.get("tip") or part.get("centre")  # the deck's point on the shot line, else
        if on_axis is None:  # the mean of the body's surface vertices (on the axis of a solid of revolution)
            on_axis = frame[impact["projectile"]].points.mean(axis=0)
        return Plane(least, float(on_axis[least]))
    pts = np.concatenate([b.points for b in frame.values() if b.kind != "triangle"])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    extent = hi - lo
    k = min(prefer, key=lambda a: (extent[a], prefer.index(a)))
    return Plane(k, float(0.5 * (lo[k] + hi[k])))


def _shot_direction(part: dict) -> np.ndarray:
    axis = part.get("axis") or part.get("velocity") or [0.0, 0.0, -1.0]
    a = np.asarray(axis, dtype=np.float64)
    return a / max(float(np.linalg.norm(a)), 1e-300)


def _spacing(run: _Run, block) -> tuple[float, str]:
    """The SPH part's lattice spacing (m): the deck's, else the smallest gap between the lattice's
    distinct coordinates (a cubic lattice)."""
    s = run.part(block.name).get("spacing")
    if isinstance(s, (int, float)) and s > 0:
        return float(s), "the deck's spacing"
    gaps = [np.diff(np.unique(np.round(block.points[:, k], 12))) for k in range(3)]
    gaps = np.concatenate([g[g > 0] for g in gaps])
    return (float(gaps.min()) if gaps.size else 1e-3), "the lattice's smallest coordinate gap"


def _body_translation(run: _Run, name: str, time: float, last: bool) -> tuple[np.ndarray, str]:
    """The rigid body's displacement (3,) m at ``time`` without a displacement field, and how it
    was found (module docstring)."""
    u = np.full(3, np.nan)
    sources = []
    probes = run.probes()
    if probes is not None:
        header, table = probes
        for p in (run.settings.get("output") or {}).get("probes") or []:
            if (p.get("part") == name and p.get("quantity") == "displacement" and p.get("component") in _VECTOR
                    and p.get("component") != "magnitude" and p.get("name") in header):
                k = _VECTOR[p["component"]]
                col = header.index(p["name"])
                u[k] = float(np.interp(time, table[:, 0], table[:, col]))
                sources.append(f"{p['component']} from probes.csv {p['name']}")
    missing = np.isnan(u)
    if missing.any():
        final = ((run.summary.get("rigid") or {}).get(name) or {}).get("tip_displacement")
        if last and final is not None:
            u[missing] = np.asarray(final, dtype=np.float64)[missing]
            sources.append(f"{''.join(AXES[k] for k in np.flatnonzero(missing))} from summary.json's final tip displacement")
        else:
            v0 = np.asarray(run.part(name).get("velocity") or [0.0, 0.0, 0.0], dtype=np.float64)
            u[missing] = v0[missing] * time
            sources.append(f"{''.join(AXES[k] for k in np.flatnonzero(missing))} in free flight at the initial "
                           "velocity (no displacement field or probe)")
    return u, "; ".join(sources)


# ------------------------------------------------------------------------------- drawing
def draw(out_dir, png=None, *, field_name: str | None = None, plane: Plane | None = None,
         time: float | None = None, size: tuple[int, int] = DEFAULT_SIZE,
         value_range: tuple[float, float] | None = None) -> Picture:
    """Draw the section of the run in ``out_dir`` into ``png`` (default ``out_dir/result.png``).

    ``field_name``: ``NAME`` or ``NAME.COMPONENT`` of a written field (default: module docstring);
    ``plane``: the section (default: through the shot line of an impact, else the model's
    mid-plane); ``time`` (s): the frame nearest it (default: the last frame), refused outside the
    frames' span; ``size``: (width, height) pixels; ``value_range``: the colour range in the
    drawn unit. Raises :class:`PictureError` for a request the files cannot answer.
    """
    run = _Run.read(out_dir)
    times = run.fields.times
    if time is None:
        k = times.size - 1
    else:
        span = times[-1] - times[0]
        slack = 1e-6 * span + 1e-15
        if not (times[0] - slack <= time <= times[-1] + slack):
            raise PictureError(f"--time {time:.6g} s is outside the run: its {times.size} frames span "
                               f"{times[0]:.6g} s to {times[-1]:.6g} s")
        k = run.fields.nearest(time)
    impact = _impact(run)
    written = run.fields.variables()
    var, component = _field_name(field_name, written, impact is not None)
    frame = run.fields.frame(k, {var, "displacement"})
    if plane is None:
        plane = _default_plane(run, frame, impact)
    t = float(times[k])
    notes = [f"frame {k + 1} of {times.size} at t = {t * 1e6:.6g} us"
             + ("" if time is None else f" (the nearest to {time * 1e6:.6g} us)")]
    if not 0 <= plane.axis <= 2:
        raise PictureError(f"slice axis {plane.axis}: 0, 1 or 2")
    deformable = [b for b in frame.values() if b.kind != "triangle"]
    lo = min(float(np.nanmin(b.points[:, plane.axis])) for b in deformable)
    hi = max(float(np.nanmax(b.points[:, plane.axis])) for b in deformable)
    slack = 1e-9 * max(hi - lo, 1e-300)
    if not lo - slack <= plane.position <= hi + slack:
        raise PictureError(f"--slice {plane}: the plane crosses no part (the parts span "
                           f"{AXES[plane.axis]} from {round(lo * _MM, 9):.6g} to {round(hi * _MM, 9):.6g} mm)")
    configuration = "current" if all("displacement" in b.values for b in deformable) else "reference"
    notes.append(f"section {plane} of the reference configuration, drawn in the {configuration} one"
                 + ("" if configuration == "current" else " (no displacement field written)"))
    layers = _layers(run, frame, plane, var, component, t, k == times.size - 1, notes)
    if not any(layer["kind"] in ("cells", "particles") for layer in layers):
        raise PictureError(f"--slice {plane}: the plane cuts no cell and no particle layer")
    png = Path(png) if png is not None else Path(out_dir) / RESULT_PNG
    label = _label(var, component)
    _render(run, frame, layers, plane, var, label, t, k, times.size, impact, png, size, value_range, notes)
    return Picture(png, k, times.size, t, label, plane, notes)


def _current(block) -> np.ndarray:
    u = block.values.get("displacement")
    return block.points if u is None or u.shape != block.points.shape else block.points + u


def _layers(run, frame, plane, var, component, t, last, notes) -> list[dict]:
    """What to draw, per block, in mm and the drawn unit (module docstring)."""
    factor = UNITS.get(var, ("", 1.0))[1]
    u_, v_ = in_plane(plane.axis)
    layers = []
    for b in frame.values():
        x = _current(b)
        if b.kind == "hexahedron":
            values = b.values.get(var)
            node = values is not None and b.centers[var] == "node"
            scalar = None if values is None else _scalar(values, component) * factor
            carried = [b.values["displacement"][:, [u_, v_]]] if "displacement" in b.values else []
            if node:
                carried.append(scalar[:, None])
            cut, polygons, counts, at_vertices = hexahedron_section(
                b.points, b.cells, plane.axis, plane.position, np.hstack(carried) if carried else None)
            if cut.size:
                # drawn in the order of the cells' reference centres, not of their numbering: a
                # decomposed run's cells (in rank order) give the serial run's picture, pixel for pixel
                centre = np.round(b.points[b.cells[cut]].mean(axis=1), 12)
                order = np.lexsort(centre.T[::-1])
                cut, polygons, counts = cut[order], polygons[order], counts[order]
                at_vertices = None if at_vertices is None else at_vertices[order]
                if "displacement" in b.values:  # the reference section, moved with the material
                    polygons = polygons + at_vertices[..., :2]
                layers.append({"kind": "cells", "name": b.name, "polygons": polygons * _MM, "counts": counts,
                               "cell_values": None if values is None or node else scalar[cut],
                               "vertex_values": at_vertices[..., -1] if node else None})
        elif b.kind == "points":
            s, how = _spacing(run, b)
            chosen = particles_near(b.points, s, plane.axis, plane.position)
            if chosen.size:
                values = b.values.get(var)
                layers.append({"kind": "particles", "name": b.name, "xy": x[chosen][:, [u_, v_]] * _MM,
                               "diameter": s * _MM,
                               "values": None if values is None else _scalar(values, component)[chosen] * factor})
                if how != "the deck's spacing":
                    notes.append(f"{b.name}: spacing {s * _MM:.4g} mm from {how}")
        else:  # a rigid body's surface
            if "displacement" in b.values:
                how = "its displacement field"
            else:
                u, how = _body_translation(run, b.name, t, last)
                x = b.points + u
            segments = surface_section(x, b.cells, plane.axis, plane.position)
            notes.append(f"{b.name}: placed by {how}"
                         + ("" if segments.size else f"; the plane {plane} misses it"))
            if segments.size:
                layers.append({"kind": "outline", "name": b.name, "segments": segments * _MM})
    return layers


def _render(run, frame, layers, plane, var, label, t, k, n_frames, impact, png, size, value_range, notes):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure
    from matplotlib.tri import Triangulation

    width, height = size
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_aspect("equal", adjustable="box")
    drawn = [v for layer in layers for v in (layer.get("cell_values"), layer.get("vertex_values"), layer.get("values"))
             if v is not None]
    if value_range is not None:
        vmin, vmax = (float(v) for v in value_range)
    elif var == "damage":
        vmin, vmax = 0.0, 1.0
    else:
        allv = np.concatenate([np.ravel(v) for v in drawn]) if drawn else np.zeros(1)
        allv = allv[np.isfinite(allv)]
        vmin, vmax = (float(allv.min()), float(allv.max())) if allv.size else (0.0, 1.0)
    if not vmax > vmin:  # a uniform field: its value in the middle of the colour map
        half = 0.5 * max(abs(vmin), 1.0)
        vmin, vmax = vmin - half, vmax + half
    norm = Normalize(vmin, vmax)
    cmap = CMAP
    boxes, in_focus = [], []  # what was drawn (mm), and whether an impact's view holds it
    u_, v_ = in_plane(plane.axis)
    for layer in layers:
        if layer["kind"] == "cells":
            polys, counts = layer["polygons"], layer["counts"]
            boxes.append(polys.reshape(-1, 2))
            in_focus.append(False)
            # the cells' edges where there are few enough to see between them
            edge = dict(edgecolors=(0.2, 0.2, 0.2, 0.35) if polys.shape[0] <= EDGES_UP_TO else "face",
                        linewidths=0.3 if polys.shape[0] <= EDGES_UP_TO else 0.0)
            if layer["vertex_values"] is not None:  # a node field, linear on each fan triangle
                n, m = polys.shape[:2]
                j = np.arange(1, m - 1)
                first = (np.arange(n) * m)[:, None]
                tri = np.stack(np.broadcast_arrays(first, first + j, first + j + 1), axis=-1)
                tri = tri[j[None, :] + 1 < counts[:, None]]
                xy, values = polys.reshape(-1, 2), layer["vertex_values"].ravel()
                # the cells' copies of a shared vertex made one point: one connected triangulation
                scale = 1e-9 * max(float(np.ptp(xy, axis=0).max()), 1e-300)
                _, first_of, index = np.unique(np.round(xy / scale), axis=0, return_index=True, return_inverse=True)
                # filled bands one colour-map entry wide (CMAP_ENTRIES): every pixel gets the colour
                # its interpolated value maps to (Gouraud shading would blend the vertices' colours)
                levels = np.linspace(vmin, vmax, CMAP_ENTRIES + 1)
                ax.tricontourf(Triangulation(xy[first_of, 0], xy[first_of, 1], index.ravel()[tri]),
                                          values[first_of], levels=levels, cmap=cmap, norm=norm, extend="both")
                if polys.shape[0] <= EDGES_UP_TO:
                    ax.add_collection(PolyCollection(list(polys), facecolors="none", **edge))
            else:
                coll = PolyCollection(list(polys), cmap=cmap, norm=norm, **edge)
                if layer["cell_values"] is not None:
                    coll.set_array(layer["cell_values"])
                else:
                    coll.set_facecolor((0.85, 0.85, 0.85))
                ax.add_collection(coll)
        elif layer["kind"] == "particles":
            xy, d = layer["xy"], layer["diameter"]
            boxes += [xy - 0.5 * d, xy + 0.5 * d]
            in_focus += [layer["name"] == (impact or {}).get("target")] * 2
            coll = EllipseCollection(np.full(xy.shape[0], d), np.full(xy.shape[0], d), np.zeros(xy.shape[0]),
                                     units="xy", offsets=xy, offset_transform=ax.transData, cmap=cmap, norm=norm,
                                     linewidths=0)
            if layer["values"] is not None:
                coll.set_array(layer["values"])
            else:
                coll.set_facecolor((0.85, 0.85, 0.85))
            ax.add_collection(coll)
    for layer in (x for x in layers if x["kind"] == "outline"):
        seg = layer["segments"]
        boxes.append(seg.reshape(-1, 2))
        in_focus.append(True)
        ax.add_collection(LineCollection(list(seg), colors="black", linewidths=1.5,
                                         label=f"{layer['name']} (rigid)"))
    n_drawn = len(boxes)
    crater_text = _draw_crater(ax, run, frame, impact, plane, boxes) if impact is not None else None
    in_focus += [True] * (len(boxes) - n_drawn)
    if crater_text:
        notes.append(crater_text)
    # an impact: the target's section, the bodies and the crater; otherwise everything drawn
    target_drawn = any(x["kind"] == "particles" and x["name"] == (impact or {}).get("target") for x in layers)
    focus = [x for x, keep in zip(boxes, in_focus) if keep] if target_drawn else []
    pts = np.concatenate(focus or boxes)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.04 * max(float((hi - lo).max()), 1e-9)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_xlabel(f"{AXES[u_]} (mm)")
    ax.set_ylabel(f"{AXES[v_]} (mm)")
    from matplotlib.cm import ScalarMappable

    # the bar of the norm itself (a contour set's bar would tick its 256 band edges)
    wide = (hi[0] - lo[0]) > 1.8 * (hi[1] - lo[1])  # a long section: the bar below it, as long
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, label=label,
                 **(dict(location="bottom", shrink=0.8, aspect=40, pad=0.15) if wide else dict(shrink=0.9)))
    title = run.settings.get("title") or run.summary.get("deck") or str(run.out)
    ax.set_title(f"{title}\n{label.rsplit(' (', 1)[0]} at t = {t * 1e6:.4g} us (frame {k + 1} of {n_frames}), "
                 f"section {plane}", fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=7, framealpha=0.8)
    fig.canvas.draw()
    box = ax.get_window_extent()
    meta = {"axes": [box.x0, height - box.y1, box.x1, height - box.y0], "xlim": list(ax.get_xlim()),
            "ylim": list(ax.get_ylim()), "field": label, "range": [vmin, vmax], "cmap": cmap, "frame": k,
            "time": t, "slice": {"axis": AXES[plane.axis], "position": plane.position}}
    buffer = io.BytesIO()
    # house rule 10: the picture carries the deck text, the settings and the version too
    from arlequin import __version__

    record = {"Software": f"arlequin {__version__}", "arlequin": json.dumps(meta),
              "arlequin-deck": str(run.summary.get("deck_text") or run.fields.metadata.get("deck", "")),
              "arlequin-settings": json.dumps(run.settings, sort_keys=True)}
    fig.savefig(buffer, format="png", dpi=dpi, metadata=record)
    png.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(png, buffer.getvalue())  # a reader never sees half a picture


def _draw_crater(ax, run, frame, impact, plane, boxes) -> str | None:
    """The crater region of crater.csv on the section (module docstring); its one-line legend."""
    figures = run.crater()
    face = (impact.get("face") or {}).get("plane") or {}
    kf = next((AXES.index(a) for a in AXES if face.get(a) is not None), None)
    body = impact.get("projectile")
    if figures is None or kf is None or body not in frame:
        return None
    cf = float(face[AXES[kf]])
    surface = frame[body].points  # the body's surface at t = 0
    direction = _shot_direction(run.part(body))
    centre = surface.mean(axis=0)
    if abs(direction[kf]) < 1e-12:
        return None
    hit = centre + (cf - centre[kf]) / direction[kf] * direction  # the shot line on the face
    inward = math.copysign(1.0, direction[kf])
    d, depth, dop = (float(figures.get(key, 0.0)) for key in ("crater_diameter", "crater_depth", "depth_of_penetration"))
    u_, v_ = in_plane(plane.axis)
    text = (f"crater (crater.csv, end of run): diameter {d * _MM:.3g} mm, depth {depth * _MM:.3g} mm; "
            f"depth of penetration {dop * _MM:.3g} mm")
    if plane.axis == kf:  # the section is parallel to the face: the crater's circle
        theta = np.linspace(0.0, 2.0 * math.pi, 129)
        circle = np.column_stack([hit[u_] + 0.5 * d * np.cos(theta), hit[v_] + 0.5 * d * np.sin(theta)]) * _MM
        ax.plot(circle[:, 0], circle[:, 1], "--", color="red", lw=1.2, label="crater diameter")
        boxes.append(circle)
        return text
    lateral = u_ if v_ == kf else v_
    off = abs(float(hit[plane.axis]) - plane.position)  # the section's distance from the shot line
    if off > 0.5 * d + 1e-9 * max(d, abs(cf), 1e-3):
        notes_off = f"; the section, {off * _MM:.3g} mm from the shot line, misses the crater"
        return text + notes_off
    half = math.sqrt(max(0.25 * d * d - off * off, 0.0))  # the crater circle's chord in the section
    corners_l = hit[lateral] + half * np.array([-1.0, -1.0, 1.0, 1.0])
    corners_f = cf + inward * depth * np.array([0.0, 1.0, 1.0, 0.0])
    tip = (hit[lateral], cf + inward * dop)
    if lateral == u_:
        xy, tip_xy = np.column_stack([corners_l, corners_f]), tip
    else:
        xy, tip_xy = np.column_stack([corners_f, corners_l]), tip[::-1]
    xy = xy * _MM
    if d > 0.0:  # no face particle was ejected or broken: no crater to outline
        ax.plot(xy[:, 0], xy[:, 1], "--", color="red", lw=1.2,
                label=f"crater: {d * _MM:.3g} mm wide, {depth * _MM:.3g} mm deep")
    ax.plot([tip_xy[0] * _MM], [tip_xy[1] * _MM], marker="v" if inward < 0 else "^", color="red", ls="none",
            label=f"depth of penetration {dop * _MM:.3g} mm")
    boxes.append(xy)
    return text


def result_picture(out_dir, log=None) -> Path | None:
    """``result.png`` of a finished run (``output.picture``): the defaults of :func:`draw`. Never
    raises: a picture that cannot be drawn is a warning on ``log``, and without matplotlib a
    one-line notice."""
    say = log or (lambda message: None)
    try:
        import matplotlib  # noqa: F401 - a core dependency; an install without it gets a notice
    except ImportError:
        say(f"notice: no {RESULT_PNG}: matplotlib is not installed (pip install matplotlib)")
        return None
    try:
        return draw(out_dir).path
    except Exception as err:  # noqa: BLE001 - the run has finished: a picture must not fail it
        say(f"warning: {RESULT_PNG} was not drawn: {type(err).__name__}: {err}")
        return None
