"""rocksweep: regime atlases of a free-standing rigid block rocking under 2-D harmonic excitation."""
from rocksweep.model import Block, PAPER_BLOCK, housner_restitution
from rocksweep.simulate import Response, simulate
from rocksweep.classify import Classification, ClassifySettings, classify, classify_cell

__version__ = "0.1.0"

__all__ = ["Block", "PAPER_BLOCK", "Response", "housner_restitution", "simulate", "__version__"]
__all__ += ["Classification", "ClassifySettings", "classify", "classify_cell"]
