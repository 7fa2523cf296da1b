"""rocksweep: regime atlases of a free-standing rigid block rocking under 2-D harmonic excitation."""
from rocksweep.numba_cache import kernel_cache_dir

kernel_cache_dir()  # before any kernel module is compiled or loaded

from rocksweep.model import Block, PAPER_BLOCK, housner_restitution
from rocksweep.simulate import Response, simulate
from rocksweep.classify import Classification, ClassifySettings, classify, classify_cell

__version__ = "0.1.0"

__all__ = ["Block", "PAPER_BLOCK", "Response", "housner_restitution", "simulate", "__version__"]
__all__ += ["Classification", "ClassifySettings", "classify", "classify_cell"]
__all__ += ["open_atlas"]


def __getattr__(name: str):
    # the atlas reader pulls in h5py and xarray: loaded on first use, not with every import
    if name == "open_atlas":
        from rocksweep.atlas import open_atlas

        return open_atlas
    raise AttributeError(f"module 'rocksweep' has no attribute {name!r}")
