"""Paths the user names on the command line: a figure checked before the work that precedes it,
and a folder that a path makes is said, not made silently (a typo such as `/nonexistent_dir/x.nc`
would otherwise leave a folder at the root unnoticed)."""
from __future__ import annotations

import sys
from pathlib import Path


def announce_new_folder(flag: str, path: str | Path | None) -> None:
    """Say on stderr which folder writing ``path`` (given as ``flag``) is about to create."""
    if path is None:
        return
    from rocksweep.plot.files import missing_folder

    from rocksweep.sweep.engine import launcher_rank

    folder = missing_folder(path)
    if folder is not None and launcher_rank() == 0:   # under mpiexec: said once
        print(f"rocksweep: {flag} {path}: creating the folder {folder}", file=sys.stderr)


def figure_target(flag: str, path: str | Path | None) -> Path | None:
    """The file a figure flag will write (.png added without an extension), checked now: a
    FigureError (one line) if it cannot be written there; the folder to be made is said."""
    if path is None:
        return None
    from rocksweep.plot.files import check_figure_path

    target = check_figure_path(path)
    announce_new_folder(flag, target)
    return target
