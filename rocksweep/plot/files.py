"""Writing a figure: the one place where a figure meets the disk, so that every figure command
fails the same way, in one line, after its work is done and kept.

The format follows the extension (.png, .pdf, .svg, .eps); a path without one gets .png, and the
path returned (and printed) is the file written. A folder that does not exist is created
(``missing_folder`` tells the command line which one, so that it can say so: a typo in a path
should not go unnoticed). A refused write (read-only place, no permission, disk full) is a
``FigureError`` that names the file and the reason; a partly written file is removed.
"""
from __future__ import annotations

import errno
import os
from pathlib import Path
from typing import Any

FIGURE_FORMATS = (".png", ".pdf", ".svg", ".eps")


class FigureError(ValueError):
    """A figure that cannot be written where it was asked for (one line: the path and why)."""


def figure_path(path: str | Path) -> Path:
    """The file a figure asked for at ``path`` is written to: .png added when there is no
    extension; an extension matplotlib does not write is refused."""
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise FigureError(f"{path}: a figure needs a file name, not a folder")
    if not path.suffix:
        return path.with_name(path.name + ".png")
    if path.suffix.lower() not in FIGURE_FORMATS:
        raise FigureError(f"{path}: cannot write a figure as `{path.suffix}`; use one of "
                          f"{', '.join(FIGURE_FORMATS)}")
    return path


def missing_folder(path: str | Path) -> Path | None:
    """The outermost folder of ``path`` that does not exist yet, or None."""
    missing = None
    for parent in Path(path).absolute().parents:
        if parent.exists():
            break
        missing = parent
    return missing


def write_figure(figure: Any, path: str | Path, dpi: float = 150.0) -> Path:
    """Save ``figure`` at ``figure_path(path)``, creating its folder; returns the path written.
    Raises FigureError when the file cannot be written."""
    path = figure_path(path)
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=dpi)
    except OSError as err:
        if not existed:
            try:
                path.unlink()
            except OSError:
                pass
        reason = err.strerror or (os.strerror(err.errno) if err.errno else str(err))
        where = "" if err.errno not in (errno.EROFS, errno.EACCES, errno.EPERM) else " (choose another place)"
        raise FigureError(f"{path}: cannot write the figure: {reason}{where}") from None
    return path



def check_figure_path(path: str | Path) -> Path:
    """``figure_path``, and a FigureError now if the file could not be written there (the nearest
    existing folder is read-only or not writable), so that a command refuses before its work
    rather than after it."""
    path = figure_path(path)
    folder = path.parent.absolute()
    while not folder.exists():
        folder = folder.parent
    target = path if path.exists() else folder
    if not os.access(target, os.W_OK):
        try:
            read_only = bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
        except OSError:
            read_only = False
        reason = os.strerror(errno.EROFS if read_only else errno.EACCES)
        raise FigureError(f"{path}: cannot write the figure: {reason} ({target}; choose another place)")
    return path
__all__ = ["FIGURE_FORMATS", "FigureError", "check_figure_path", "figure_path", "missing_folder", "write_figure"]
