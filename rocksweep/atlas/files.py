"""The atlas's side of the file system: where it goes, what a killed run left, writes in a child.

Why a child process for the writes that make a file (the skeleton, a repair): HDF5 cannot close a
file whose writes failed; a full disk gave a cascade of errors at the close, then a segfault.
``in_child`` runs the writing in a forked process, which reports an OS error through a pipe and
leaves with ``os._exit`` without closing anything; the master never holds a half-written HDF5 file
and the atlas at the path stays what it was. Errors are one line: the path, and the cause in the
operating system's words.
"""
from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any

import h5py

from rocksweep.atlas.errors import AtlasError, AtlasWriteError, os_cause  # noqa: F401 - re-exported for writer
from rocksweep.atlas.lock import HELD


def open_h5(path: Path, mode: str = "r", **options: Any) -> h5py.File:
    """``h5py.File`` without HDF5 file locking, or with the locking an open handle in this process
    already uses (HDF5 refuses to open one file twice with different settings), with an error that
    says so instead of HDF5's. ``options`` go to ``h5py.File`` (e.g. ``rdcc_nbytes``)."""
    try:
        return h5py.File(path, mode, locking=False, **options)
    except OSError as err:
        text = str(err)
        if "file locking flag values don't match" in text and mode == "r":
            return h5py.File(path, mode, **options)
        if "locking flag" in text or "already open" in text:
            raise AtlasError(f"{path} is already open in this process (an xarray dataset or h5py file not "
                             "closed?): close it (ds.close()) and try again; the file itself is fine") from None
        raise


def writable_path(path: Path) -> Path:
    """Where the atlas for ``path`` goes: a symbolic link's target (a dangling link is made good,
    not replaced by a file), refused with one line if it is a directory or its directory cannot
    be made."""
    if path.is_symlink():
        path = path.resolve(strict=False)
    if path.is_dir():
        raise AtlasError(f"{path} is a directory: give the atlas a file name, e.g. {path / 'atlas.nc'}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise AtlasWriteError(f"{path.parent}: cannot create the atlas's directory: {os_cause(err)}") from None
    return path


def skeleton_name(path: Path, pid: int | None = None) -> Path:
    return path.with_name(f".{path.name}.skeleton-{os.getpid() if pid is None else pid}")


def remove_leftover_skeletons(path: Path) -> list[str]:
    """Remove the temporary skeletons of ``path`` that killed runs left behind. Called with the
    atlas's lock held: no live run of this atlas is writing one."""
    notes = []
    for leftover in sorted(path.parent.glob(f".{path.name}.skeleton-*")):
        try:
            size = leftover.stat().st_size
            leftover.unlink()
        except OSError:
            continue
        notes.append(f"removed {leftover.name} ({size} bytes), the skeleton of a killed run")
    return notes


def in_child(work: Any) -> None:
    """Run ``work()`` in a forked child (see the module's rationale); an OSError it meets is raised
    here with its errno. Without fork (not POSIX) it runs in this process."""
    if not hasattr(os, "fork"):
        work()
        return
    read_end, write_end = os.pipe()
    with warnings.catch_warnings():
        # Python >= 3.12 warns on fork in a threaded process; the child runs h5py only, whose lock
        # no other thread of the master holds, and leaves with os._exit
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:  # the child: never returns
        for fd in HELD:  # the parent's lock is the parent's: it ends with the parent
            os.close(fd)
        os.close(read_end)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 2)  # HDF5's complaints about the failed file: the pipe says what happened
        code = 0
        try:
            work()
        except BaseException as err:  # noqa: BLE001 - everything is reported to the parent
            # HDF5 wraps the OS's error in its own (a RuntimeError at a failed flush): find its errno
            found = re.search(r"errno = (\d+)", str(err))
            number = getattr(err, "errno", None) or (int(found.group(1)) if found else 0)
            message = os.strerror(number) if number else f"{type(err).__name__}: {str(err)[:200]}"
            os.write(write_end, f"{number}\t{message}".encode("utf-8", "replace")[:4000])
            code = 1
        os._exit(code)  # no HDF5 close after a failed write, no atexit handlers of the parent
    os.close(write_end)
    chunks = []
    while True:
        chunk = os.read(read_end, 4096)
        if not chunk:
            break
        chunks.append(chunk)
    os.close(read_end)
    _, status = os.waitpid(pid, 0)
    report = b"".join(chunks).decode("utf-8", "replace")
    if os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0:
        return
    if report:
        number, _, message = report.partition("\t")
        raise OSError(int(number) if number.isdigit() else 0, message)
    raise OSError(0, f"the skeleton writer ended with status {status}")
