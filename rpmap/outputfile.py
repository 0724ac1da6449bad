"""Writing the user's output files without destroying an input or leaving a half-written file.

The output side of :mod:`rpmap.inputfile`:

- :func:`check_outputs` is the one guard "an output is an input": every command that writes calls
  it with its input files and its output options before it computes anything. An output that is
  an input (the same real path, or the same file through another name: a hard or symbolic link,
  ``os.path.samefile``), or two outputs of one command that are the same file, are refused in one
  line naming both options and the path — nothing is written.
- :func:`atomic_output` is the one way a file is written: a temporary file in the same directory,
  renamed over the final path (``os.replace``, atomic on one file system) only when it is
  complete; a previous file at the path stays intact until then, and on any error the temporary
  file is removed. A device or FIFO (``/dev/null``) is written in place, never replaced.
- :func:`write_error` is the one error for a failed write (a missing directory, an unwritable
  place, a full disk, a file-size limit): :class:`rpmap.errors.OutputFileError`, one line naming
  the path and the cause. Python ignores SIGXFSZ, so a file-size limit (``ulimit -f``) is an
  ``OSError`` (EFBIG) here, not a killed process.
"""

from __future__ import annotations

import io
import os
import resource
import tempfile
from collections.abc import Collection, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from rpmap.errors import OutputFileError

PathLike = str | os.PathLike
#: Bytes added to a result file's estimate for HDF5's own metadata (headers, B-trees, attributes).
METADATA_BYTES = 1 << 16


def _same_file(a: Path, b: Path) -> bool:
    """True when ``a`` and ``b`` name one file: the same real path, or the same inode."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them does not exist (yet): they cannot be one existing file
        return False


def check_outputs(
    inputs: Mapping[str, PathLike | None],
    outputs: Mapping[str, PathLike | None],
    stdout: Collection[str] = (),
) -> None:
    """Refuse outputs that are inputs, two outputs that are one file, and ``-`` for an output
    that cannot go to standard output.

    Parameters
    ----------
    inputs, outputs
        What the command reads and writes, by how the user named it (``"ROBOT.yaml"``,
        ``"--areas"``, ``"-o"``) → path; None (an option not given) is skipped.
    stdout
        The outputs that may be ``-``, standard output (text: CSV, JSON Schema); ``-`` for any
        other (an HDF5 result, a figure) is refused rather than written as a file named ``-``.

    Raises
    ------
    OutputFileError
        ``-o R.yaml: is the input ROBOT.yaml; nothing was written`` (or ``-o X and --csv X: ...``).
    """
    for name, p in outputs.items():
        if p is not None and str(p) == "-" and name not in stdout:
            raise OutputFileError(
                f"{name} -", "this output is a file, not standard output; give a file name"
            )
    given_in = [(name, Path(p)) for name, p in inputs.items() if p is not None and str(p) != "-"]
    given_out = [(name, Path(p)) for name, p in outputs.items() if p is not None and str(p) != "-"]
    for k, (out_name, out_path) in enumerate(given_out):
        for in_name, in_path in given_in:
            if _same_file(out_path, in_path):
                raise OutputFileError(
                    str(out_path),
                    f"{out_name} is the input {in_name} ({in_path}); writing it would destroy "
                    "the input; nothing was written, choose another output",
                )
        for other_name, other_path in given_out[k + 1 :]:
            if _same_file(out_path, other_path):
                raise OutputFileError(
                    str(out_path),
                    f"{out_name} and {other_name} are the same file; nothing was written, "
                    "give them different paths",
                )


def check_size_limit(path: PathLike, n_bytes: int) -> None:
    """Refuse, before anything is written, a file that may exceed the process's file-size limit
    (``ulimit -f``, RLIMIT_FSIZE): HDF5 cannot recover from a failed write of its own (the
    process crashes), so the chunked result files are checked up front with their estimate.

    Raises
    ------
    OutputFileError
        ``PATH: may need up to ~N bytes, more than the file-size limit (ulimit -f) of M bytes``.
    """
    soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
    n_bytes = int(n_bytes) + METADATA_BYTES
    if soft != resource.RLIM_INFINITY and n_bytes > soft:
        raise OutputFileError(
            str(path),
            f"may need up to ~{n_bytes} bytes, more than the file-size limit (ulimit -f) of "
            f"{soft} bytes; nothing was written",
        )


def write_error(path: PathLike, error: OSError) -> OutputFileError:
    """The one-line error of a failed write of ``path``: ``PATH: cannot be written: CAUSE``."""
    cause = error.strerror if error.strerror else " ".join(str(error).split())
    return OutputFileError(str(path), f"cannot be written: {cause}")


def _mode_for(path: Path) -> int:
    """The permission bits of an existing file at ``path``, else ``0o666`` less the umask."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        mask = os.umask(0o022)
        os.umask(mask)
        return 0o666 & ~mask


