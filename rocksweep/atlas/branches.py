"""A continued branch (``rocksweep.analysis.continuation.Branch.to_dataset``) on disk: one netCDF
file per branch, written whole into a temporary name and renamed into place, so that a path holds
either the old file or the complete new one, never a half-written branch."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from rocksweep.atlas.errors import AtlasError
from rocksweep.atlas.writer import write_then_replace


def write_branch(dataset: Any, path: str | Path) -> Path:
    """Write a branch's Dataset to ``path`` (netCDF4 through h5netcdf); returns the path."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    # written whole in a child, then renamed into place, as the atlas's own files are
    write_then_replace(path, tmp, lambda: dataset.to_netcdf(tmp, engine="h5netcdf"), "write the branch")
    return path


def open_branch(path: str | Path) -> Any:
    """A branch file as an xarray Dataset (AtlasError if it is not one)."""
    import xarray as xr

    if not Path(path).is_file():
        raise AtlasError(f"{path}: no such file")
    try:
        ds = xr.open_dataset(path, engine="h5netcdf")
    except (OSError, ValueError) as err:
        raise AtlasError(f"{path}: not a readable netCDF file ({str(err).splitlines()[0][:200]})") from None
    if "param" not in ds.attrs or "point" not in ds.sizes:
        ds.close()
        raise AtlasError(f"{path}: not a continued branch (no `param` attribute or `point` dimension)")
    return ds


__all__ = ["open_branch", "write_branch"]
