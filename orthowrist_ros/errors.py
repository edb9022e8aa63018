"""The package's one error family: `except OrthowristError` catches every refusal it raises.

Each class keeps its builtin base as well (ValueError, OSError, LookupError, RuntimeError), so
a caller that catches the builtin keeps working. The `orthowrist` command prints a family error
as one line and exits 2; any other exception is a bug and keeps its traceback.
"""

from pathlib import Path
from typing import Union


class OrthowristError(Exception):
    """The base of every error the package raises on purpose; the message says what and where."""


class InputError(OrthowristError, ValueError):
    """A bad argument or value (a rate, a shape, a file suffix, ...); the message names it."""


class _FileError(OrthowristError, OSError):
    """An OSError of one file, kept (errno, filename), its message the one given."""

    def __init__(self, message: str, path: Union[str, Path], exc: OSError) -> None:
        """Keep `exc`'s errno and strerror and `path` as the filename."""
        super().__init__(message)
        self.errno = exc.errno
        self.strerror = exc.strerror
        self.filename = str(path)

    def __str__(self) -> str:
        """Return the message (not OSError's '[Errno n] ...' form)."""
        return str(self.args[0])


class BagReadError(_FileError):
    """A bag that does not exist or cannot be read; the message names the file."""

    def __init__(self, path: Union[str, Path], exc: OSError) -> None:
        """Build '<path>: cannot read the bag (<reason>)' from the OSError `exc`."""
        super().__init__(f'{path}: cannot read the bag ({exc.strerror or exc})', path, exc)


class OutputError(_FileError):
    """An output file (a config, a plot, a movie) that cannot be written; names the file."""

    def __init__(self, path: Union[str, Path], exc: OSError) -> None:
        """Build '<path>: cannot write (<reason>)' from the OSError `exc`."""
        super().__init__(f'{path}: cannot write ({exc.strerror or exc})', path, exc)
