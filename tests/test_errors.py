"""pointstyle.errors: every error raised on purpose is a PointstyleError, and each keeps its built-in.

The library's source is read with :mod:`ast`: a ``raise`` of a bare built-in
exception anywhere in ``pointstyle/``, ``networks/`` or ``losses/`` fails here,
so the promise of the README (a bad input is a ``PointstyleError``, anything
else is a bug) cannot drift back. The CLI's side of it (exit 2 for these, a
traceback and exit 1 for the rest) is ``tests/apps/test_cli.py``.
"""

from __future__ import annotations

import ast
import builtins

import pytest

from pointstyle import errors
from test_imports import PACKAGES

#: the built-in exception classes a library raise may not name (Ctrl-C passed on, KeyboardInterrupt, is not
#: an error; NotImplementedError marks an abstract method)
BUILTIN_ERRORS = {name for name, v in vars(builtins).items() if isinstance(v, type) and issubclass(v, Exception)
                  and v is not NotImplementedError}


def _bare_raises() -> list[str]:
    """``path:line: raise NAME`` for every raise of a built-in exception in the library's source."""
    found = []
    for folder in PACKAGES.values():
        for path in sorted(folder.rglob("*.py")):
            here = []
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if not isinstance(node, ast.Raise) or node.exc is None:
                    continue
                target = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
                if isinstance(target, ast.Name) and target.id in BUILTIN_ERRORS:
                    here.append((node.lineno, target.id))
            found += [f"{path.relative_to(folder.parent)}:{line}: raise {name}" for line, name in sorted(here)]
    return found


def test_no_bare_builtin_raise_in_the_library():
    assert _bare_raises() == [], "raise a pointstyle.errors class instead:\n" + "\n".join(_bare_raises())


def test_the_scan_sees_a_bare_raise(tmp_path, monkeypatch):
    (tmp_path / "bad.py").write_text("def f(x):\n    if x:\n        raise ValueError('no')\n    raise KeyError\n")
    monkeypatch.setitem(globals(), "PACKAGES", {"fake": tmp_path})
    assert [f.split(": ", 1)[1] for f in _bare_raises()] == ["raise ValueError", "raise KeyError"]


@pytest.mark.parametrize("name", errors.__all__)
def test_every_class_is_a_pointstyle_error_and_a_builtin(name):
    cls = getattr(errors, name)
    assert issubclass(cls, errors.PointstyleError)
    if cls is not errors.PointstyleError:  # each stands for a built-in, so `except ValueError` keeps working
        assert any(b in cls.__mro__ for b in (ValueError, TypeError, OSError, ImportError, ArithmeticError))
    assert cls.__doc__, f"{name} says when it is raised"


def test_the_builtins_each_class_keeps():
    assert issubclass(errors.InputError, ValueError) and issubclass(errors.ConfigError, ValueError)
    assert issubclass(errors.InputTypeError, TypeError) and issubclass(errors.UnknownSettingError, TypeError)
    assert issubclass(errors.FileFormatError, ValueError) and issubclass(errors.NonFiniteError, ArithmeticError)
    assert issubclass(errors.InputFileNotFoundError, FileNotFoundError)
    assert issubclass(errors.OutputError, OSError) and issubclass(errors.OutputExistsError, FileExistsError)
    assert issubclass(errors.OutputFolderNotFoundError, FileNotFoundError)
    assert issubclass(errors.OutputFormatError, ValueError) and issubclass(errors.MissingDependencyError, ImportError)
