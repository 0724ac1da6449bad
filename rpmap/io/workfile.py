"""The work file of a chunked job (``OUT.partial``): a header written once, then an append-only
journal of chunk results, each record checksummed.

A map (``rpmap areas``), a capacity file (``rpmap capacity``) or a stiffness file (``rpmap
stiffness control -o``) is computed chunk by chunk; what is done so far lives in its work file
until :meth:`WorkFile.close` and the job's finalize step build the final HDF5 file from it. The
work file is **not** HDF5: HDF5 rewrites its metadata in place, and a write that fails half-way
(a full disk, ``ulimit -f``) or a kill during a flush can leave a file HDF5 no longer opens, or
opens with a chunk marked done but not written. Here nothing that was written is ever written
again:

1. :meth:`WorkFile.create` writes the header — the job's definition, an HDF5 image that
   :mod:`rpmap.io.areas` builds in memory (:func:`header_image` for :mod:`rpmap.io.capacity`
   and :mod:`rpmap.io.stiffness`), and the layout of a chunk record (:class:`Field`) — to
   ``OUT.partial.tmp``, fsyncs it and renames it to ``OUT.partial`` (atomic): the work file
   appears complete with its header, or not at all.
2. Every chunk result is appended as one record: a fixed head (magic, chunk index, rows, a CRC32
   of every field and of the head) and the fields' raw bytes (little-endian, C order). A chunk is
   done when its whole record is in the file.
3. :meth:`WorkFile.resume` reads the header (one line and exit 2 if it is damaged: run without
   --resume), then the records in order, each checked against its CRC32s; the file is cut after
   the last whole, valid record, so a record torn by a failed write or a kill is dropped and its
   chunk computed again. Nothing after a bad record is trusted.

So after a write failure or a kill at any moment, ``--resume`` either continues (every record it
keeps is exactly what was computed) or says in one line why it cannot. Records are not fsynced
(that would cost a disk flush per chunk): after a power loss the last records may be lost (and
computed again), never taken wrong — their checksums fail.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import struct
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from rpmap.errors import ResultFileError
from rpmap.grid import chunk_range, count_chunks
from rpmap.io.base import (
    KINDS,
    READ_ERRORS,
    attr_text,
    partial_path,
    publish,
    set_attrs,
    start_result,
)
from rpmap.outputfile import write_error

#: First bytes of every work file (the version is the last character).
MAGIC = b"RPMAPWK1"
#: After MAGIC: definition length, header image length, CRC32 of both (little-endian).
_FILE_HEAD = struct.Struct("<QQI")
#: A chunk record's head: magic, chunk index, rows; then one CRC32 per field and one of the head.
_RECORD_MAGIC = b"CHNK"
_RECORD_HEAD = struct.Struct("<4sQQ")
#: Largest header a work file may declare (a larger one is a damaged or foreign file).
MAX_HEADER_BYTES = 1 << 28
#: Bytes read at once when a record's fields are checked on resume.
_READ_BYTES = 1 << 24


@dataclass(frozen=True)
class Field:
    """One per-pose array of a chunk record: ``name``, numpy ``dtype`` (stored little-endian)
    and the shape of one pose's row (``()`` for a scalar per pose)."""

    name: str
    dtype: str
    row_shape: tuple[int, ...] = ()

    @property
    def stored(self) -> np.dtype:
        return np.dtype(self.dtype).newbyteorder("<")

    @property
    def row_bytes(self) -> int:
        return self.stored.itemsize * math.prod(self.row_shape)


