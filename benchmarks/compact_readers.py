"""Who can read a file compressed with each HDF5 codec: plain ``xarray.open_dataset(path)``,
``rocksweep.open_atlas`` and ``ncdump``, each in a fresh process of the Python environments given.

    python benchmarks/compact_readers.py --python ENV/bin/python [ENV2/bin/python ...] [--atlas COMPACTED.nc ...]

Run it from an environment that has ``hdf5plugin`` (it writes the test files). The environments to
check are made beforehand, for example one with rocksweep's declared dependencies only
(``python -m venv plain && plain/bin/pip install .``) and one with netCDF4-python besides
(``... && nc4/bin/pip install . netCDF4``). For every codec a small netCDF-4 file of one float64
variable (60 x 80 random values, 30 x 80 chunks, Fletcher-32) is written with h5netcdf; each
environment then opens it in a fresh process, with nothing else imported, and the values read
back are compared bit for bit. Tried in turn: as it is; with ``import hdf5plugin`` first (where
installed); with ``HDF5_PLUGIN_PATH`` set to hdf5plugin's plugin folder (where installed). The
engine is the one xarray guesses for the file. ``ncdump`` (where on PATH) is tried without and with
that ``HDF5_PLUGIN_PATH``. ``--atlas``: compacted atlases opened with ``rocksweep.open_atlas`` and
plain xarray (every variable loaded) and checked with ``rocksweep verify``, in each environment.

Written to ``benchmarks/results/compact_readers.json``; the printed lines are the ``.log``.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rocksweep.atlas import check as atlas_check

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"

READ = """
import sys
path, expected, first = sys.argv[1], sys.argv[2], sys.argv[3]
if first:
    __import__(first)
import numpy as np
import xarray as xr
engine = xr.backends.plugins.guess_engine(path)
try:
    values = xr.open_dataset(path)["values"].values
except Exception as error:
    print(f"{engine}\\tfailed\\t{type(error).__name__}: {str(error).splitlines()[0][:200]}")
else:
    same = values.tobytes() == np.load(expected).tobytes()
    print(f"{engine}\\t{'read, bit-identical' if same else 'read, VALUES DIFFER'}\\t")
"""

OPEN_ATLAS = """
import sys
path = sys.argv[1]
import xarray as xr
engine = xr.backends.plugins.guess_engine(path)
for how in ("plain xarray", "rocksweep.open_atlas"):
    try:
        if how == "plain xarray":
            ds = xr.open_dataset(path)
        else:
            import rocksweep
            ds = rocksweep.open_atlas(path)
        ds.load()
    except Exception as error:
        print(f"{how} ({engine if how == 'plain xarray' else 'h5netcdf'})\\tfailed\\t{type(error).__name__}: {str(error).splitlines()[0][:200]}")
    else:
        print(f"{how} ({engine if how == 'plain xarray' else 'h5netcdf'})\\tread\\t{len(ds.data_vars)} variables loaded")
"""


def codecs() -> dict[str, dict]:
    import hdf5plugin as p

    return {"zlib 4 + shuffle": dict(compression="gzip", compression_opts=4, shuffle=True),
            "zstd 9 + shuffle": dict(shuffle=True, **p.Zstd(clevel=9)),
            "bzip2 9 + shuffle": dict(shuffle=True, **p.BZip2(blocksize=9)),
            "blosc zstd": dict(p.Blosc(cname="zstd", clevel=9, shuffle=p.Blosc.SHUFFLE)),
            "blosc lz4": dict(p.Blosc(cname="lz4", clevel=5, shuffle=p.Blosc.SHUFFLE)),
            "blosc2 zstd": dict(p.Blosc2(cname="zstd", clevel=9, filters=p.Blosc2.SHUFFLE)),
            "bitshuffle + lz4": dict(p.Bitshuffle(cname="lz4")),
            "lz4": dict(p.LZ4())}


def write_files(work: Path) -> dict[str, Path]:
    import h5netcdf

    values = np.random.default_rng(1).standard_normal((60, 80))
    np.save(work / "values.npy", values)
    files = {}
    for i, (label, filters) in enumerate(codecs().items()):
        path = work / f"codec{i}.nc"
        with h5netcdf.File(path, "w") as nc:
            nc.dimensions = {"x": 60, "y": 80}
            nc.create_variable("values", ("x", "y"), "f8", chunks=(30, 80), fletcher32=True, **filters)[...] = values
        files[label] = path
    return files


def environment(python: str) -> dict[str, Any]:
    """What the environment has: versions, hdf5plugin's plugin folder, netCDF4's own plugins."""
    probe = """
import json, importlib.metadata as md, pathlib
out = {}
for name in ("xarray", "h5py", "h5netcdf", "netCDF4", "hdf5plugin", "rocksweep"):
    try:
        out[name] = md.version(name)
    except md.PackageNotFoundError:
        out[name] = None
try:
    import hdf5plugin
    out["hdf5plugin_path"] = hdf5plugin.PLUGIN_PATH
except ImportError:
    out["hdf5plugin_path"] = None
try:
    import netCDF4, os
    out["netCDF4_plugins"] = sorted(p.name for p in (pathlib.Path(netCDF4.__file__).parent / "plugins").glob("*"))
    out["netCDF4_HDF5_PLUGIN_PATH_after_import"] = os.environ.get("HDF5_PLUGIN_PATH")
    out["netCDF4_libs"] = {"netcdf": netCDF4.__netcdf4libversion__, "hdf5": netCDF4.__hdf5libversion__}
