"""Field frames of a decomposed run: each rank writes its own points, one XDMF joins them.

Rank k writes ``ranks/r<k>/fields.h5`` (+ its own ``fields.xdmf``) with the ordinary
:class:`arlequin.results.fields.FieldWriter`, on its part of each zone: the particles it owns;
the elements it owns with their nodes (a node on a cut is therefore in the pieces of both ranks,
with the same values, as in any partitioned output). Every piece carries the node variable
``global_id``, the point's index in the whole zone, so that a reader can match the pieces to the
serial ``fields.h5`` point by point. Rank 0 then writes ``fields.xdmf`` (and one
``fields.<block>.xdmf`` per block): per block a temporal collection whose every frame is a spatial
collection of the ranks' grids, pointing into their files. No rank gathers the model: what rank
0 receives per frame is each rank's few lines of XML.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from arlequin.results.field_blocks import H5_NAME, XDMF_NAME, Block, part_xdmf_name
from arlequin.results.fields import FieldWriter
from arlequin.results.summary import atomic_write_bytes
from arlequin.results.xdmf import XDMF_HEAD, XDMF_TAIL

#: the node variable giving each written point's index in the whole zone
GLOBAL_ID = "global_id"
_GRID = re.compile(r'      <Grid Name="(?P<name>[^"]+)" GridType="Uniform">\n.*?      </Grid>\n', re.S)


def _pieces(blocks: list[Block], model, rank: int) -> list[tuple[Block, np.ndarray, np.ndarray | None, np.ndarray]]:
    """(block of this rank's part, the local point rows it shows, the local cells it shows, the
    global id of each point shown); a rigid body's surface is rank 0's alone."""
    out = []
    for b, z in zip(blocks, model.zones):
        variables = {**b.variables, GLOBAL_ID: ("node", 1)}
        if b.kind in ("hexahedron", "tetra"):
            cells = np.arange(z.physics.n_owned, dtype=np.int64)
            conn = np.asarray(b.cells)[cells]
            rows = np.unique(conn)  # local rows, owned nodes first
            local = np.full(b.n_points, -1, dtype=np.int64)
            local[rows] = np.arange(rows.shape[0])
            piece = Block(b.name, b.kind, b.points[rows], local[conn].astype(np.int32), variables)
            gid = z.gid[rows]
        elif b.kind == "points":
            rows, cells = np.arange(z.n_owned, dtype=np.int64), np.arange(z.n_owned, dtype=np.int64)
            piece = Block(b.name, b.kind, b.points[rows], None, variables)
            gid = z.gid[rows]
        else:  # a rigid body's surface (every rank steps the body): rank 0 writes it
            if rank != 0:
                continue
            rows, cells = np.arange(b.n_points, dtype=np.int64), np.arange(b.n_cells, dtype=np.int64)
            piece = Block(b.name, b.kind, b.points, b.cells, variables)
            gid = rows
        out.append((piece, rows, cells, gid))
    return out


class RankFields:
    """The field writer of one rank of a decomposed run (the recorder's ``fields``)."""

    def __init__(self, out: Path, blocks: list[Block], model, metadata: dict, comm, *,
                 expected_frames: int | None = None, resume_frames: int | None = None):
        self.out = Path(out)
        self.comm = comm
        self.model = model
        self._pieces = _pieces(blocks, model, comm.rank)
        self._folder = f"ranks/r{comm.rank}"
        self.writer = FieldWriter(self.out / self._folder, [p for p, _, _, _ in self._pieces], metadata,
                                  expected_frames=expected_frames, resume_frames=resume_frames)
        #: rank 0: per block, per frame, the ranks' grids (joined at each frame)
        self._frames: dict[str, list[list[str]]] = {p.name: [] for p, _, _, _ in self._pieces}
        self._join(self._grids(all_frames=True))

    @property
    def frames_written(self) -> int:
        return self.writer.frames_written

    def _grids(self, all_frames: bool = False) -> dict[str, list[str]]:
        """This rank's frame grids (the newest, or all), their file paths made relative to the
        output folder."""
        text = (self.out / self._folder / XDMF_NAME).read_text(encoding="utf-8") if self.writer.frames_written else ""
        found: dict[str, list[str]] = {p.name: [] for p, _, _, _ in self._pieces}
        for m in _GRID.finditer(text):
            found[m.group("name")].append(m.group(0))
        if not all_frames:
            found = {k: v[-1:] for k, v in found.items()}
        prefix = self._folder + "/"
        return {k: [re.sub(r'Format="HDF">(fields[^:<]*\.h5):', lambda g: f'Format="HDF">{prefix}{g.group(1)}:', x)
                    for x in v] for k, v in found.items()}

    def _join(self, grids: dict[str, list[str]]) -> None:
        """Gather the ranks' new grids; rank 0 appends them and writes the joined XDMFs."""
        gathered = self.comm.allgather(grids)
        if self.comm.rank != 0:
            return
        for name, frames in self._frames.items():
            for k in range(len(gathered[0][name])):
                frames.append([g[name][k] for g in gathered if name in g])
        whole = [XDMF_HEAD]
        for name, frames in self._frames.items():
            block = [f'    <Grid Name="{name}" GridType="Collection" CollectionType="Temporal">\n'.encode()]
            for ranks in frames:
                time = re.search(r'<Time Value="([^"]+)"/>', ranks[0]).group(1)
                block.append((f'     <Grid Name="{name}" GridType="Collection" CollectionType="Spatial">\n'
                              f'      <Time Value="{time}"/>\n').encode())
                block += [r.encode() for r in ranks]
                block.append(b"     </Grid>\n")
            block.append(b"    </Grid>\n")
            whole += block
            atomic_write_bytes(self.out / part_xdmf_name(name), b"".join([XDMF_HEAD, *block, XDMF_TAIL]), fsync=False)
        whole.append(XDMF_TAIL)
        atomic_write_bytes(self.out / XDMF_NAME, b"".join(whole), fsync=False)

    def write_frame(self, time: float, data: dict) -> None:
        """Frame of every zone's local arrays (the recorder's ``data``): this rank's piece, then
        the joined XDMF."""
        mine = {}
        for piece, rows, cells, gid in self._pieces:
            values = {var: (a[rows] if piece.variables[var][0] == "node" else a[cells])
                      for var, a in data[piece.name].items()}
            values[GLOBAL_ID] = gid.astype(np.float64)
            mine[piece.name] = values
        self.writer.write_frame(time, mine)
        self._join(self._grids())

    def close(self) -> None:
        self.writer.close()


__all__ = ["GLOBAL_ID", "H5_NAME", "RankFields"]
