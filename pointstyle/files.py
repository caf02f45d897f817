"""Output paths: checked before any work starts, written atomically.

One helper for every writer of the library (clouds, PNGs, JSON, CSV, weights):
:func:`check_output` says up front whether a path can be written (folder exists
and is writable, extension allowed, nothing overwritten unless ``force``), and
:func:`atomic_write` writes a temporary file beside the target and moves it into
place, so a failure or an interrupt never leaves a partial or overwritten output.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterator, Optional, Sequence, Union

from .errors import OutputError, OutputExistsError

__all__ = ["check_output", "check_outputs", "atomic_write", "write_json", "write_text"]

PathLike = Union[str, "os.PathLike[str]"]


def check_output(path: PathLike, *, force: bool = False, exts: Optional[Sequence[str]] = None,
                 what: str = "output") -> Path:
    """Check that ``path`` can be written, before any work is done.

    Args:
        path: the file to be written.
        force: allow replacing an existing file (never a folder).
        exts: allowed extensions (lower case, with the dot); ``None`` allows any.
        what: how the path is named in error messages (``"--output"``, ``"render"``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: wrong extension, the path is a folder, its folder is missing,
            is not a folder, or is not writable.
        OutputExistsError: the file exists and ``force`` is false.
    """
    p = Path(path)
    if exts is not None and p.suffix.lower() not in exts:
        raise OutputError(f"{what} {p}: cannot write {p.suffix or 'a file without extension'!s}; "
                          f"expected one of {', '.join(exts)}")
    if p.is_dir():
        raise OutputError(f"{what} {p}: is a folder, expected a file path")
    if p.exists() and not force:
        raise OutputExistsError(f"{what} {p}: exists already (pass force=True / --force to overwrite)")
    folder = p.parent if str(p.parent) else Path(".")
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{what} {p}: {folder} is a file, not a folder")
    if not folder.is_dir():
        raise OutputError(f"{what} {p}: output folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {p}: output folder {folder} is not writable")
    return p


def check_outputs(paths: Sequence[Optional[PathLike]], *, force: bool = False, what: str = "output") -> None:
    """:func:`check_output` for each path that is not ``None``."""
    for p in paths:
        if p is not None:
            check_output(p, force=force, what=what)


@contextlib.contextmanager
def atomic_write(path: PathLike, *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``.

    The temporary file has the target's extension (writers such as open3d pick
    the format from it) and the usual file mode. On any exception, including
    ``KeyboardInterrupt``, it is removed and ``path`` is untouched.

    >>> with atomic_write("out.ply") as tmp:       # doctest: +SKIP
    ...     write_something(tmp)
    """
    p = check_output(path, force=force)
    folder = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=p.suffix, dir=folder)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; give the usual mode
        if p.exists() and not force:  # appeared while we worked
            raise OutputExistsError(f"{p}: exists already (pass force=True / --force to overwrite)")
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _jsonable(v: Any) -> Any:
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    return str(v)


def write_json(data: Any, path: PathLike, *, force: bool = False) -> Path:
    """Write ``data`` as indented JSON, atomically (numpy values become lists, others strings)."""
    return write_text(json.dumps(data, indent=2, default=_jsonable), path, force=force)


def write_text(text: str, path: PathLike, *, force: bool = False) -> Path:
    """Write ``text`` atomically."""
    with atomic_write(path, force=force) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_with(writer: Callable[[Path], Any], path: PathLike, *, force: bool = False) -> Path:
    """Call ``writer(tmp_path)`` and move the file it wrote onto ``path`` atomically."""
    with atomic_write(path, force=force) as tmp:
        writer(tmp)
    return Path(path)
