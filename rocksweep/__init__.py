"""rocksweep: regime atlases of a free-standing rigid block rocking under 2-D harmonic excitation."""
from rocksweep.kernel.cache import kernel_cache_dir

kernel_cache_dir()  # before any kernel module is compiled or loaded

from rocksweep.model import Block, PAPER_BLOCK, housner_restitution
# eager: the module and the function share the name `classify`; the classifier itself is light
from rocksweep.settings import ClassifySettings
from rocksweep.analysis.classify import Classification, classify, classify_cell
# eager for the same reason, and as light: numba and scipy load only when a cell is run. (Lazily, the
# first `import rocksweep.analysis.attractors` would bind the module, not the function, to the name.)
from rocksweep.analysis.attractors import Attractors, attractors

def _installed_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("rocksweep")
    except PackageNotFoundError:  # a source tree on sys.path, never installed
        return "0+unknown"


__version__ = _installed_version()

__all__ = ["Block", "PAPER_BLOCK", "Response", "housner_restitution", "simulate", "__version__"]
__all__ += ["Classification", "ClassifySettings", "classify", "classify_cell"]
__all__ += ["Attractors", "attractors"]
__all__ += ["open_atlas", "open_basins"]
__all__ += ["continuation"]


# Loaded on first use, not with every import: the kernel brings numba (and LLVM), the atlas h5py
# and xarray; an MPI master that only hands out cells and writes the atlas never loads numba.
_LAZY = {
    "simulate": "rocksweep.cell", "Response": "rocksweep.cell",
    "open_atlas": "rocksweep.atlas.reader", "open_basins": "rocksweep.atlas.basins",
    "continuation": "rocksweep.analysis.continuation",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # found at once the next time (an import per call cost ~8 us of each simulate)
        return value
    raise AttributeError(f"module 'rocksweep' has no attribute {name!r}")
