"""One sweep at a time per output folder: the lock file ``sweep.lock``.

:class:`SweepLock` holds an exclusive ``flock`` on ``sweep.lock`` (the kernel drops it when the
holder dies) and records the holder's pid, process start time, host and date in it. A second
sweep on the folder raises :class:`SweepLocked`; a lock left by a dead process is taken over
(where ``flock`` is unavailable, the recorded pid and start time decide).
"""

from __future__ import annotations

import json
import os
import socket
import time
from pathlib import Path


class SweepLocked(RuntimeError):
    """Another live sweep holds the output folder (``holder``: its lock file's record)."""

    def __init__(self, path: Path, holder: dict):
        self.path, self.holder = path, holder
        who = (f"pid {holder.get('pid')} on {holder.get('host')}, started {holder.get('started')}"
               if holder.get("pid") else "starting")
        super().__init__(f"{path.parent} is in use by another sweep ({who}; lock file {path}): "
                         "wait for it to end or give another --output")


def _process_start(pid: int) -> str | None:
    """Start time of process ``pid`` (clock ticks since boot, /proc/<pid>/stat field 22), or None."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _alive(holder: dict) -> bool:
    """Is the process that wrote ``holder`` still running (same pid, same start time)?
    A lock of another host cannot be checked and counts as alive."""
    if holder.get("host") != socket.gethostname():
        return True
    pid = holder.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    start = _process_start(pid)
    if start is None:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return holder.get("start") is None  # no /proc: the pid alone
    return start == holder.get("start")


class SweepLock:
    """``sweep.lock`` in a sweep folder, held while the sweep runs (a context manager).

    The file holds the holder's pid, its start time (so that a recycled pid is not taken for the
    holder), host and start date. Mutual exclusion is an exclusive ``flock`` on the file, which
    the kernel drops when the holder dies whatever kills it; where the file system has no
    ``flock``, a lock whose process is gone (by pid and start time) is taken over. A second
    sweep raises :class:`SweepLocked`.
    """

    NAME = "sweep.lock"

    def __init__(self, folder):
        self.path = Path(folder) / self.NAME
        self._fd = None

    def _record(self) -> dict:
        pid = os.getpid()
        return {"pid": pid, "start": _process_start(pid), "host": socket.gethostname(),
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}

    def holder(self) -> dict:
        """The record in the lock file ({} if none or unreadable)."""
        try:
            data = json.loads(self.path.read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def acquire(self) -> SweepLock:
        import fcntl

        self.path.parent.mkdir(parents=True, exist_ok=True)
        for _ in range(20):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise SweepLocked(self.path, self.holder()) from None
            except OSError:  # no flock on this file system: the pid and start time decide
                holder = self.holder()
                if holder and holder.get("pid") != os.getpid() and _alive(holder):
                    os.close(fd)
                    raise SweepLocked(self.path, holder) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the previous holder removed the file after we opened it: again
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, json.dumps(self._record()).encode())
            os.fsync(fd)
            self._fd = fd
            return self
        raise SweepLocked(self.path, self.holder())  # pragma: no cover - 20 lost races

    def release(self) -> None:
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)  # before the unlock: a waiter then sees a new file
        finally:
            os.close(self._fd)  # drops the flock
            self._fd = None

    def __enter__(self) -> SweepLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


# ----------------------------------------------------------------------------- the sweep
