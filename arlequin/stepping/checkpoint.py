"""Checkpoints of a run between two steps, and what the time loop does between steps.

A checkpoint is the whole state of a run at the top of step n (before the sample of t^n): every
:class:`arlequin.model.state.ZoneState` array, each physics' history
(:meth:`arlequin.model.zone.ZonePhysics.state_arrays`), the couplings' last multipliers, the
contacts, the stepper's sums and work buffers and its clock (the steps dt^{n-1/2}, dt^{n+1/2},
the time of the last step change, the last step planned), the recorder's history and schedules,
and the step n. A run restored from it and stepped on gives the same bits as the run that wrote it:
the arithmetic after step n reads nothing else.

File: ``checkpoint-<step, 9 digits>.npz`` in the output folder, numpy's uncompressed zip of
``.npy`` arrays, keys ``zone/<part>/<array>``, ``coupling/<name>/..``, ``contact/<name>/..``,
``guard/<i>/..``,
``stepper/..``, ``recorder/..``, and ``meta`` (a JSON text: format, version, deck sha256,
overrides, step, time, restarts). Why npz and not HDF5: a checkpoint is written whole and read
whole, never appended to, so HDF5's layout buys nothing; npz is numpy's own format (no library
state, float64 bits kept exactly, read with ``allow_pickle=False`` so a file runs no code), and
written uncompressed into a temporary file it costs one sequential write. The write is atomic:
temporary file in the same folder, flush, fsync, ``os.replace``, fsync of the folder; then the
older checkpoints are removed. A run killed at any instant leaves the previous checkpoint or the
new one, never a torn file.

:class:`RunControl` is the one object the loop of :func:`arlequin.stepping.solver.run` asks
between steps: ``due`` is the next step at which it must act (a checkpoint is due, or a stop was
requested by a signal handler, which sets ``due = 0``), so the loop pays one integer comparison
per step.
"""

from __future__ import annotations

import json
import math
import os
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np

from arlequin.results.summary import fsync_path

CHECKPOINT_FORMAT = "arlequin-checkpoint/1"
PREFIX = "checkpoint-"
SUFFIX = ".npz"
#: ``RunControl.due`` when nothing is scheduled
NEVER = 2**62
#: prefix of a checkpoint being written (removed on the next start)
TMP_PREFIX = ".tmp-checkpoint-"


class CheckpointError(ValueError):
    """A checkpoint that cannot resume this run: none, unreadable, or another deck's."""


# ---------------------------------------------------------------------------- state
def snapshot(step: int, stepper, observer) -> dict[str, np.ndarray]:
    """Every array of the run's state at the top of ``step`` (see the module docstring)."""
    model = stepper.model
    out: dict[str, np.ndarray] = {"step": np.array(step, dtype=np.int64)}
    if model.decomposition is not None:  # what a restart needs to cut the same pieces
        out.update({f"cut/{k}": a for k, a in model.decomposition.cut_arrays(model).items()})
    for z in model.zones:
        out.update({f"zone/{z.name}/{k}": a for k, a in z.state_arrays().items()})
    for c in model.couplings:
        out.update({f"coupling/{c.name}/{k}": a for k, a in c.operator.state_arrays().items()})
    for c in model.contacts:
        out.update({f"contact/{c.name}/{k}": a for k, a in c.state_arrays().items()})
    for i, g in enumerate(model.guards):
        out.update({f"guard/{i}/{k}": a for k, a in g.state_arrays().items()})
    out.update({f"stepper/{k}": a for k, a in stepper.state_arrays().items()})
    out.update({f"recorder/{k}": a for k, a in observer.state_arrays().items()})
    return out


def _part(arrays: dict, prefix: str) -> dict:
    n = len(prefix)
    return {k[n:]: a for k, a in arrays.items() if k.startswith(prefix)}


def restore(arrays: dict[str, np.ndarray], stepper, observer) -> int:
    """Load a :func:`snapshot` into the run's objects (in place of ``stepper.start()``); return
    its step. CheckpointError when the arrays do not fit the model."""
    model = stepper.model
    try:
        if model.decomposition is not None:  # the pieces of the checkpoint, before their arrays
            model.decomposition.load_cut(model, _part(arrays, "cut/"))
        for z in model.zones:
            z.load_state_arrays(_part(arrays, f"zone/{z.name}/"))
        for c in model.couplings:
            c.operator.load_state_arrays(_part(arrays, f"coupling/{c.name}/"))
        for c in model.contacts:
            c.load_state_arrays(_part(arrays, f"contact/{c.name}/"))
        for i, g in enumerate(model.guards):
            g.load_state_arrays(_part(arrays, f"guard/{i}/"), model.warnings)
        stepper.load_state_arrays(_part(arrays, "stepper/"))
        observer.load_state_arrays(_part(arrays, "recorder/"))
    except (KeyError, ValueError) as err:
        raise CheckpointError(f"the checkpoint does not fit the model: {err}") from err
    return int(arrays["step"])


# ---------------------------------------------------------------------------- files
def checkpoint_name(step: int) -> str:
    return f"{PREFIX}{step:09d}{SUFFIX}"


def checkpoints(out_dir: Path) -> list[Path]:
    """The checkpoints in ``out_dir``, oldest first."""
    return sorted(Path(out_dir).glob(f"{PREFIX}[0-9]*{SUFFIX}"))


def newest_checkpoint(out_dir: Path) -> Path:
    """The newest checkpoint in ``out_dir``; CheckpointError when there is none."""
    found = checkpoints(out_dir)
    if not found:
        raise CheckpointError(f"{out_dir} holds no checkpoint ({PREFIX}*{SUFFIX}) to restart from; "
                              "set output.checkpoint.every to write them")
    return found[-1]


