"""The numbers REPRODUCTION.md quotes of a basins file (``rocksweep basins``): how interleaved the
basins are, and where the falls are.

    python scripts/basins_numbers.py out/basins_ah5_basins.nc [more files]
    python scripts/basins_numbers.py --follow SHORT.nc LONG.nc   # where each attractor's starts went later

Interleaving: of the pairs of neighbouring starts (along each axis) that both reached an
attractor, the share that reached different ones. Falls: the share of the overturned starts with
Theta0' < -0.3 and > 0.3. The computations are ``rocksweep.analysis.basin_statistics``.

``--follow SHORT LONG``: two basins files of one cell on the same starts, labelled over an earlier
and a later window (jobs/basins_fig18.toml and basins_fig18_long.toml): for each attractor (or
outcome) id of SHORT, the ids its starts have in LONG.
"""
from __future__ import annotations

import sys


def follow(short: str, late: str) -> None:
    import collections

    import numpy as np

    import rocksweep

    ids = []
    for path in (short, late):
        ds = rocksweep.open_basins(path)
        try:
            ids.append(ds["attractor_id"].transpose("theta0", "dtheta0").values.ravel())
        finally:
            ds.close()
    if ids[0].shape != ids[1].shape:
        raise SystemExit(f"--follow: {short} has {ids[0].size} starts, {late} {ids[1].size}: not the same starts")
    print(f"{short} -> {late}: the ids each attractor's starts reached later")
    for key in sorted(set(ids[0].tolist())):
        later = collections.Counter(ids[1][ids[0] == key].tolist())
        print(f"  {key:3d} ({int(np.count_nonzero(ids[0] == key))} starts) -> "
              + ", ".join(f"{k}: {n}" for k, n in sorted(later.items())))


def main(argv: list[str] | None = None) -> int:
    import rocksweep
    from rocksweep.analysis.basin_statistics import fall_shares, interleaving

    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--follow"]:
        if len(argv) != 3:
            raise SystemExit("--follow takes two basins files: SHORT.nc LONG.nc")
        follow(argv[1], argv[2])
        return 0
    for path in argv:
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