except ImportError:
    pass
print(json.dumps(out))
"""
    done = subprocess.run([python, "-c", probe], capture_output=True, text=True, env=clean_env(), timeout=300)
    return json.loads(done.stdout)


def clean_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "HDF5_PLUGIN_PATH"}
    env.update(extra)
    return env


def run(python: str, code: str, *args: str, **env: str) -> list[list[str]]:
    done = subprocess.run([python, "-c", code, *args], capture_output=True, text=True, env=clean_env(**env),
                          timeout=600, cwd=tempfile.gettempdir())
    if done.returncode != 0:
        return [["-", "failed", done.stderr.strip().splitlines()[-1][:200] if done.stderr.strip() else "no output"]]
    return [(line.split("\t") + ["", ""])[:3] for line in done.stdout.strip().splitlines()]


def ncdump(path: Path, variable: str = "values", **env: str) -> str:
    done = subprocess.run(["ncdump", "-v", variable, str(path)], capture_output=True, text=True, env=clean_env(**env),
                          timeout=60)
    if done.returncode == 0 and f"{variable} =" in done.stdout:
        return "read"
    return "failed: " + (done.stderr.strip().splitlines()[-1][:200] if done.stderr.strip() else f"exit {done.returncode}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("--python", nargs="+", required=True, help="the Python interpreters of the environments")
    parser.add_argument("--atlas", nargs="*", default=[], type=Path, help="compacted atlases to open and verify")
    args = parser.parse_args()
    out: dict[str, Any] = {"environments": {}, "ncdump": {}}
    with tempfile.TemporaryDirectory(prefix="compact_readers_") as tmp:
        work = Path(tmp)
        files = write_files(work)
        expected = str(work / "values.npy")
        for python in args.python:
            env = environment(python)
            print(f"\n== {python}: " + ", ".join(f"{k} {v}" for k, v in env.items() if k in
                                                  ("xarray", "h5py", "h5netcdf", "netCDF4", "hdf5plugin")), flush=True)
            if "netCDF4_plugins" in env:
                print(f"   netCDF4's own plugins: {env['netCDF4_plugins']}; HDF5_PLUGIN_PATH after `import netCDF4`: "
                      f"{env['netCDF4_HDF5_PLUGIN_PATH_after_import']}; libs {env['netCDF4_libs']}", flush=True)
            rows = {}
            for label, path in files.items():
                tries = {"as it is": run(python, READ, str(path), expected, "")[0]}
                if env["hdf5plugin_path"]:
                    tries["import hdf5plugin first"] = run(python, READ, str(path), expected, "hdf5plugin")[0]
                    tries["HDF5_PLUGIN_PATH set"] = run(python, READ, str(path), expected, "",
                                                        HDF5_PLUGIN_PATH=env["hdf5plugin_path"])[0]
                rows[label] = tries
                print(f"   {label:18s} " + "; ".join(f"{how}: {r[0]}, {r[1]}" + (f" ({r[2]})" if r[2] else "")
                                                      for how, r in tries.items()), flush=True)
            atlases = {}
            for atlas in args.atlas:
                lines = run(python, OPEN_ATLAS, str(atlas))
                verify = subprocess.run([str(Path(python).parent / "rocksweep"), "verify", str(atlas)],
                                        capture_output=True, text=True, env=clean_env(), timeout=600)
                said = (verify.stdout + verify.stderr).strip().splitlines()
                lines.append(["rocksweep verify", f"exit {verify.returncode}", said[-1][:200] if said else ""])
                atlases[str(atlas)] = lines
                for line in lines:
                    print(f"   {atlas.name}: " + " ".join(line), flush=True)
            out["environments"][python] = {"environment": env, "codecs": rows, "atlases": atlases}
        if shutil.which("ncdump"):
            plugin_path = next((e["environment"]["hdf5plugin_path"] for e in out["environments"].values()
                                if e["environment"]["hdf5plugin_path"]), None)
            print(f"\n== ncdump ({shutil.which('ncdump')})", flush=True)
            for label, path in files.items():
                row = {"as it is": ncdump(path)}
                if plugin_path:
                    row["HDF5_PLUGIN_PATH set"] = ncdump(path, HDF5_PLUGIN_PATH=plugin_path)
                out["ncdump"][label] = row
                print(f"   {label:18s} " + "; ".join(f"{k}: {v}" for k, v in row.items()), flush=True)
            for atlas in args.atlas:   # every cell variable's values, as text
                with h5py.File(atlas, "r") as h5:
                    names = atlas_check.cell_variables(h5)
                said = {name: ncdump(atlas, name) for name in names}
                bad = {k: v for k, v in said.items() if v != "read"}
                out["ncdump"][str(atlas)] = said
                print(f"   {atlas.name}: {len(names) - len(bad)} of {len(names)} cell variables read"
                      + (f"; {bad}" if bad else ""), flush=True)
    RESULTS.mkdir(exist_ok=True)
    target = RESULTS / "compact_readers.json"
    target.write_text(json.dumps(out, indent=2) + "\n")
    print(f"\nwritten: {target}")


if __name__ == "__main__":
    main()
