"""One writer per atlas: a lock file beside it, naming the run that holds it.

Why a file of our own rather than HDF5's locking: HDF5's lock would also block the readers
(``xarray.open_dataset`` takes a shared lock the writer's exclusive one refuses), and a run must
stay readable while it writes. ``ATLAS.lock`` is held with ``flock`` by the writing process for
the whole run; readers never look at it. The kernel drops an ``flock`` when its process dies,
however it dies, so a lock left by a killed run is told from a live one exactly: the file is
there, but nobody holds it, and the next run takes it over. The file's text (host, pid, start
time, command) is for the message that tells a second run who is writing.

On a file system without ``flock`` (some network mounts) the text decides: a lock of this host
whose process is gone is taken over; one of another host is refused, naming it, since its process
cannot be checked from here.
"""
from __future__ import annotations

import datetime
import errno
import json
import os
import socket
from pathlib import Path
from typing import Any

from rocksweep.atlas.errors import AtlasError

try:
    import fcntl
except ImportError:  # not POSIX: the text of the lock decides alone
    fcntl = None


class AtlasBusy(AtlasError):
    """Another run is writing the atlas."""


# Descriptors of the locks this process holds: a forked child closes them (atlas_files.in_child),
# so that a child left running by a killed master does not keep the atlas locked.
HELD: set[int] = set()


def lock_path(atlas: Path) -> Path:
    return atlas.with_name(atlas.name + ".lock")


def _describe(holder: dict[str, Any]) -> str:
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, started {holder.get('started', '?')}"
            + (f" ({holder['command']})" if holder.get("command") else ""))


def _read(fd: int) -> dict[str, Any]:
    os.lseek(fd, 0, os.SEEK_SET)
    raw = os.read(fd, 1 << 16)
    try:
        holder = json.loads(raw.decode("utf-8")) if raw.strip() else {}
    except (UnicodeDecodeError, json.JSONDecodeError):
        holder = {}
    return holder if isinstance(holder, dict) else {}


def _alive(pid: Any) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


class WriterLock:
    """The lock of one atlas, held from ``acquire`` to ``release``. ``taken_over`` describes the
    killed run whose lock was taken over, if any."""

    def __init__(self, atlas: Path, command: str = "") -> None:
        self.atlas = atlas
        self.path = lock_path(atlas)
        self.command = command
        self.fd: int | None = None
        self.taken_over: str | None = None

    def acquire(self) -> "WriterLock":
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                if not self._lock(fd):
                    holder = _read(fd)
                    raise AtlasBusy(f"{self.atlas} is being written by another run: {_describe(holder)}. "
                                    "Readers are not blocked; to write, wait for that run to end or stop it "
                                    "(Ctrl-C or kill; a killed run's lock is taken over by the next run)")
                # the holder before us may have removed the file after we opened it: lock the file
                # that is at the path, not an orphan
                if os.fstat(fd).st_ino != os.stat(self.path).st_ino:
                    os.close(fd)
                    continue
            except FileNotFoundError:
                os.close(fd)
                continue
            except BaseException:
                os.close(fd)
                raise
            break
        previous = _read(fd)
        if previous:
            self.taken_over = _describe(previous)
        me = {"host": socket.gethostname(), "pid": os.getpid(), "command": self.command,
              "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(me) + "\n").encode("utf-8"))
        os.fsync(fd)
        self.fd = fd
        HELD.add(fd)
        return self

    def _lock(self, fd: int) -> bool:
        """True when this process now holds the lock of ``fd``."""
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                return True
            except BlockingIOError:
                return False
            except OSError as err:
                if err.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.ENOSYS, errno.EINVAL):
                    raise
        holder = _read(fd)  # no flock here: the text decides
        if not holder:
            return True
        if holder.get("host") == socket.gethostname():
            return not _alive(holder.get("pid"))
        raise AtlasBusy(f"{self.atlas} has the lock {self.path} of a run on another host ({_describe(holder)}), "
                        "and this file system cannot say whether it still runs: if it does not, delete "
                        f"{self.path} and run again")

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.unlink(self.path)
        except OSError:  # gone or not ours to remove: the flock is what counts
            pass
        HELD.discard(self.fd)
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> "WriterLock":
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()
