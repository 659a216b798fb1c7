"""``summary.json`` and the atomic-replace helper shared by the result writers.

A file written with :func:`atomic_write_text` is either the old version or the new one, never a
mix or a truncated file: the text goes to a temporary file in the same directory, is flushed and
fsync'ed, and then ``os.replace`` swaps it in (an atomic rename on POSIX and Windows). The
directory is fsync'ed too (POSIX), so the rename itself survives a power cut. The file gets the
mode of the user's umask (0644 under 022), as every other result file does.
"""

from __future__ import annotations

import dataclasses
import datetime
import enum
import json
import math
import os
import secrets
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np

#: Prefix of the temporary files made by :func:`atomic_write_text` (a killed writer may leave one).
TMP_PREFIX = ".arlequin-tmp-"


def fsync_path(path: Path) -> None:
    """fsync a file, or a directory so that a rename inside it is durable (no-op where
    unsupported)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # Windows cannot open directories; the rename is still atomic there
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _create_temporary(path: Path) -> tuple[int, Path]:
    """(fd, name) of a new, empty temporary file beside ``path``, opened for writing.

    Created with mode 0666 less the process's umask, like any file ``open`` creates (so the
    result gets the mode every other result file gets, 0644 under a 022 umask): not with
    ``tempfile.mkstemp``, whose 0600 would survive the rename.
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
    for _ in range(100):
        tmp = path.with_name(f"{TMP_PREFIX}{path.name}.{secrets.token_hex(4)}")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:  # another writer's name: draw again
            continue
    raise FileExistsError(f"no free temporary name beside {path}")


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, fsync: bool = True) -> None:
    """Replace ``path`` by ``data`` atomically (temporary file + fsync + ``os.replace``).

    A reader sees the old content or the new one, whatever happens to this process meanwhile.
    ``fsync=False`` keeps the atomicity against a killed process but not against a power cut.
    """
    path = Path(path)
    fd, tmp = _create_temporary(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    if fsync:
        fsync_path(path.parent)


def atomic_write_text(path: str | os.PathLike, text: str, *, fsync: bool = True) -> None:
    """UTF-8 text version of :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"), fsync=fsync)


def to_jsonable(obj: Any) -> Any:
    """Convert ``obj`` to plain JSON types.

    numpy scalars -> Python numbers, arrays -> nested lists, tuples/sets -> lists (sets sorted
    when possible), mappings -> dicts with ``str`` keys, paths -> ``str``, enums -> their value,
    dates -> ISO 8601, dataclasses and pydantic models -> dicts. Non-finite floats (NaN, inf)
    become ``null``: strict JSON has no literal for them.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.ndarray):
        return [to_jsonable(x) for x in obj.tolist()] if obj.ndim else to_jsonable(obj.item())
    if isinstance(obj, np.generic):  # complex, datetime64, ...
        return to_jsonable(obj.item())
    if isinstance(obj, Mapping):
        return {
            str(to_jsonable(k)) if not isinstance(k, str) else k: to_jsonable(v)
            for k, v in obj.items()
        }
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(x) for x in obj]
    if isinstance(obj, (set, frozenset)):
        items = [to_jsonable(x) for x in obj]
        try:
            return sorted(items)
        except TypeError:
            return items
    if isinstance(obj, PurePath):
        return str(obj)
    if isinstance(obj, enum.Enum):
        return to_jsonable(obj.value)
    if isinstance(obj, (datetime.datetime, datetime.date, datetime.time)):
        return obj.isoformat()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(dataclasses.asdict(obj))
    if hasattr(obj, "model_dump"):  # pydantic v2 model, without importing pydantic here
        return to_jsonable(obj.model_dump(mode="json"))
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    raise TypeError(f"summary: cannot convert {type(obj).__name__} to JSON")


def write_summary(path: str | os.PathLike, data: dict, *, fsync: bool = True) -> None:
    """Write ``data`` as JSON to ``path`` atomically (see :func:`atomic_write_text`).

    The data is converted (:func:`to_jsonable`) and serialised before the file is touched, so a
    conversion error leaves the previous ``summary.json`` in place.
    """
    text = json.dumps(to_jsonable(data), indent=2, ensure_ascii=False, allow_nan=False) + "\n"
    atomic_write_text(path, text, fsync=fsync)
