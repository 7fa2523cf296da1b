"""The numbers REPRODUCTION.md quotes of a basins file (``rocksweep basins``): how interleaved the
basins are, and where the falls are.

    python scripts/basins_numbers.py out/basins_ah5_basins.nc [more files]

Interleaving: of the pairs of neighbouring starts (along each axis) that both reached an
attractor, the share that reached different ones. Falls: the share of the overturned starts with
Theta0' < -0.3 and > 0.3. The computations are ``rocksweep.analysis.basin_statistics``.
"""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    import rocksweep
    from rocksweep.analysis.basin_statistics import fall_shares, interleaving

    for path in (sys.argv[1:] if argv is None else argv):
        ds = rocksweep.open_basins(path)
        try:
            ids = ds["attractor_id"].transpose("theta0", "dtheta0").values
            dtheta0 = ds["dtheta0"].values
        finally:
            ds.close()
        along_theta0, along_dtheta0 = interleaving(ids)
        falls = fall_shares(ids, dtheta0[None, :], split=0.3)
        print(f"{path}: neighbours on different attractors {along_theta0:.3f} along theta0, {along_dtheta0:.3f} along "
              f"dtheta0; falls {falls.falls} of {falls.starts}, with dtheta0 < -0.3 {falls.below:.3f}, > 0.3 "
              f"{falls.above:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
