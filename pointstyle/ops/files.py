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

from ..errors import OutputError, OutputExistsError, OutputFolderNotFoundError, OutputFormatError, PointstyleError

__all__ = ["check_output", "check_outputs", "check_folder", "atomic_write", "write_json", "write_text",
           "write_with"]

PathLike = Union[str, "os.PathLike[str]"]


def check_output(path: PathLike, *, force: bool = False, exts: Optional[Sequence[str]] = None,
                 what: str = "output") -> Path:
    """Check that ``path`` can be written, before any work is done.

    The checks, in order: the path is not a folder; its extension is allowed;
    its folder exists and is a folder (a file on the way is named); the folder
    is writable (``os.access``, then a real probe: a temporary file is created
    and removed at once, because ``os.access`` says yes to root and to
    read-only mounts); the file does not exist unless ``force``.

    Args:
        path: the file to be written.
        force: allow replacing an existing file (never a folder).
        exts: allowed extensions (lower case, with the dot); ``None`` allows any.
        what: how the path is named in error messages (``"--output"``, ``"path"``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: the path is a folder, its folder is not a folder, or is not writable.
        OutputFormatError: the extension is not one of ``exts`` (also a ``ValueError``).
        OutputFolderNotFoundError: its folder does not exist (a ``FileNotFoundError``).
        OutputExistsError: the file exists and ``force`` is false (a ``FileExistsError``).
    """
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{what} {p}: is a folder, expected a file path")
    if exts is not None and p.suffix.lower() not in exts:
        raise OutputFormatError(f"{what} {p}: cannot write {repr(p.suffix) if p.suffix else 'a file without extension'}; "
                          f"expected one of {', '.join(exts)}")
    folder = p.parent if str(p.parent) else Path(".")
    check_folder(folder, what=f"{what} {p}:", create=False)
    if (p.exists() or p.is_symlink()) and not force:
        raise OutputExistsError(f"{what} {p}: exists already (pass force=True / --force to overwrite)")
    return p


def check_folder(folder: PathLike, *, what: str = "output folder", create: bool = False) -> Path:
    """Check that ``folder`` is a writable folder, or (``create=True``) that it can be made.

    With ``create``, a missing folder is fine when its nearest existing ancestor
    is a writable folder (``mkdir(parents=True)`` will work); nothing is created
    here. ``what`` starts the error messages.

    Raises:
        OutputError, OutputFolderNotFoundError: as :func:`check_output`.
    """
    f = Path(folder)
    probe = f
    while not probe.exists() and not probe.is_symlink():
        parent = probe.parent
        if parent == probe:
            break
        probe = parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(f"{what} {probe} is a file, not a folder")
    if probe != f and not create:
        raise OutputFolderNotFoundError(f"{what} output folder {f} does not exist")
    if not probe.exists():  # pragma: no cover - a dangling symlink or a vanished root
        raise OutputFolderNotFoundError(f"{what} output folder {f} does not exist")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputError(f"{what} {'output folder' if probe == f else 'folder'} {probe} is not writable")
    try:  # os.access trusts permission bits: root, read-only mounts and ACLs fool it
        fd, tmp = tempfile.mkstemp(prefix=".pointstyle-probe-", dir=probe)
    except OSError as exc:
        raise OutputError(f"{what} {'output folder' if probe == f else 'folder'} {probe} is not writable "
                          f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(tmp)
    return f


def check_outputs(paths: Sequence[Optional[PathLike]], *, force: bool = False, what: str = "output") -> None:
    """:func:`check_output` for each path that is not ``None``."""
    for p in paths:
        if p is not None:
            check_output(p, force=force, what=what)


@contextlib.contextmanager
def atomic_write(path: PathLike, *, force: bool = False, exts: Optional[Sequence[str]] = None,
                 what: str = "output") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success move it onto ``path``.

    The temporary file has the target's extension (writers such as open3d pick
    the format from it) and the usual file mode. On any exception, including
    ``KeyboardInterrupt``, it is removed and ``path`` is untouched. An ``OSError`` while
    writing (a full disk) is raised as :class:`~pointstyle.errors.OutputError` naming ``path``.

    >>> with atomic_write("out.ply") as tmp:       # doctest: +SKIP
    ...     write_something(tmp)
    """
    p = check_output(path, force=force, exts=exts, what=what)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=p.suffix, dir=folder)
    except OSError as exc:
        raise OutputError(f"{what} {p}: cannot be written ({exc.strerror or exc})") from exc
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600 files; give the usual mode
        if p.exists() and not force:  # appeared while we worked
            raise OutputExistsError(f"{what} {p}: exists already (pass force=True / --force to overwrite)")
        os.replace(tmp, p)
    except OSError as exc:  # the disk, not the code (full, gone, permissions changed): an OutputError
        if isinstance(exc, PointstyleError):
            raise
        raise OutputError(f"{what} {p}: cannot be written ({exc.strerror or exc})") from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _jsonable(v: Any) -> Any:
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, Path):
        return str(v)
    return str(v)


def write_json(data: Any, path: PathLike, *, force: bool = False, what: str = "output") -> Path:
    """Write ``data`` as indented JSON, atomically (numpy values become lists, others strings)."""
    return write_text(json.dumps(data, indent=2, default=_jsonable), path, force=force, what=what)


def write_text(text: str, path: PathLike, *, force: bool = False, what: str = "output") -> Path:
    """Write ``text`` atomically."""
    with atomic_write(path, force=force, what=what) as tmp:
        tmp.write_text(text)
    return Path(path)


def write_with(writer: Callable[[Path], Any], path: PathLike, *, force: bool = False,
               exts: Optional[Sequence[str]] = None, what: str = "output") -> Path:
    """Call ``writer(tmp_path)`` and move the file it wrote onto ``path`` atomically."""
    with atomic_write(path, force=force, exts=exts, what=what) as tmp:
        writer(tmp)
    return Path(path)
