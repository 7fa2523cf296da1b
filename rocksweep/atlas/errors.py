"""The atlas's errors, and the operating system's words for what refused a write."""
from __future__ import annotations

import os


class AtlasError(RuntimeError):
    """A file that is not a rocksweep atlas, or cannot be used as one."""


class AtlasWriteError(AtlasError):
    """The file system refused a write (full, read-only, ...): the message names path and cause.
    ``hdf5_open``: the refused write was to the open atlas, which HDF5 cannot close any more."""

    hdf5_open = False


def os_cause(err: OSError) -> str:
    """The operating system's words for an error, without HDF5's page of context."""
    if err.errno:
        return os.strerror(err.errno)
    text = str(err).splitlines()[0] if str(err) else type(err).__name__
    return text[:200]
