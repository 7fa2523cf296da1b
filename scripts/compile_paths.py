"""Do the kernel's answers depend on how it was compiled? The same tree run twice from an empty
numba cache, compiled in the first process and loaded from the cache in the second, compared to the bit.

    python scripts/compile_paths.py [REV | --tree DIR] [--taylor-fastmath FLAG ...] [--methods taylor ...] [--cells NAME ...]

REV (default: the working tree; ``--tree``: a folder holding a ``rocksweep`` package) is laid out as ``same_outputs.py`` lays it out, and
``same_outputs.py``'s child runs its cells (every field of every Response, and its classified cells)
twice with NUMBA_CACHE_DIR pointed at one fresh folder: the first process compiles the kernel and
fills the folder, the second loads it. A function numba compiled in the process is not always the
code loaded later for it: a callee linked into its caller's module is optimised again there, so
arithmetic the compiler may reorder (``fastmath`` reassociation) can round differently in the two.
``--taylor-fastmath`` compiles the tree's Taylor series (``taylor.series``, ``_cauchy`` and
``force_series``) with those numba fastmath flags instead of its own (none since 046ab8b; up to
it ``series`` had ``reassoc`` and ``contract``; no flag given: no flags), in a copy of the tree:
which flags make the answers follow the compile path.
Prints one line per field that differs and the count; exits 1 if any differs.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "scripts"))

from compare_revisions import _tree  # noqa: E402
from same_outputs import CELLS, CHILD, CLASSIFIED, METHODS, differences  # noqa: E402


def outputs(tree: Path, cache: Path, cells: dict, methods: list[str], classified: dict) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(cache))
    done = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cells), json.dumps(methods), json.dumps(classified)],
                          capture_output=True, env=env, cwd=tempfile.gettempdir(), check=True)
    return pickle.loads(done.stdout)


SERIES_DECORATOR = re.compile(r"@njit\(cache=True(?:, fastmath=\w+)?\)\ndef (series|_cauchy|force_series)\(")


def with_taylor_fastmath(tree: Path, copy: Path, flags: list[str]) -> Path:
    """A copy of ``tree``'s rocksweep package whose Taylor series are compiled with fastmath ``flags``."""
    shutil.copytree(tree / "rocksweep", copy / "rocksweep", ignore=shutil.ignore_patterns("__pycache__"))
    source = copy / "rocksweep" / "kernel" / "taylor.py"
    text, count = SERIES_DECORATOR.subn(
        lambda match: f"@njit(cache=True, fastmath={set(flags) or 'False'})\ndef {match.group(1)}(", source.read_text())
    if count != 3:
        raise SystemExit(f"{source}: found {count} of the three Taylor series' decorators (series, _cauchy, force_series)")
    source.write_text(text)
    return copy


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    parser.add_argument("revision", nargs="?", default=None, help="git revision (default: the working tree)")
    parser.add_argument("--tree", type=Path, default=None, help="a folder with a rocksweep package, instead of REV")
    parser.add_argument("--taylor-fastmath", nargs="*", default=None, choices=("reassoc", "contract"),
                        help="compile the Taylor series with these fastmath flags (none: no flags)")
    parser.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    parser.add_argument("--cells", nargs="*", default=None, help="names of same_outputs' CELLS (default: all)")
    args = parser.parse_args(argv)
    cells = {name: CELLS[name] for name in args.cells} if args.cells else CELLS
    classified = {} if args.cells else CLASSIFIED
    with tempfile.TemporaryDirectory() as scratch:
        tree = args.tree.resolve() if args.tree else _tree(args.revision)
        if args.taylor_fastmath is not None:
            tree = with_taylor_fastmath(tree, Path(scratch) / "flags", args.taylor_fastmath)
        cache = Path(scratch) / "numba-cache"
        compiled = outputs(tree, cache, cells, args.methods, classified)
        if not any(cache.rglob("*.nbi")):
            raise SystemExit(f"the first run left no numba cache in {cache}: nothing to load")
        loaded = outputs(tree, cache, cells, args.methods, classified)
    lines = differences(compiled, loaded)
    for line in lines:
        print(line)
    flags = "" if args.taylor_fastmath is None else f" (Taylor series with fastmath {set(args.taylor_fastmath) or 'off'})"
    print(f"{args.tree or args.revision or 'working tree'}{flags}: {len(compiled)} runs ({len(cells)} cells x {len(args.methods)} "
          f"methods x exponent off/on, {len(classified)} cells classified), compiled in the process against "
          f"loaded from numba's cache: {len({line.split(':')[0] for line in lines})} differ, {len(lines)} fields in all")
    return 1 if lines else 0


if __name__ == "__main__":
    sys.exit(main())
