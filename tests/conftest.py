import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

PSI = math.atan(0.25)
DOCS = Path(__file__).parent / "docs"


def pytest_collection_modifyitems(config, items):
    """Every test of tests/docs/ (the README's and the docs' commands, the examples, REPRODUCTION)
    carries the ``docs`` marker, so that ``-m "not docs"`` leaves them out and ``-m docs`` runs them alone."""
    for item in items:
        if DOCS in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.docs)


@pytest.fixture(scope="session", autouse=True)
def warm_kernel():
    """Compile (or load from numba's cache) the kernel once per session, both methods and n = 2, 4."""
    import rocksweep

    for method in ("dop853", "paper"):
        for lyapunov in (False, True):
            rocksweep.simulate(A_h=3.0, A_v=0.5, e=0.912, Omega=15.708, t_end=1.0, method=method,
                               lyapunov=lyapunov, t_eval=[0.5])