def write_checkpoint(out_dir: Path, arrays: dict[str, np.ndarray], meta: dict, prune: bool = True) -> Path:
    """Write ``arrays`` and ``meta`` atomically as the checkpoint of ``arrays["step"]``, then
    remove the older ones (unless not ``prune``: :func:`prune_checkpoints` does it later); return
    its path. OSError (from the file system) on failure, with the temporary file removed."""
    out_dir = Path(out_dir)
    final = out_dir / checkpoint_name(int(arrays["step"]))
    tmp = out_dir / f"{TMP_PREFIX}{uuid.uuid4().hex[:8]}{SUFFIX}"
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta, sort_keys=True)), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
    fsync_path(out_dir)  # the rename itself reaches the disk
    if prune:
        prune_checkpoints(out_dir, int(arrays["step"]))
    return final


def prune_checkpoints(out_dir: Path, step: int) -> None:
    """Remove the checkpoints in ``out_dir`` other than that of ``step``."""
    final = Path(out_dir) / checkpoint_name(step)
    for old in checkpoints(out_dir):
        if old != final:
            old.unlink(missing_ok=True)


def read_checkpoint(path: Path, identity: dict) -> tuple[dict, dict[str, np.ndarray]]:
    """(meta, arrays) of the checkpoint ``path``; CheckpointError when it is unreadable or was
    written by a run whose ``identity`` (format, version, deck sha256, overrides) differs."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta")))
    except (OSError, ValueError, KeyError) as err:
        raise CheckpointError(f"{path} is not a readable checkpoint: {err}") from err
    for key, want in identity.items():
        have = meta.get(key)
        if have != want:
            raise CheckpointError(f"{path} was written by another run: its {key} is {have!r}, "
                                  f"this run's {want!r}")
    return meta, arrays


def clear_temporaries(out_dir: Path) -> None:
    """Remove the temporary files of a checkpoint write that a kill interrupted."""
    for p in Path(out_dir).glob(f"{TMP_PREFIX}*"):
        p.unlink(missing_ok=True)


# ---------------------------------------------------------------------------- the loop's control
class RunControl:
    """What the time loop does between steps: start or resume, checkpoints, stop requests.

    Parameters
    ----------
    dt : the step (s) until :meth:`begin` hands the stepper's clock (its steps may change; then
    :meth:`retime`).  n_steps : the run's steps.
    every : simulated time (s) between checkpoints (0: none but the one a stop writes).
    write : ``write(step, stepper, observer)`` writes a checkpoint (None: no checkpoint at all).
    resume : the arrays of a checkpoint to start from (None: start at t = 0).

    Attributes
    ----------
    due : int
        The next step at which :meth:`act` must run; the loop compares it with the step.
    stopped : str or None
        Why the run was asked to stop ("SIGINT", "SIGTERM"), None while it goes on.
    """

    def __init__(self, dt: float = 1.0, n_steps: int = 0, every: float = 0.0,
                 write: Callable | None = None, resume: dict | None = None):
        self.dt = float(dt)
        self.n_steps = int(n_steps)
        self.every = float(every) if write is not None else 0.0
        self.write = write
        self.resume = resume
        self.stopped: str | None = None
        #: a stop asked but not yet acted on; with ``deferred`` (a decomposed run) the ranks
        #: agree on it at the top of a step (arlequin/parallel), else it stops at once
        self.requested: str | None = None
        self.deferred = False
        self.last_step: int | None = None
        self._next_time = self.every
        self._clock = None
        self.due = self._schedule(0)

    def _grid(self) -> tuple[int, float, float]:
        """(origin step, its time (s), the step (s)) of the current step size."""
        c = self._clock
        return (0, 0.0, self.dt) if c is None else (c.origin, c.t_origin, c.dt)

    def _first_at(self, step: int) -> int:
        """The first step at or after ``step`` whose time reaches the next checkpoint time."""
        origin, t0, dt = self._grid()
        return max(step, origin + math.ceil((self._next_time - t0) / dt - 1e-6))

    def _schedule(self, step: int) -> int:
        """The first checkpoint step after ``step`` on the grid k * every (never, without one)."""
        if self.every <= 0.0:
            return NEVER
        origin, t0, dt = self._grid()
        t = t0 + (step - origin) * dt
        while self._next_time <= t + 1e-6 * dt:  # k * every: no drift by a part of a step
            self._next_time += self.every
        return self._first_at(step + 1)

    def retime(self, step: int, clock) -> None:
        """The step size changed at ``step`` (``clock``: the stepper's): the next checkpoint time
        falls on another step (a stop request stays due)."""
        self._clock = clock
        if self.every > 0.0 and self.stopped is None:
            self.due = self._first_at(step)

    def begin(self, stepper, observer) -> int:
        """The first step of the loop: 0 after ``stepper.start()``, or the checkpoint's step."""
        self._clock = stepper.clock
        if self.resume is None:
            stepper.start()
            return 0
        step = restore(self.resume, stepper, observer)
        self.resume = None
        if self.stopped is None:
            self.due = self._schedule(step)
        return step

    def request_stop(self, reason: str) -> None:
        """Ask the loop to stop before the next step (safe to call from a signal handler)."""
        self.requested = reason
        if self.deferred:
            return
        self.stopped = reason
        self.due = 0

    def act(self, step: int, stepper, observer) -> bool:
        """At the top of ``step``: write the checkpoint that is due (or that a stop needs);
        True when the loop must stop."""
        self.last_step = step
        if self.write is not None:
            self.write(step, stepper, observer)
        if self.stopped is not None:
            return True
        self.due = self._schedule(step)
        return False
