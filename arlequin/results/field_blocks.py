"""The mesh blocks of the field output, the file names and the HDF5 layout constants.

Shared by the writer (:mod:`arlequin.results.fields`), the XDMF text
(:mod:`arlequin.results.xdmf`) and the reader (:mod:`arlequin.results.fields_read`), so that the
three agree on names, components and frame keys without importing each other. The layout itself is
described in :mod:`arlequin.results.fields`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import h5py
import numpy as np

H5_NAME = "fields.h5"
XDMF_NAME = "fields.xdmf"
FIELDS_FORMAT = "arlequin-fields/2"  # 2: tensors stored as 9 components, triangle blocks
#: Frames per segment when ``expected_frames`` is not given, and the most per segment.
DEFAULT_CAPACITY = 64
MAX_CAPACITY = 2048

_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")
_ATTRIBUTE_TYPE = {1: "Scalar", 3: "Vector", 9: "Tensor"}  # by stored components
_COMPONENTS = (1, 3, 6, 9)  # declared: 6 is a symmetric tensor, stored as 9
#: Column j of the stored 3x3 row-major tensor is column SYM_TO_FULL[j] of xx yy zz xy yz xz.
SYM_TO_FULL = np.array([0, 3, 5, 3, 1, 4, 5, 4, 2], dtype=np.intp)
_CELL_NODES = {"hexahedron": 8, "tetra": 4, "triangle": 3}
_RESERVED_ATTRS = {"fields_format", "run_id"}


def part_xdmf_name(block: str) -> str:
    """File name of the XDMF of one block (a single temporal collection, which meshio reads)."""
    return f"fields.{block}.xdmf"


def symmetric_to_full(s: np.ndarray) -> np.ndarray:
    """(rows, 9) row-major 3x3 tensors from (rows, 6) symmetric ones in the order
    xx yy zz xy yz xz."""
    return np.asarray(s)[:, SYM_TO_FULL]


def segment_name(segment: int) -> str:
    """File name of segment ``segment`` (0 is ``fields.h5``)."""
    return H5_NAME if segment == 0 else f"fields-{segment:03d}.h5"


def frame_key(k: int) -> str:
    return f"{k:06d}"


@dataclass
class Block:
    """One mesh block of the field output.

    name : block name (letters, digits, ``_ . + -``), e.g. ``"fe"``, ``"sph"``.
    kind : ``"hexahedron"`` or ``"tetra"`` (FE zone), ``"triangle"`` (a surface: a rigid body) or ``"points"``
        (SPH particles, one vertex cell each).
    points : (n, 3) float64 reference coordinates (m).
    cells : (ne, 8) int32 connectivity in VTK hexahedron order, (ne, 4) VTK tetra order, (ne, 3) int32 triangles, or None
        for ``"points"``.
    variables : name -> (center, n_components); center ``"node"`` (n rows) or ``"cell"`` (ne rows;
        n for points blocks); components 1 (Scalar), 3 (Vector), 6 (symmetric tensor given in the
        order xx yy zz xy yz xz, stored as 9) or 9 (full tensor, row-major); tensors are written
        as XDMF ``Tensor`` (see the module docstring).
    """

    name: str
    kind: Literal["hexahedron", "tetra", "triangle", "points"]
    points: np.ndarray
    cells: np.ndarray | None
    variables: dict[str, tuple[str, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise ValueError(f"block name {self.name!r}: use letters, digits, _ . + -")
        if self.kind not in ("hexahedron", "tetra", "triangle", "points"):
            raise ValueError(
                f"block {self.name}: kind must be 'hexahedron', 'tetra', 'triangle' or 'points'"
            )
        pts = np.ascontiguousarray(self.points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
            raise ValueError(f"block {self.name}: points must be (n>0, 3), got {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"block {self.name}: points must be finite")
        self.points = pts
        n = pts.shape[0]
        if self.kind in _CELL_NODES:
            nodes = _CELL_NODES[self.kind]
            if self.cells is None:
                raise ValueError(f"block {self.name}: a {self.kind} block needs cells")
            c = np.asarray(self.cells)
            if c.ndim != 2 or c.shape[1] != nodes or c.shape[0] == 0 or c.dtype.kind not in "iu":
                raise ValueError(
                    f"block {self.name}: cells must be integer (ne>0, {nodes}), "
                    f"got {c.dtype} {c.shape}"
                )
            if c.min() < 0 or c.max() >= n:
                raise ValueError(f"block {self.name}: cell node index out of [0, {n})")
            self.cells = np.ascontiguousarray(c, dtype=np.int32)
        elif self.cells is not None:
            raise ValueError(f"block {self.name}: a points block takes cells=None")
        variables = {}
        for var, spec in dict(self.variables).items():
            if not isinstance(var, str) or not _NAME_RE.match(var):
                raise ValueError(f"block {self.name}: variable name {var!r}")
            center, ncomp = spec
            if center not in ("node", "cell"):
                raise ValueError(f"{self.name}/{var}: center must be 'node' or 'cell'")
            if int(ncomp) not in _COMPONENTS:
                raise ValueError(f"{self.name}/{var}: components must be 1, 3, 6 or 9")
            variables[var] = (center, int(ncomp))
        self.variables = variables

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_cells(self) -> int:
        """Hexahedra, tetrahedra or triangles, or one vertex cell per particle for a points block."""
        return self.n_points if self.kind == "points" else int(self.cells.shape[0])

    def rows(self, center: str) -> int:
        return self.n_points if center == "node" else self.n_cells

    def shape(self, var: str) -> tuple[int, ...]:
        """Shape of one frame of ``var`` as given to the writer: (rows,) or (rows, c)."""
        center, c = self.variables[var]
        r = self.rows(center)
        return (r,) if c == 1 else (r, c)

    def stored_shape(self, var: str) -> tuple[int, ...]:
        """Shape of one frame of ``var`` in the file: a symmetric tensor takes 9 columns."""
        shape = self.shape(var)
        return (shape[0], 9) if shape[1:] == (6,) else shape

    def connectivity(self) -> np.ndarray:
        if self.kind != "points":
            return self.cells
        return np.arange(self.n_points, dtype=np.int32).reshape(-1, 1)


def _open_ro(path: Path) -> h5py.File:
    """Open for reading without a lock: works beside a live writer, in this process or another
    (the metadata it reads does not change while frames are written)."""
    try:
        return h5py.File(path, "r", locking=False)
    except TypeError:  # h5py too old for ``locking``
        return h5py.File(path, "r")


def _open_rw(path: Path) -> h5py.File:
    """Open a segment for frame writes, without an HDF5 file lock so viewers can read along."""
    try:
        return h5py.File(path, "r+", locking=False)
    except TypeError:  # h5py too old for ``locking``
        return h5py.File(path, "r+")
