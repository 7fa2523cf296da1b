"""Point numba's cache at a folder keyed by the rocksweep sources, before numba is imported.

numba's ``cache=True`` checks only the timestamp of the file that holds the compiled function: a
cached ``kernel.simulate_cell`` is loaded again after ``dynamics.py`` or ``dop853.py`` changed, and
a benchmark would time code that no longer exists. Keying the cache folder by a hash of every
``rocksweep/*.py`` makes a changed source compile afresh. An explicit NUMBA_CACHE_DIR is respected.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

SOURCES = Path(__file__).resolve().parent.parent / "rocksweep"


def use_cache_keyed_by_source() -> str:
    """Set NUMBA_CACHE_DIR (unless already set) and return the folder in use."""
    if "NUMBA_CACHE_DIR" in os.environ:
        return os.environ["NUMBA_CACHE_DIR"]
    digest = hashlib.sha256()
    for path in sorted(SOURCES.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    folder = Path(tempfile.gettempdir()) / f"rocksweep-numba-{digest.hexdigest()[:12]}"
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    return str(folder)
