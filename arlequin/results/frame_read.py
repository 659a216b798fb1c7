"""One field frame of a run folder read back, a serial run's or a decomposed run's.

A serial run writes ``fields.h5`` (and segments ``fields-001.h5`` ...); a run on N ranks writes
``ranks/r<k>/fields.h5`` per rank, joined by the folder's ``fields.xdmf`` (arlequin/parallel/fields.py).
The HDF5 files the folder's ``fields.xdmf`` points into name the folders to read; each rank's
piece carries the node variable ``global_id`` (the point's index in the whole zone), by which the
pieces are put back into the whole zone's order: a node on a cut, written by both ranks with the
same values, lands once. A rank's FE cell values follow its piece's cells (the elements it owns),
so a decomposed block's cells are in rank order, not in the serial order; the cells themselves,
their nodes and every value are the serial run's. Reads without an HDF5 lock (beside a live run)
and only the frames whose ``time`` is set. Only the requested frame's datasets are read.
"""

from __future__ import annotations

import contextlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from arlequin.results.field_blocks import H5_NAME, XDMF_NAME, _open_ro, frame_key, segment_name

#: the node variable a decomposed run's pieces carry (arlequin/parallel/fields.py, GLOBAL_ID)
GLOBAL_ID = "global_id"
_HDF_REF = re.compile(r'Format="HDF">([^:<"]+\.h5):')


class NoFields(ValueError):
    """The folder holds no field frames (the command line exits 2)."""


@dataclass
class FrameBlock:
    """One block of a frame, whole.

    name, kind : the block (``hexahedron``, ``points``, ``triangle``).
    points : (n, 3) float64, reference coordinates (m).
    cells : (ne, 8) or (nt, 3) intp connectivity, or None for points.
    values : variable -> (rows,) or (rows, c) float64; rows are the points for a node variable,
        the cells for a cell variable (the points for a points block either way).
    centers : variable -> ``node`` | ``cell``.
    """

    name: str
    kind: str
    points: np.ndarray
    cells: np.ndarray | None
    values: dict[str, np.ndarray]
    centers: dict[str, str]


@dataclass
class _Folder:
    """One writer's files: the segments and where each completed frame is."""

    path: Path
    frames: list[tuple[Path, int]]  # per frame: its segment file and the frame's global key
    times: np.ndarray


def _folder(path: Path) -> _Folder:
    with _open_ro(path / H5_NAME) as f:
        run_id = str(f.attrs["run_id"])
    frames: list[tuple[Path, int]] = []
    times: list[float] = []
    segment = 0
    while (path / segment_name(segment)).exists():
        seg = path / segment_name(segment)
        with _open_ro(seg) as f:
            fr = f["frames"]
            if str(fr.attrs["run_id"]) != run_id or int(fr.attrs["first_frame"]) != len(times):
                break
            t = fr["time"][()]
            done = t.size if np.all(np.isfinite(t)) else int(np.argmin(np.isfinite(t)))
            first = int(fr.attrs["first_frame"])
            frames += [(seg, first + j) for j in range(done)]
            times += t[:done].tolist()
        if done < t.size:
            break
        segment += 1
    return _Folder(path, frames, np.asarray(times, dtype=np.float64))


