"""pointstyle's own exceptions.

Every error the library raises on purpose is a :class:`PointstyleError`, and
each subclass also subclasses the built-in it replaces, so ``except ValueError``
keeps working::

    try:
        ps.stylize(content, style, steps=0)
    except ps.errors.ConfigError as exc:   # also a ValueError
        print(exc)

The CLI prints a one-line message for these; anything else is a bug and is
reported with its traceback.
"""

from __future__ import annotations

__all__ = ["PointstyleError", "InputError", "InputTypeError", "ConfigError", "UnknownSettingError", "FileFormatError",
           "InputFileNotFoundError", "OutputError", "OutputExistsError", "OutputFolderNotFoundError", "OutputFormatError",
           "NonFiniteError", "MissingDependencyError"]


class PointstyleError(Exception):
    """Base of every error raised on purpose by pointstyle."""


class InputError(PointstyleError, ValueError):
    """An input (cloud, image, array, argument value) is not usable: its message names it."""


class InputTypeError(InputError, TypeError):
    """An input of a type that cannot be used (the message names the argument and the type given)."""


class ConfigError(InputError):
    """A :class:`~pointstyle.StyleConfig` field (or a CLI option) has a value it cannot take."""


class UnknownSettingError(ConfigError, TypeError):
    """A setting (keyword argument, config field) that the method does not have."""


class FileFormatError(InputError):
    """A file exists but cannot be read as what it claims to be (the message names the file)."""


class InputFileNotFoundError(InputError, FileNotFoundError):
    """An input file (or folder) named by the caller does not exist."""


class OutputError(PointstyleError, OSError):
    """An output cannot be written where asked (folder missing, not writable, not a folder, bad extension).
    Raised before any work starts wherever that can be known."""


class OutputExistsError(OutputError, FileExistsError):
    """An output exists already and overwriting was not asked for (``force=True`` / ``--force``)."""


class OutputFolderNotFoundError(OutputError, FileNotFoundError):
    """The folder an output should go to does not exist (also a ``FileNotFoundError``)."""


class OutputFormatError(OutputError, ValueError):
    """An output's extension names a format that cannot be written there (also a ``ValueError``,
    as before the checks moved up front)."""


class NonFiniteError(InputError, ArithmeticError):
    """A value that must be finite is not (NaN or infinity in an input cloud, image or array).
    A loss that stops being finite during an optimisation is not an error: the run ends with
    ``stop_reason="non-finite"`` and the last finite state."""


class MissingDependencyError(PointstyleError, ImportError):
    """An optional dependency needed by the chosen method is not installed (the message says what to install)."""
