"""Where numba keeps the compiled kernel: a folder keyed by a hash of the kernel's sources.

numba's ``cache=True`` checks only the timestamp of the file that holds a compiled function, so a
cached ``loop.simulate_cell`` would be loaded again after ``dynamics.py`` or ``dop853.py`` changed
(an update pulled into a checkout, say) and run code that no longer exists. Keying the folder by
the sources makes any change compile afresh. The sources are every file of this folder
(``rocksweep/kernel/``) and the one base module the kernel reads, ``rocksweep/status.py`` (its
codes are compiled in as constants); a test walks the kernel's imports and fails if it reads
anything else. An explicit NUMBA_CACHE_DIR is respected.

The keyed folder lives under the system's temporary directory, or under ``ROCKSWEEP_NUMBA_CACHE``
when that is set: on a cluster, a folder on the shared file system, so that the kernel compiled
once (on the login node, or by the job script before the ranks start) is loaded by every rank
instead of compiled by each of them. This module imports nothing of numba's and must run before
the kernel's modules are imported.
"""
from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from pathlib import Path

KERNEL_FOLDER = Path(__file__).resolve().parent
# base modules outside kernel/ whose values numba compiles into the kernel
KERNEL_BASE_MODULES = ("status.py",)


def kernel_sources() -> list[Path]:
    """The files whose text keys the compiled kernel: every module of kernel/ and KERNEL_BASE_MODULES."""
    return sorted(KERNEL_FOLDER.glob("*.py")) + [KERNEL_FOLDER.parent / name for name in KERNEL_BASE_MODULES]


def kernel_cache_dir() -> str:
    """Set NUMBA_CACHE_DIR (unless the user did) to the folder for these sources; return it."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    digest = hashlib.sha256()
    for source in kernel_sources():
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    root = os.environ.get("ROCKSWEEP_NUMBA_CACHE") or tempfile.gettempdir()
    folder = str(Path(root) / f"rocksweep-numba-{digest.hexdigest()[:16]}")
    os.environ["NUMBA_CACHE_DIR"] = folder
    config = sys.modules.get("numba.core.config")
    if config is not None:  # numba already imported: it read the variable at import time
        config.CACHE_DIR = folder
    return folder


def kernel_is_compiled() -> bool:
    """Whether the cell integrator of this installation is already in the cache folder (else its
    first call compiles it, which takes seconds: the command line says so before it starts).

    numba keeps each source folder's functions in a subfolder named after the folder and the sha1
    of its absolute path (``numba.core.caching._CacheLocator.get_suitable_cache_subpath``), so a
    checkout elsewhere with the same sources does not count."""
    folder = Path(os.environ.get("NUMBA_CACHE_DIR") or kernel_cache_dir())
    here = str(KERNEL_FOLDER)
    sub = folder / f"{Path(here).name}_{hashlib.sha1(here.encode()).hexdigest()}"
    return sub.is_dir() and any(sub.glob("loop.simulate_cell-*.nbi"))
