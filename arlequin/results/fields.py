"""Field frames: ``fields.h5`` (HDF5, h5py) + ``fields.xdmf`` (XDMF 3), a ParaView time series.

Open ``fields.xdmf`` in ParaView (any of its XDMF readers) or pyvista; each block (FE mesh of
hexahedra, SPH particles as vertices, a rigid body's triangulated surface) is one temporal
collection, shown as one block of a multiblock data set. meshio's ``TimeSeriesReader`` reads the
last collection of a file only, so every block also gets a file of its own,
``fields.<block>.xdmf`` (same HDF5 data, one temporal collection): meshio reads each part from it.

The geometry is the *reference* configuration, written once; the ``displacement`` variable (if
requested) is a node vector, so "Warp By Vector" (scale 1) shows the deformed shape. Writing
current coordinates per frame would double the file for a view ParaView gets from one filter, and
the reference configuration is what a total-Lagrangian result is expressed on. A rigid body's
block is its surface at t = 0, and its displacement is the body's translation at every vertex, so
the warped surface moves with the body.

Symmetric tensors (declared with 6 components, given in the order ``xx yy zz xy yz xz``) are
*stored* as full 3x3 tensors, 9 components in row-major order ``xx xy xz yx yy yz zx zy zz``, with
``AttributeType="Tensor"``. XDMF's ``Tensor6`` has no order every reader agrees on: VTK's
``vtkXdmfReader`` (ParaView's "XDMF Reader", pyvista) expands it to 3x3 assuming
``xx xy xz yy yz zz``, while the Xdmf3 readers pass the 6 values through under VTK's labels
XX YY ZZ XY YZ XZ; a 9-component ``Tensor`` is read the same, and labelled right, by all of them
and by meshio, for 1.5 times the bytes of the tensor.

HDF5 layout (``fields.h5``)::

    /                            attrs: fields_format, run_id, + the metadata (strings)
    /mesh/<block>                attrs: kind ("hexahedron" | "tetra" | "triangle" | "points")
    /mesh/<block>/points         (n, 3) float64, reference coordinates (m)
    /mesh/<block>/connectivity   (ne, 8) int32, VTK hexahedron order | (ne, 4) VTK tetra order |
                                 (nt, 3) int32 triangles,
                                 counter-clockwise seen from outside | (n, 1) int32 for points
    /frames                      attrs: segment, first_frame, capacity, planned_capacity, run_id
    /frames/time                 (capacity,) float64 (s); NaN until that frame is complete
    /frames/<block>/<var>        attrs: center ("node" | "cell"), components (stored: 1, 3, 9),
                                 symmetric (1 for a symmetric tensor stored as 9), shape (of a
                                 frame)
    /frames/<block>/<var>/<k>    (rows,) or (rows, c): frame k (global index, 6 digits)

Crash safety (a run killed at any moment, SIGKILL included). HDF5 does not journal: a file whose
metadata (object headers, B-trees, heaps) is being rewritten when the process dies can be left
unreadable. So the metadata is never rewritten while frames are written:

* A *segment* file is built complete under a temporary name, with every frame dataset of its
  ``capacity`` frames preallocated (contiguous layout, allocation at creation, no fill), closed,
  and renamed into place (atomic). After that, writing frame ``k`` only writes raw bytes into
  space that was already allocated; the file's metadata bytes do not change (the unit tests check
  this byte by byte), so the file is consistent at every instant.
* The superblock is version 0 (``libver="earliest"``), whose consistency flags are not enforced:
  after a kill any HDF5 reader opens the file normally. (SWMR was considered and rejected: it needs
  superblock v3, whose flags make a normal open fail after a kill until ``h5clear -s``, ParaView
  included; and frames stored as slabs of one growing dataset are read whole by ParaView's Xdmf3
  reader for every time step, hyperslab or not.)
* Per frame: data datasets, ``flush``, then ``time[k]``, ``flush`` (and fsync with
  ``fsync=True``). Only then are the XDMF files rewritten (temporary file, fsync, ``os.replace``)
  with frame ``k`` added, ``fields.xdmf`` first (fsync'ed with ``fsync=True``), then each
  ``fields.<block>.xdmf`` (not fsync'ed until ``close``). An XDMF lists completed frames only;
  ``time`` marks them in the HDF5 too.
* Frame 0 .. capacity-1 live in ``fields.h5`` (with the mesh); if a run writes more frames than
  ``expected_frames``, further segments ``fields-001.h5``, ``fields-002.h5``, ... are made the same
  way. Pass ``expected_frames`` to keep everything in one file.
* The writer opens the file without an HDF5 file lock, so ParaView or h5py may read it while the
  run goes on (the metadata they read does not change).
* ``close`` trims the last segment to the frames written: the segment is built anew beside the
  old one (its first frames copied; fsync'ed with ``fsync=True``) and renamed in, so a finished or
  stopped run's files hold exactly the frames the XDMF lists, ``time`` without NaN. A writer
  reopened at a checkpoint (``resume_frames``) gives a trimmed segment its planned capacity back
  the same way. Only a killed writer leaves unwritten frames behind (their ``time`` NaN), which
  :func:`read_fields` and the XDMF skip.

Cost: creating a segment is ~0.1 ms per dataset (capacity x variables); a frame costs the raw
writes plus two HDF5 flushes and 1 + (blocks) small XDMF rewrites (``fields.xdmf`` grows ~0.4 kB
per block and variable per frame and is rewritten whole each frame; the per-block files together
as much again).

This module is the writer; the blocks and names are in :mod:`arlequin.results.field_blocks`, the
XDMF text in :mod:`arlequin.results.xdmf` and the reader in :mod:`arlequin.results.fields_read`
(all importable from here, as before).
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from arlequin.results.field_blocks import (
    _RESERVED_ATTRS,
    DEFAULT_CAPACITY,
    FIELDS_FORMAT,
    H5_NAME,
    MAX_CAPACITY,
    SYM_TO_FULL,
    XDMF_NAME,
    Block,
    _open_ro,
    _open_rw,
    frame_key,
    part_xdmf_name,
    segment_name,
    symmetric_to_full,
)
from arlequin.results.fields_read import BlockSeries, FieldSeries, read_fields
from arlequin.results.summary import TMP_PREFIX, atomic_write_bytes, fsync_path
from arlequin.results.tables import output_error
from arlequin.results.xdmf import XDMF_HEAD, XDMF_TAIL, collection_xml, frame_xml, mesh_xml

__all__ = [
    "DEFAULT_CAPACITY",
    "FIELDS_FORMAT",
    "H5_NAME",
    "MAX_CAPACITY",
    "SYM_TO_FULL",
    "XDMF_NAME",
    "Block",
    "BlockSeries",
    "FieldSeries",
    "FieldWriter",
    "frame_key",
    "part_xdmf_name",
    "read_fields",
    "segment_name",
    "symmetric_to_full",
]



def _dcpl_preallocated(fill_nan: bool = False) -> h5py.h5p.PropDCID:
    """Contiguous dataset allocated at creation: later writes touch raw data only."""
    p = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    p.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    if fill_nan:
        p.set_fill_value(np.array(np.nan, dtype=np.float64))
        p.set_fill_time(h5py.h5d.FILL_TIME_ALLOC)
    else:  # no fill: creating a segment costs no data writes (and the file stays sparse)
        p.set_fill_time(h5py.h5d.FILL_TIME_NEVER)
    return p


def _metadata_text(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value, default=str, sort_keys=True)


def _create_segment(
    final: Path,
    blocks: list[Block],
    segment: int,
    first: int,
    capacity: int,
    run_id: str,
    dtype: np.dtype,
    metadata: Mapping[str, str] | None,
    *,
    planned: int | None = None,
    source: h5py.File | None = None,
    keep: int = 0,
    fsync: bool = False,
) -> None:
    """Build segment ``segment`` complete under a temporary name, then rename it to ``final``.

    ``planned`` (default ``capacity``) is the capacity the writer gives this segment while a run
    goes on (``planned_capacity``; ``capacity`` is the frames the file holds). With ``source``
    (an open earlier version of the segment) its root attributes, mesh, and first ``keep`` frames
    and times are copied: how :meth:`FieldWriter.close` trims a segment to the frames written and
    a resumed writer gives a trimmed one its capacity back. ``fsync``: the new file reaches the
    disk before the rename (it replaces one that holds frames)."""
    tmp = final.with_name(f"{TMP_PREFIX}{final.name}.{uuid.uuid4().hex[:8]}")
    try:
        with h5py.File(tmp, "w", libver="earliest", track_order=False) as f:
            if source is not None:
                for key, value in source.attrs.items():
                    f.attrs[key] = value
                if "mesh" in source:
                    source.copy(source["mesh"], f, "mesh")
            else:
                f.attrs["fields_format"] = FIELDS_FORMAT
                f.attrs["run_id"] = run_id
                if metadata is not None:
                    for key, value in metadata.items():
                        f.attrs[key] = _metadata_text(value)
                    for b in blocks:
                        g = f.create_group(f"mesh/{b.name}")
                        g.attrs["kind"] = b.kind
                        g.create_dataset("points", data=b.points)
                        g.create_dataset("connectivity", data=b.connectivity())
            fr = f.create_group("frames")
            fr.attrs.update({"segment": segment, "first_frame": first, "capacity": capacity,
                             "run_id": run_id, "planned_capacity": capacity if planned is None else planned})
            time = fr.create_dataset(
                "time", shape=(capacity,), dtype=np.float64, dcpl=_dcpl_preallocated(fill_nan=True)
            )
            if keep:
                time[:keep] = source["frames/time"][:keep]
            for b in blocks:
                for var, (center, c) in b.variables.items():
                    g = fr.create_group(f"{b.name}/{var}")
                    g.attrs["center"] = center
                    g.attrs["components"] = 9 if c == 6 else c
                    g.attrs["symmetric"] = int(c == 6)
                    shape = b.stored_shape(var)
                    g.attrs["shape"] = shape  # of a frame, also where the segment holds none
                    for k in range(first, first + capacity):
                        ds = g.create_dataset(
                            frame_key(k), shape=shape, dtype=dtype, dcpl=_dcpl_preallocated()
                        )
                        if k < first + keep:
                            ds.write_direct(np.ascontiguousarray(
                                source[f"frames/{b.name}/{var}/{frame_key(k)}"][()], dtype=dtype))
            if fsync:
                f.flush()
                os.fsync(f.id.get_vfd_handle())
        os.replace(tmp, final)
        if fsync:
            fsync_path(final.parent)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise


@dataclass
class _Segment:
    index: int
    first: int
    capacity: int
    path: Path
    file: h5py.File
    time: h5py.Dataset


class FieldWriter:
    """Incremental, crash-safe writer of ``fields.h5`` + ``fields.xdmf`` (see module doc).

    Parameters
    ----------
    out_dir : output directory (created). Existing ``fields*.h5`` / ``fields*.xdmf`` are replaced.
    blocks : the mesh blocks and their variables.
    metadata : stored as string attributes of the HDF5 root (deck text, settings JSON, version).
        Non-string values are stored as JSON.
    expected_frames : frames the run will write; sizes the first segment so that they all go
        into ``fields.h5`` (more are still accepted, in further segment files).
    dtype : storage type of the variables (float64; float32 halves the file).
    fsync : fsync the HDF5 file and the XDMF files at each frame (durability against a power
        cut; a killed process loses nothing already flushed either way).
    """

    def __init__(
        self,
        out_dir: Path,
        blocks: list[Block],
        metadata: dict[str, str],
        *,
        expected_frames: int | None = None,
        dtype: np.dtype | type = np.float64,
        fsync: bool = True,
        resume_frames: int | None = None,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.blocks = list(blocks)
        names = [b.name for b in self.blocks]
        if not self.blocks:
            raise ValueError("FieldWriter needs at least one block")
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate block names {names}")
        self.metadata = {str(k): _metadata_text(v) for k, v in dict(metadata).items()}
        bad = _RESERVED_ATTRS.intersection(self.metadata)
        if bad:
            raise ValueError(f"metadata keys {sorted(bad)} are reserved")
        self.dtype = np.dtype(dtype)
        if self.dtype not in (np.dtype(np.float64), np.dtype(np.float32)):
            raise ValueError("dtype must be float64 or float32")
        if expected_frames is not None and expected_frames < 1:
            raise ValueError("expected_frames must be >= 1")
        self._base_capacity = min(int(expected_frames or DEFAULT_CAPACITY), MAX_CAPACITY)
        self.fsync = bool(fsync)
        self.run_id = uuid.uuid4().hex
        self._segments: list[_Segment] = []
        self._times: list[float] = []
        # Encoded <Grid> elements of the completed frames, per block (appended, never redone).
        self._frames_xml: dict[str, bytearray] = {b.name: bytearray() for b in self.blocks}
        self._static_xml = {b.name: self._mesh_xml(b) for b in self.blocks}
        self._closed = False

        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            if resume_frames is not None:
                try:
                    self._resume(int(resume_frames))
                except BaseException:
                    self.close()
                    raise
                return
            # 1. XDMFs with no frame first: an old one must never point into the files replaced
            # now (the block XDMFs of an earlier run's other blocks are removed).
            self._write_xdmf()
            ours = {part_xdmf_name(b.name) for b in self.blocks}
            for p in self.out_dir.glob("fields.*.xdmf"):
                if p.name not in ours:
                    p.unlink()
            # 2. Leftovers of an earlier run: extra segments, temporary files of a killed writer.
            for p in self.out_dir.glob("fields-[0-9][0-9][0-9]*.h5"):
                p.unlink()
            for p in self.out_dir.glob(TMP_PREFIX + "fields*"):
                p.unlink()
            # 3. Segment 0 (mesh, metadata, first frames), built aside and renamed in.
            self._open_segment(0)
        except OSError as err:
            raise output_error(self.out_dir / H5_NAME, err) from err

    def _resume(self, k: int) -> None:
        """Reopen the files of an earlier run of the same blocks with its first ``k`` frames (a
        checkpoint's count): later frames are unmarked (``time`` NaN, dropped from the XDMF) and
        later segments removed, so the frames written from here land where the run would have put
        them; a segment trimmed by :meth:`close` is rebuilt with its capacity. ValueError, before
        any file is changed, if the files do not hold ``k`` complete frames of these blocks."""
        for p in self.out_dir.glob(TMP_PREFIX + "fields*"):
            p.unlink()
        with _open_ro(self.out_dir / H5_NAME) as f:
            self.run_id = str(f.attrs["run_id"])
            names = sorted(f["mesh"])
            fr = f["frames"]
            self._base_capacity = int(fr.attrs.get("planned_capacity", fr.attrs["capacity"]))
        if names != sorted(b.name for b in self.blocks):
            raise ValueError(f"{self.out_dir / H5_NAME} holds the blocks {names}, the model has "
                             f"{sorted(b.name for b in self.blocks)}")
        kept: list[tuple[int, int, int, Path]] = []  # (index, first, capacity, path)
        drop: list[Path] = []
        index = 0
        while (self.out_dir / segment_name(index)).exists():
            path = self.out_dir / segment_name(index)
            with _open_ro(path) as f:
                fr = f["frames"]
                first, run_id = int(fr.attrs["first_frame"]), str(fr.attrs["run_id"])
                capacity = int(fr.attrs["capacity"])
                if index > 0 and (first >= k or run_id != self.run_id):
                    drop.append(path)  # frames after the checkpoint only (or a stray file)
                else:
                    done = fr["time"][: max(0, min(k - first, capacity))]
                    if not np.all(np.isfinite(done)):
                        raise ValueError(f"{path} lacks frames written before the checkpoint ({k} frames)")
                    for j, time in enumerate(done.tolist()):
                        for b in self.blocks:
                            self._frames_xml[b.name] += self._frame_xml(b, first + j, time, path.name).encode()
                        self._times.append(time)
                    kept.append((index, first, capacity, path))
            index += 1
        if len(self._times) != k:
            raise ValueError(f"{self.out_dir} lacks frames written before the checkpoint: it holds "
                             f"{len(self._times)} frames, the checkpoint {k}")
        # The XDMF first (frames 0..k-1, all in the files as they are and as they will be), then
        # the files: a kill at any point leaves the XDMF pointing at complete frames only.
        self._write_xdmf()
        for path in drop:
            path.unlink()
        index, first, capacity, path = kept[-1]
        planned = self._capacity(index)
        if capacity != planned and k - first < planned:  # trimmed by close(): room again
            with _open_ro(path) as source:
                _create_segment(path, self.blocks, index, first, planned, self.run_id, self.dtype,
                                None, source=source, keep=k - first, fsync=self.fsync)
        f = _open_rw(path)
        seg = _Segment(index, first, int(f["frames"].attrs["capacity"]), path, f, f["frames/time"])
        if k - first < seg.capacity and np.isfinite(seg.time[k - first:]).any():
            seg.time[k - first:] = np.nan  # frames written after the checkpoint
            f.flush()
        self._segments = [_Segment(i, fi, c, pa, None, None) for i, fi, c, pa in kept[:-1]] + [seg]

    # -- segments ----------------------------------------------------------------------------
    def _capacity(self, segment: int) -> int:
        """Frames of segment ``segment``: the base, then doubling (bounded) for the overflow."""
        if segment == 0:
            return self._base_capacity
        return min(self._base_capacity * 2**segment, MAX_CAPACITY)

    def _open_segment(self, index: int) -> _Segment:
        first = 0 if index == 0 else self._segments[-1].first + self._segments[-1].capacity
        capacity = self._capacity(index)
        path = self.out_dir / segment_name(index)
        _create_segment(
            path,
            self.blocks,
            index,
            first,
            capacity,
            self.run_id,
            self.dtype,
            self.metadata if index == 0 else None,
        )
        if self._segments:  # frames go to the newest segment only
            self._segments[-1].file.close()
        f = _open_rw(path)
        seg = _Segment(index, first, capacity, path, f, f["frames/time"])
        self._segments.append(seg)
        return seg

    def _segment_for(self, k: int) -> _Segment:
        seg = self._segments[-1]
        if k >= seg.first + seg.capacity:
            seg = self._open_segment(seg.index + 1)
        return seg

    # -- XDMF --------------------------------------------------------------------------------
    @staticmethod
    def _mesh_xml(b: Block) -> str:
        return mesh_xml(b)

    def _frame_xml(self, b: Block, k: int, time: float, h5name: str) -> str:
        return frame_xml(b, k, time, h5name, self._static_xml[b.name], self.dtype.itemsize)

    def _collection_xml(self, b: Block, new: Mapping[str, bytes] | None) -> list[bytes]:
        """One block's temporal collection: the completed frames plus ``new[b.name]``."""
        return collection_xml(b, self._frames_xml[b.name], None if new is None else new[b.name])

    def _write_xdmf(self, new: Mapping[str, bytes] | None = None) -> None:
        """Rewrite ``fields.xdmf`` (every block), then each ``fields.<block>.xdmf``, with the
        completed frames plus ``new`` (one <Grid> per block)."""
        head, tail = XDMF_HEAD, XDMF_TAIL
        out = [head]
        for b in self.blocks:
            out += self._collection_xml(b, new)
        out.append(tail)
        atomic_write_bytes(self.out_dir / XDMF_NAME, b"".join(out), fsync=self.fsync)
        # Not fsync'ed per frame (5 ms an fsync: it would triple a frame's cost); atomic against a
        # killed process all the same, and fsync'ed once by close(). fields.xdmf is the durable one.
        for b in self.blocks:
            data = b"".join([head, *self._collection_xml(b, new), tail])
            atomic_write_bytes(self.out_dir / part_xdmf_name(b.name), data, fsync=False)

    # -- frames ------------------------------------------------------------------------------
    def _check_frame(
        self, data: Mapping[str, Mapping[str, np.ndarray]]
    ) -> list[tuple[Block, str, np.ndarray]]:
        """Validate and convert one frame before anything is written."""
        known = {b.name for b in self.blocks}
        extra = set(data) - known
        if extra:
            raise ValueError(f"unknown blocks {sorted(extra)}")
        out = []
        for b in self.blocks:
            if not b.variables:
                continue
            if b.name not in data:
                raise ValueError(f"frame lacks block {b.name!r}")
            vals = data[b.name]
            missing = set(b.variables) - set(vals)
            unknown = set(vals) - set(b.variables)
            if missing or unknown:
                raise ValueError(
                    f"block {b.name}: missing {sorted(missing)}, "
                    f"unknown {sorted(unknown)} variables"
                )
            for var in b.variables:
                shape = b.shape(var)
                a = np.asarray(vals[var])
                if a.shape != shape and not (len(shape) == 1 and a.shape == (shape[0], 1)):
                    raise ValueError(f"{b.name}/{var}: shape {a.shape}, expected {shape}")
                a = a.reshape(shape)
                if shape[1:] == (6,):  # a symmetric tensor, stored whole (module docstring)
                    a = symmetric_to_full(a)
                out.append((b, var, np.ascontiguousarray(a, dtype=self.dtype)))
        return out

    def write_frame(self, time: float, data: dict[str, dict[str, np.ndarray]]) -> None:
        """Write one frame at simulated ``time`` (s); ``data[block][var]`` as declared.

        When this returns, the frame is in the HDF5 file (flushed to the OS, fsync'ed with
        ``fsync=True``) and listed in the XDMF. Times must increase strictly.
        """
        if self._closed:
            raise RuntimeError("FieldWriter is closed")
        time = float(time)
        if not np.isfinite(time):
            raise ValueError("frame time must be finite")
        if self._times and not time > self._times[-1]:
            raise ValueError(f"frame time {time!r} does not follow {self._times[-1]!r}")
        arrays = self._check_frame(data)
        k = len(self._times)
        path = self.out_dir / H5_NAME
        try:
            seg = self._segment_for(k)
            path = seg.path
            f = seg.file
            key = frame_key(k)
            for b, var, a in arrays:
                f[f"frames/{b.name}/{var}/{key}"].write_direct(a)
            f.flush()  # the data reach the OS before the mark that says they are complete
            seg.time[k - seg.first] = time
            f.flush()
            if self.fsync:
                os.fsync(f.id.get_vfd_handle())
            grids = {b.name: self._frame_xml(b, k, time, seg.path.name).encode() for b in self.blocks}
            path = self.xdmf_path
            self._write_xdmf(grids)
        except OSError as err:  # a read-only folder, a full disk, a file-size limit
            raise output_error(path, err) from err
        for name, grid in grids.items():  # only once the XDMF lists the frame
            self._frames_xml[name] += grid
        self._times.append(time)

    @property
    def frames_written(self) -> int:
        """Frames completely written (in the HDF5 file and listed in the XDMF)."""
        return len(self._times)

    @property
    def times(self) -> np.ndarray:
        return np.array(self._times, dtype=np.float64)

    @property
    def h5_path(self) -> Path:
        return self.out_dir / H5_NAME

    @property
    def xdmf_path(self) -> Path:
        return self.out_dir / XDMF_NAME

    def part_xdmf_path(self, block: str) -> Path:
        """The XDMF of block ``block`` alone (what meshio's ``TimeSeriesReader`` reads)."""
        return self.out_dir / part_xdmf_name(block)

    def close(self) -> None:
        """Close the HDF5 files (idempotent), the last segment trimmed to the frames written:
        every dataset then holds exactly the frames the XDMF lists (``time`` has no NaN, no frame
        dataset is left unwritten). The trim builds the segment anew beside the old one and
        renames it in (a copy of that segment's frames; nothing when the run filled it), so the
        files stay readable whatever happens meanwhile. With ``fsync=True`` the per-block XDMFs
        are fsync'ed now."""
        if self._closed:
            return
        self._closed = True
        for seg in self._segments:
            if seg.file is not None:
                seg.file.close()
        if self._segments:
            seg = self._segments[-1]
            held = len(self._times) - seg.first
            if held < seg.capacity:
                try:
                    with _open_ro(seg.path) as source:
                        _create_segment(seg.path, self.blocks, seg.index, seg.first, held, self.run_id,
                                        self.dtype, None, planned=self._capacity(seg.index),
                                        source=source, keep=held, fsync=self.fsync)
                except OSError as err:  # the untrimmed segment is still whole and readable
                    raise output_error(seg.path, err) from err
        if self.fsync:
            for b in self.blocks:
                fsync_path(self.part_xdmf_path(b.name))
            fsync_path(self.out_dir)

    def __enter__(self) -> FieldWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
