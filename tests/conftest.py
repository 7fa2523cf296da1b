import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

PSI = math.atan(0.25)


@pytest.fixture(scope="session", autouse=True)
def warm_kernel():
    """Compile (or load from numba's cache) the kernel once per session, both methods and n = 2, 4."""
    import rocksweep

    for method in ("dop853", "paper"):
        for lyapunov in (False, True):
            rocksweep.simulate(A_h=3.0, A_v=0.5, e=0.912, Omega=15.708, t_end=1.0, method=method,
                               lyapunov=lyapunov, t_eval=[0.5])
