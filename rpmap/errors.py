"""Errors rpmap raises for its users' mistakes; the CLI prints them as one line, exit status 2."""

from __future__ import annotations


class RpmapError(Exception):
    """Root of every error that is the user's to fix (bad input, foreign file, refused run)."""


class InputFileError(RpmapError):
    """An input file cannot be read as text: missing, special, too large or not UTF-8."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}")


class RobotFileError(RpmapError):
    """A robot (or cycle) description is malformed: names the file, the key path and the value."""

    def __init__(self, path: str, key_path: str, message: str) -> None:
        self.path = path
        self.key_path = key_path
        self.message = message
        where = f"{path}: {key_path}" if key_path else str(path)
        super().__init__(f"{where}: {message}")


class PoseError(RpmapError):
    """A pose or grid given on the command line or in a file is malformed or unusable."""


class ResultFileError(RpmapError):
    """An HDF5 file is not a complete rpmap result of the expected kind."""


class SolverError(RpmapError):
    """A solver is missing or refused the problem."""


class OutputFileError(RpmapError):
    """An output cannot be written, or would overwrite an input: names the path and the cause."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}")