class RunFields:
    """The field frames of a run folder (module docstring).

    Attributes
    ----------
    out : Path, the run folder
    times : (frames,) float64, s, the completed frames' times
    decomposed : bool, whether the frames are a decomposed run's rank files
    metadata : the root attributes of the (first) fields file: ``deck``, ``settings``, ``version``
    """

    def __init__(self, out):
        self.out = Path(out)
        xdmf = self.out / XDMF_NAME
        if xdmf.exists():
            refs = sorted({Path(m.group(1)).parent for m in _HDF_REF.finditer(xdmf.read_text(encoding="utf-8"))})
        else:
            refs = [Path(".")] if (self.out / H5_NAME).exists() else []
        if not refs and (self.out / H5_NAME).exists():
            refs = [Path(".")]  # an XDMF with no frame yet
        if not refs:
            raise NoFields(f"{self.out} holds no field frames (no {XDMF_NAME} or {H5_NAME}; "
                           "a deck with output.fields: null writes none)")
        self.decomposed = refs != [Path(".")]
        self._folders = [_folder(self.out / r) for r in refs]
        self.times = self._folders[0].times
        if self.times.size == 0:
            raise NoFields(f"{self.out / refs[0] / H5_NAME} holds no completed frame yet")
        with _open_ro(self.out / refs[0] / H5_NAME) as f:
            self.metadata = {k: str(v) for k, v in f.attrs.items() if k not in ("run_id", "fields_format")}

    def nearest(self, time: float) -> int:
        """The index of the frame nearest ``time`` (s); the earlier one of two equally near."""
        return int(np.argmin(np.abs(self.times - float(time))))

    def variables(self) -> dict[str, dict[str, tuple[str, tuple[int, ...]]]]:
        """Per block, per variable: (center, shape of one frame) as stored (``global_id`` left out)."""
        out: dict[str, dict[str, tuple[str, tuple[int, ...]]]] = {}
        for folder in self._folders:
            with _open_ro(folder.path / H5_NAME) as f:
                for name, g in f["frames"].items():
                    if not hasattr(g, "items"):
                        continue  # the ``time`` dataset
                    mine = out.setdefault(name, {})
                    for var, ds in g.items():
                        if var != GLOBAL_ID:
                            mine.setdefault(var, (str(ds.attrs["center"]), tuple(int(s) for s in ds.attrs["shape"])))
        return out

    def frame(self, k: int, variables=None) -> dict[str, FrameBlock]:
        """Frame ``k``: every block whole, with ``variables`` (default: every one written)."""
        pieces: dict[str, list[tuple]] = {}
        for folder in self._folders:
            seg, key = folder.frames[k]
            with contextlib.ExitStack() as files:
                mesh = files.enter_context(_open_ro(folder.path / H5_NAME))
                f = mesh if seg.name == H5_NAME else files.enter_context(_open_ro(seg))
                for name, g in mesh["mesh"].items():
                    kind = str(g.attrs["kind"])
                    points = g["points"][()]
                    cells = None if kind == "points" else g["connectivity"][()].astype(np.intp)
                    fr = f[f"frames/{name}"] if f"frames/{name}" in f else {}
                    wanted = [v for v in fr if v != GLOBAL_ID and (variables is None or v in variables)]
                    values = {v: fr[v][frame_key(key)][()] for v in wanted}
                    centers = {v: str(fr[v].attrs["center"]) for v in wanted}
                    gid = fr[GLOBAL_ID][frame_key(key)][()].astype(np.intp) if GLOBAL_ID in fr else None
                    pieces.setdefault(name, []).append((kind, points, cells, values, centers, gid))
        return {name: _joined(name, parts) for name, parts in pieces.items()}


def _joined(name: str, parts: list[tuple]) -> FrameBlock:
    """One block from its pieces (one piece: as it is; several: by global id)."""
    kind, points, cells, values, centers, gid = parts[0]
    if len(parts) == 1 and (gid is None or kind == "triangle"):
        return FrameBlock(name, kind, points, cells, values, centers)
    n = int(max(p[5].max() for p in parts)) + 1
    whole_points = np.full((n, 3), np.nan)
    for p in parts:
        whole_points[p[5]] = p[1]
    whole_cells = None if kind == "points" else np.concatenate([p[5][p[2]] for p in parts])
    whole = {}
    for var, center in centers.items():
        if center == "node" or kind == "points":
            a = np.full((n, *parts[0][3][var].shape[1:]), np.nan)
            for p in parts:
                a[p[5]] = p[3][var]
        else:  # FE cell values, the owned elements of each rank in rank order
            a = np.concatenate([p[3][var] for p in parts])
        whole[var] = a
    return FrameBlock(name, kind, whole_points, whole_cells, whole, centers)