@contextmanager
def atomic_output(
    path: PathLike, mode: str = "w", work: PathLike | None = None, **open_kwargs: Any
) -> Iterator[IO]:
    """``with atomic_output(PATH) as fh:`` — ``fh`` is a temporary file beside PATH, renamed to
    PATH when the block ends without an error.

    Parameters
    ----------
    mode
        ``"w"`` (text; ``open_kwargs`` such as ``newline`` pass on, UTF-8 by default) or ``"wb"``.
    work
        The temporary file's path (a result's ``OUT.partial``, which readers know as a work
        file); default a new hidden ``.NAME.XXXXXXXX.tmp`` beside PATH.

    Raises
    ------
    OutputFileError
        On any OSError while creating, writing, flushing or renaming (the temporary file is
        removed, a previous file at PATH is left as it was). Other errors propagate unchanged,
        also after removing the temporary file.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    if "b" not in mode:
        open_kwargs.setdefault("encoding", "utf-8")
    if path.exists() and not path.is_file():
        # a device or FIFO (/dev/null, /dev/full) is written in place, never replaced by a file;
        # a directory fails to open
        try:
            with open(path, mode, **open_kwargs) as fh:
                yield fh
        except OSError as e:
            raise write_error(path, e) from e
        return
    try:
        if work is None:
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        else:
            tmp = os.fspath(work)
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    except OSError as e:
        raise write_error(path, e) from e
    tmp_path = Path(tmp)
    try:
        try:
            with os.fdopen(fd, mode, **open_kwargs) as fh:
                # a new file as open() makes it (mkstemp's are 0600); an old one keeps its mode
                os.fchmod(fh.fileno(), _mode_for(path))
                yield fh
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp_path, path)
        except OSError as e:
            raise write_error(path, e) from e
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


class GuardedFile(io.RawIOBase):
    """A binary file for h5py's file-object driver that keeps a failed write from HDF5.

    HDF5 cannot recover from a write of its own that fails (a full disk, ``ulimit -f``): after a
    cascade of errors it crashes the process when the file is closed. Through this file the first
    failed write is recorded instead (:attr:`error`) and it and every later write are dropped, so
    HDF5 closes the file cleanly; the writer then raises the recorded error (:meth:`check`).
    Data flushed before the failure stays on disk as it was.

    Parameters
    ----------
    path
        The file.
    mode
        ``"w"`` (create or truncate) or ``"r+"`` (an existing file).
    """

    def __init__(self, path: PathLike, mode: str) -> None:
        super().__init__()
        if mode not in ("w", "r+"):
            raise ValueError(f"mode must be 'w' or 'r+', got {mode!r}")
        self.path = Path(path)
        self.error: OSError | None = None
        self._fh = open(path, "w+b" if mode == "w" else "r+b", buffering=0)  # noqa: SIM115

    def readable(self) -> bool:
        return True

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        return self._fh.readinto(buffer)

    def write(self, data: Any) -> int:
        size = memoryview(data).nbytes
        if self.error is None:
            try:
                written = self._fh.write(data)
                while written < size:  # a short write: the rest, or the error that stopped it
                    written += self._fh.write(memoryview(data).cast("B")[written:])
            except OSError as e:
                self.error = e
        return size

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._fh.seek(offset, whence)

    def tell(self) -> int:
        return self._fh.tell()

    def truncate(self, size: int | None = None) -> int:
        if self.error is None:
            try:
                return self._fh.truncate(size)
            except OSError as e:
                self.error = e
        return self.tell() if size is None else size

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._fh.close()
        super().close()

    def check(self) -> None:
        """Raise the recorded failed write as :func:`write_error` (nothing if none failed)."""
        if self.error is not None:
            raise write_error(self.path, self.error) from self.error


def write_bytes(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` through :func:`atomic_output`."""
    with atomic_output(path, "wb") as fh:
        fh.write(data)
    return Path(path)


__all__ = [
    "GuardedFile",
    "atomic_output",
    "check_outputs",
    "check_size_limit",
    "write_bytes",
    "write_error",
]


@contextmanager
def text_output(target: PathLike | IO[str]) -> Iterator[IO[str]]:
    """``with text_output(PATH or stream) as fh:`` — a stream (stdout for ``-``) is written
    directly, a path through :func:`atomic_output` (temporary file, renamed when complete)."""
    if isinstance(target, io.IOBase) or hasattr(target, "write"):
        yield target  # type: ignore[misc]  # a stream: written where it is
        return
    with atomic_output(target, "w", newline="") as fh:
        yield fh