class WorkFile:
    """An open work file: the header, which chunks are done, appending and reading records.

    Use :meth:`create` (a new job) or :meth:`resume` (an interrupted one); ``read`` returns the
    rows of one field over a range of poses, from the records (their CRC32 checked again).
    """

    def __init__(
        self,
        path: Path,
        fd: int,
        fields: Sequence[Field],
        n_poses: int,
        chunk_size: int,
        image: bytes,
        end: int,
        offsets: np.ndarray,
        crcs: np.ndarray,
    ) -> None:
        self.path = path
        self.image = image
        self.fields = tuple(fields)
        self.n_poses = int(n_poses)
        self.chunk_size = int(chunk_size)
        self._index = {f.name: i for i, f in enumerate(self.fields)}
        self._fd: int | None = fd
        self._end = int(end)
        self._offsets = offsets  # (n_chunks,) int64: where each chunk's fields start, -1: not done
        self._crcs = crcs  # (n_chunks, n_fields) uint32

    # -- layout

    @property
    def n_chunks(self) -> int:
        return int(self._offsets.size)

    def rows_of(self, k: int) -> int:
        """Poses of chunk ``k``."""
        start, stop = chunk_range(self.n_poses, self.chunk_size, k)
        return max(0, stop - start)

    @property
    def done(self) -> np.ndarray:
        """(n_chunks,) bool: the chunk's record is in the file."""
        return self._offsets >= 0

    @property
    def pending_chunks(self) -> list[int]:
        """Indices of the chunks not done yet, ascending."""
        return [int(k) for k in np.flatnonzero(self._offsets < 0)]

    # -- creating and reopening

    @staticmethod
    def _definition(fields: Sequence[Field], n_poses: int, chunk_size: int) -> bytes:
        return json.dumps(
            {
                "fields": [[f.name, f.stored.str, list(f.row_shape)] for f in fields],
                "n_poses": int(n_poses),
                "chunk_size": int(chunk_size),
            },
            sort_keys=True,
        ).encode("utf-8")

    @classmethod
    def create(
        cls,
        path: str | os.PathLike,
        image: bytes,
        fields: Sequence[Field],
        n_poses: int,
        chunk_size: int,
    ) -> WorkFile:
        """A new work file at ``path`` (replacing one there) holding the header ``image``.

        Written as ``path + ".tmp"``, fsynced and renamed: an interrupt or a failed write at any
        moment leaves no new work file (the old one, if any, as it was) or a whole header.

        Raises
        ------
        OutputFileError
            The file cannot be written (one line naming it and the cause).
        """
        path = Path(path)
        definition = cls._definition(fields, n_poses, chunk_size)
        lengths = _FILE_HEAD.pack(len(definition), len(image), 0)[:16]
        crc = _header_crc(lengths, definition, image)
        head = MAGIC + lengths + struct.pack("<I", crc & 0xFFFFFFFF) + definition + image
        tmp = Path(str(path) + ".tmp")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
            try:
                _write_all(fd, head)
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(tmp, path)
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise write_error(tmp if tmp.exists() else path, e) from e
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        _fsync_folder(path.parent)
        try:
            fd = os.open(path, os.O_RDWR)
        except OSError as e:
            raise write_error(path, e) from e
        n_chunks = count_chunks(n_poses, chunk_size)
        return cls(
            path, fd, fields, n_poses, chunk_size, image, len(head),
            np.full(n_chunks, -1, dtype=np.int64),
            np.zeros((n_chunks, len(fields)), dtype=np.uint32),
        )  # fmt: skip

    @staticmethod
    def read_header(path: str | os.PathLike) -> bytes:
        """The header image of the work file ``path`` (checked against its CRC32).

        Raises
        ------
        ResultFileError
            No such file, or not a whole rpmap work file (one line: run without --resume).
        """
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                definition, image, _ = _read_head(fh, path)
        except OSError as e:
            raise _damaged(path, e.strerror or str(e)) from e
        del definition
        return image

    @classmethod
    def resume(
        cls,
        path: str | os.PathLike,
        fields: Sequence[Field],
        n_poses: int,
        chunk_size: int,
    ) -> WorkFile:
        """Reopen the work file ``path`` to continue it: its valid records count as done, and
        the file is cut after the last of them (a torn or damaged tail is dropped).

        Raises
        ------
        ResultFileError
            The file is missing, its header is damaged or it was made with another record
            layout (one line: run without --resume).
        OutputFileError
            The file cannot be opened for writing.
        """
        path = Path(path)
        try:
            fd = os.open(path, os.O_RDWR)
        except FileNotFoundError as e:
            raise _damaged(path, "no such file") from e
        except OSError as e:
            raise write_error(path, e) from e
        try:
            with os.fdopen(os.dup(fd), "rb") as fh:
                definition, image, start = _read_head(fh, path)
                if definition != cls._definition(fields, n_poses, chunk_size):
                    raise _damaged(path, "made for another layout of results")
                n_chunks = count_chunks(n_poses, chunk_size)
                offsets = np.full(n_chunks, -1, dtype=np.int64)
                crcs = np.zeros((n_chunks, len(fields)), dtype=np.uint32)
                end = _scan_records(fh, start, fields, n_poses, chunk_size, offsets, crcs)
        except OSError as e:
            os.close(fd)
            raise _damaged(path, e.strerror or str(e)) from e
        except BaseException:
            os.close(fd)
            raise
        try:
            if end < os.fstat(fd).st_size:
                os.ftruncate(fd, end)  # the torn or damaged tail
        except OSError as e:
            os.close(fd)
            raise write_error(path, e) from e
        return cls(path, fd, fields, n_poses, chunk_size, image, end, offsets, crcs)

    # -- writing

    def append(self, chunks: Sequence[tuple[int, Mapping[str, np.ndarray]]]) -> None:
        """Append one record per ``(chunk index, {field name: rows})``; the chunks count as done
        once all of them are written.

        Raises
        ------
        OutputFileError
            A write failed (the records of this call are cut off again; the file stays as
            before the call, so ``--resume`` continues it).
        ValueError
            A field is missing or has the wrong number of rows or row shape.
        """
        if self._fd is None:
            raise ValueError(f"{self.path}: work file is closed")
        parts: list[bytes | memoryview] = []
        placed: list[tuple[int, int, list[int]]] = []
        position = self._end
        for k, arrays in chunks:
            k = int(k)
            if not 0 <= k < self.n_chunks:
                raise ValueError(f"chunk {k} outside 0 … {self.n_chunks - 1}")
            rows = self.rows_of(k)
            blobs = []
            for f in self.fields:
                a = np.ascontiguousarray(arrays[f.name], dtype=f.stored)
                if a.shape != (rows, *f.row_shape):
                    raise ValueError(
                        f"chunk {k}: {f.name} has shape {a.shape}, expected {(rows, *f.row_shape)}"
                    )
                blobs.append(a.data.cast("B"))
            field_crcs = [zlib.crc32(b) & 0xFFFFFFFF for b in blobs]
            head = _RECORD_HEAD.pack(_RECORD_MAGIC, k, rows) + struct.pack(
                f"<{len(field_crcs)}I", *field_crcs
            )
            head += struct.pack("<I", zlib.crc32(head) & 0xFFFFFFFF)
            parts.append(head)
            parts.extend(blobs)
            placed.append((k, position + len(head), field_crcs))
            position += len(head) + sum(b.nbytes for b in blobs)
        try:
            os.lseek(self._fd, self._end, os.SEEK_SET)
            for part in parts:
                _write_all(self._fd, part)
        except OSError as e:
            self._cut()
            raise write_error(self.path, e) from e
        except BaseException:
            self._cut()
            raise
        self._end = position
        for k, offset, field_crcs in placed:
            if self._offsets[k] < 0:
                self._offsets[k] = offset
                self._crcs[k] = field_crcs

    def _cut(self) -> None:
        """Drop whatever an unfinished :meth:`append` wrote (best effort; resume does it too)."""
        try:
            if self._fd is not None:
                os.ftruncate(self._fd, self._end)
        except OSError:
            pass

    # -- reading

    def read(self, name: str, start: int, stop: int) -> np.ndarray:
        """Rows ``[start, stop)`` of field ``name`` (every chunk they touch must be done).

        Raises
        ------
        ResultFileError
            A chunk is not done, or its record no longer matches its checksum.
        """
        i = self._index[name]
        f = self.fields[i]
        start, stop = int(start), int(stop)
        out = np.empty((max(0, stop - start), *f.row_shape), dtype=f.stored)
        if stop <= start:
            return out
        c = self.chunk_size
        fd = self._fd
        if fd is None:
            raise ValueError(f"{self.path}: work file is closed")
        for k in range(start // c, (stop - 1) // c + 1):
            offset = int(self._offsets[k])
            if offset < 0:
                raise ResultFileError(f"{self.path}: chunk {k} is not computed yet")
            rows = self.rows_of(k)
            before = sum(g.row_bytes for g in self.fields[:i]) * rows
            size = f.row_bytes * rows
            try:
                data = os.pread(fd, size, offset + before)
            except OSError as e:
                raise _damaged(self.path, e.strerror or str(e)) from e
            if len(data) != size or (zlib.crc32(data) & 0xFFFFFFFF) != int(self._crcs[k, i]):
                raise _damaged(self.path, f"chunk {k} ({name}) changed since it was written")
            rows_k = np.frombuffer(data, dtype=f.stored).reshape(rows, *f.row_shape)
            a, b = max(start, k * c), min(stop, k * c + rows)
            out[a - start : b - start] = rows_k[a - k * c : b - k * c]
        return out

    def close(self) -> None:
        """Close the file (it stays: ``--resume`` continues it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def remove(self) -> None:
        """Close and delete the work file (the job is finished)."""
        self.close()
        self.path.unlink(missing_ok=True)


class ChunkWriter:
    """What the writer of every chunked job (:class:`rpmap.io.areas.MapWriter`,
    :class:`rpmap.io.capacity.CapacityWriter`, :class:`rpmap.io.stiffness.StiffnessWriter`)
    does with its work file: which chunks are pending, appending their records, refusing to
    finish before all are written, and publishing the final file. A subclass builds the records
    (``write_chunks``) and the final file (``finalize``).

    Attributes
    ----------
    path : the final file OUT; partial : its work file ``OUT.partial``; started : ISO 8601 UTC.
    """

    def __init__(self, path: str | os.PathLike, work: WorkFile, started: str) -> None:
        self.path = Path(path)
        self.partial = partial_path(self.path)
        self.started = started
        self._work = work

    @property
    def pending_chunks(self) -> list[int]:
        """Indices of the chunks not written yet, ascending."""
        return self._work.pending_chunks

    def _append(self, records: Sequence[tuple[int, Mapping[str, np.ndarray]]]) -> None:
        """Append one record per chunk (:meth:`WorkFile.append`); records of the wrong shape are
        a :class:`ResultFileError`, a failed write an ``OutputFileError`` (the chunks of this
        call are not kept, those before are)."""
        try:
            self._work.append(records)
        except ValueError as e:
            raise ResultFileError(f"{self.partial}: {e}") from e

    def _check_complete(self) -> None:
        """Refuse to finish before every chunk is written (:class:`ResultFileError`)."""
        if self.pending_chunks:
            raise ResultFileError(
                f"{self.path}: {len(self.pending_chunks)} chunks are not computed yet"
            )

    def _publish(self, tmp: Path) -> Path:
        """Rename the finished ``OUT.tmp`` to OUT, then remove the work file (a failure before
        the rename leaves it, to finish with ``--resume``)."""
        self._work.close()
        publish(tmp, self.path)
        self._work.remove()
        return self.path

    def close(self) -> None:
        """Close without finishing (the .partial file stays; --resume continues it)."""
        self._work.close()

    def __enter__(self) -> ChunkWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


#: Bytes allowed for a work file's header in :func:`estimate_bytes` (its HDF5 image holds the
#: robot file text, the grid and the attributes: 16-20 kB on the shipped robots).
HEADER_ALLOWANCE = 1 << 16


def estimate_bytes(
    fields: Sequence[Field], n_poses: int, chunk_size: int, header_bytes: int = HEADER_ALLOWANCE
) -> int:
    """Size in bytes of a work file once every chunk is written: ``header_bytes`` for its header,
    then one record per chunk (its head and its rows)."""
    n_chunks = count_chunks(n_poses, max(1, int(chunk_size)))
    head = _RECORD_HEAD.size + 4 * len(fields) + 4
    return int(header_bytes + n_chunks * head + int(n_poses) * sum(f.row_bytes for f in fields))


def work_progress(path: str | os.PathLike, fields: Sequence[Field] | None = None) -> np.ndarray:
    """(n_chunks,) bool: the chunks whose records are whole in the work file ``path``, read
    without changing it (for tests and tools watching a run; ``fields`` default: the file's own).

    Raises
    ------
    ResultFileError
        The file is missing or its header is damaged.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            definition, _, start = _read_head(fh, path)
            spec = json.loads(definition)
            stored = [Field(name, dtype, tuple(shape)) for name, dtype, shape in spec["fields"]]
            n_poses, chunk_size = int(spec["n_poses"]), int(spec["chunk_size"])
            fields = stored if fields is None else fields
            n_chunks = count_chunks(n_poses, chunk_size)
            offsets = np.full(n_chunks, -1, dtype=np.int64)
            crcs = np.zeros((n_chunks, len(fields)), dtype=np.uint32)
            _scan_records(fh, start, fields, n_poses, chunk_size, offsets, crcs)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise _damaged(path, str(e)) from e
    return offsets >= 0


#: Root attribute of a header image (:func:`header_image`): the JSON definition of the run,
#: compared on --resume.
DEFINITION_ATTR = "work_definition"


def header_image(
    kind: str,
    definition: str,
    root_attrs: Mapping[str, Any],
    started: str,
    json_text: Any = None,
) -> bytes:
    """The header of a work file of a ``kind`` result (a key of :data:`rpmap.io.base.KINDS`):
    an HDF5 image (in memory) of its root attrs (``root_attrs`` holds ``chunk_size``; stored
    by :func:`rpmap.io.base.set_attrs` with ``json_text``) and the run's ``definition``,
    ``complete`` False."""
    image = io.BytesIO()
    with h5py.File(image, "w") as f:
        start_result(f, kind)
        f.attrs["started"] = started
        f.attrs["created"] = started
        f.attrs[DEFINITION_ATTR] = definition
        set_attrs(f, root_attrs, json_text)
    return image.getvalue()


@contextlib.contextmanager
def header_file(
    work: str | os.PathLike, fmt: str, format_version: int | None = None
) -> Iterator[h5py.File]:
    """The HDF5 header image of the work file ``work``, open for reading, of format ``fmt``
    (and ``format_version`` when given).

    Raises
    ------
    ResultFileError
        Damaged, foreign or of another format (one line: run without --resume); also when what
        the ``with`` body reads is missing or malformed.
    """
    work = Path(work)
    image = WorkFile.read_header(work)
    try:
        with h5py.File(io.BytesIO(image), "r") as f:
            if attr_text(f.attrs.get("format", "")) != fmt or (
                format_version is not None
                and int(f.attrs.get("format_version", -1)) != format_version
            ):
                raise ResultFileError(f"{work}: not an {fmt} work file")
            yield f
    except ResultFileError:
        raise
    except READ_ERRORS as e:
        raise ResultFileError(
            f"{work}: damaged work file ({' '.join(str(e).split())}); run without --resume"
        ) from e


def work_to_resume(path: str | os.PathLike) -> Path:
    """The work file that ``--resume`` of the result ``path`` continues.

    Raises
    ------
    ResultFileError
        There is none (one line, saying whether ``path`` is already complete).
    """
    path = Path(path)
    work = partial_path(path)
    if not work.exists():
        hint = f" ({path} exists and is complete)" if path.exists() else ""
        raise ResultFileError(f"{work}: nothing to resume{hint}; run without --resume")
    return work


def resumable(path: str | os.PathLike, kind: str, definition: str, defined_by: str) -> str:
    """The start time of the work file of ``path`` (a ``kind`` result), which ``--resume``
    continues when it holds ``definition``.

    Raises
    ------
    ResultFileError
        No work file, a damaged or foreign one, or one with another definition: ``defined_by``
        says what defines it (one line: run without --resume).
    """
    work = work_to_resume(path)
    stored, _, started = read_header_image(work, kind)
    if stored != definition:
        raise ResultFileError(
            f"{work}: was started with a different {defined_by}; run without --resume to start "
            "again"
        )
    return started


def read_header_image(work: str | os.PathLike, kind: str) -> tuple[str, int, str]:
    """(definition, chunk size, started) of the work file ``work`` of a ``kind`` result
    (:func:`header_image`).

    Raises
    ------
    ResultFileError
        Damaged, foreign or of another kind (one line: run without --resume).
    """
    fmt = KINDS[kind].format
    with header_file(work, fmt) as f:
        if DEFINITION_ATTR not in f.attrs:
            raise ResultFileError(f"{work}: not an {fmt} work file")
        return (
            attr_text(f.attrs[DEFINITION_ATTR]),
            int(f.attrs["chunk_size"]),
            attr_text(f.attrs["started"]),
        )


def stored_chunk_size(out_path: str | os.PathLike, kind: str) -> int | None:
    """The chunk size stored in the work file ``out_path + ".partial"`` of a ``kind`` result, or
    None (no work file, or none readable: the run then refuses it when resuming)."""
    work = partial_path(out_path)
    if not work.exists():
        return None
    try:
        return read_header_image(work, kind)[1]
    except ResultFileError:
        return None


def _damaged(path: Path, why: str) -> ResultFileError:
    return ResultFileError(
        f"{path}: damaged work file ({why}); run without --resume to start again"
    )


def _write_all(fd: int, data: Any) -> None:
    view = memoryview(data).cast("B")
    while view.nbytes:
        written = os.write(fd, view)
        view = view[written:]


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable (best effort: not every file system allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _header_crc(lengths: bytes, definition: bytes, image: bytes) -> int:
    """CRC32 of a work file's header: magic, lengths, definition and image."""
    return zlib.crc32(definition, zlib.crc32(image, zlib.crc32(MAGIC + lengths)))


def _read_head(fh: Any, path: Path) -> tuple[bytes, bytes, int]:
    """(definition, header image, offset of the first record) of an open work file."""
    head = fh.read(len(MAGIC) + _FILE_HEAD.size)
    if len(head) < len(MAGIC) + _FILE_HEAD.size or head[: len(MAGIC)] != MAGIC:
        raise _damaged(path, "not an rpmap work file, or its header is cut off")
    n_def, n_image, crc = _FILE_HEAD.unpack(head[len(MAGIC) :])
    if n_def + n_image > MAX_HEADER_BYTES:
        raise _damaged(path, "header too large")
    definition = fh.read(n_def)
    image = fh.read(n_image)
    lengths = head[len(MAGIC) : len(MAGIC) + 16]
    expected = _header_crc(lengths, definition, image)
    if len(definition) != n_def or len(image) != n_image or expected & 0xFFFFFFFF != crc:
        raise _damaged(path, "its header does not match its checksum")
    return definition, image, len(head) + n_def + n_image


def _scan_records(
    fh: Any,
    start: int,
    fields: Sequence[Field],
    n_poses: int,
    chunk_size: int,
    offsets: np.ndarray,
    crcs: np.ndarray,
) -> int:
    """Read the records from ``start``, fill ``offsets``/``crcs`` of the valid ones; the offset
    where the valid records end (the first torn, damaged or foreign record, or the file's end)."""
    head_size = _RECORD_HEAD.size + 4 * len(fields) + 4
    n_chunks = offsets.size
    position = start
    fh.seek(position)
    while True:
        head = fh.read(head_size)
        if len(head) < head_size:
            return position
        magic, k, rows = _RECORD_HEAD.unpack(head[: _RECORD_HEAD.size])
        (head_crc,) = struct.unpack("<I", head[-4:])
        if magic != _RECORD_MAGIC or zlib.crc32(head[:-4]) & 0xFFFFFFFF != head_crc:
            return position
        first, stop = chunk_range(n_poses, chunk_size, k)
        expected_rows = max(0, stop - first)
        if k >= n_chunks or rows != expected_rows:
            return position
        field_crcs = struct.unpack(f"<{len(fields)}I", head[_RECORD_HEAD.size : -4])
        for f, want in zip(fields, field_crcs, strict=True):
            left = f.row_bytes * rows
            crc = 0
            while left:
                block = fh.read(min(left, _READ_BYTES))
                if not block:
                    return position
                crc = zlib.crc32(block, crc)
                left -= len(block)
            if crc & 0xFFFFFFFF != want:
                return position
        if offsets[k] < 0:
            offsets[k] = position + head_size
            crcs[k] = field_crcs
        position = fh.tell()


__all__ = [
    "DEFINITION_ATTR",
    "HEADER_ALLOWANCE",
    "MAGIC",
    "Field",
    "WorkFile",
    "estimate_bytes",
    "header_image",
    "read_header_image",
    "work_progress",
    "work_to_resume",
]
