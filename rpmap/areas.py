"""Anti-backlash areas: connected sets of good poses on a map grid (thesis 4.2.3).

Connectivity is by **faces**: a grid cell touches its 2·d neighbours that differ by one step along
one axis (``scipy.ndimage.generate_binary_structure(d, 1)``). Diagonal contacts do not join areas:
two good poses touching only at a corner may be separated by a thin bad sliver the grid cannot
resolve, so face connectivity is the conservative choice (it never joins areas a finer grid might
split along an axis). Along an axis that wraps (a full turn of an angle, see :mod:`rpmap.grid`) the
first and last slices are face neighbours too.

Labels are numbered 1..n_areas in order of each area's first pose in C order; 0 is "not good".
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rpmap._typing import IntArray
from rpmap.signs import fixed_signs_text


def _find(parent: np.ndarray, i: int) -> int:
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        parent[i], i = root, parent[i]
    return root


def label_areas(good: npt.ArrayLike, wraps: Sequence[bool]) -> tuple[npt.NDArray[np.int32], int]:
    """Label the connected areas of good poses, face-connected, wrapping along flagged axes.

    Parameters
    ----------
    good
        Shape (*shape): bool, True where the sign vector is good; any number of dimensions ≥ 1.
    wraps
        One bool per axis: True when index 0 and index -1 of that axis are neighbours.

    Returns
    -------
    labels
        Shape (*shape), int32: 0 outside areas, 1..n_areas, numbered by first pose in C order.
    n_areas
        Number of areas.
    """
    from scipy import ndimage

    mask = np.asarray(good, dtype=bool)
    if mask.ndim == 0:
        mask = mask.reshape(1)
    if len(wraps) != mask.ndim:
        raise ValueError(f"wraps has {len(wraps)} entries for a {mask.ndim}-D grid")
    structure = ndimage.generate_binary_structure(mask.ndim, 1)
    labels, n = ndimage.label(mask, structure=structure)
    labels = labels.astype(np.int32, copy=False)
    if n == 0:
        return labels, 0
    parent = np.arange(n + 1, dtype=np.int64)
    merged = False
    for axis, wrap in enumerate(wraps):
        size = mask.shape[axis]
        if not wrap or size < 3:  # sizes 1 and 2: the seam adds no new neighbour
            continue
        first = np.take(labels, 0, axis=axis).reshape(-1)
        last = np.take(labels, size - 1, axis=axis).reshape(-1)
        both = (first > 0) & (last > 0)
        pairs = np.unique(np.stack([first[both], last[both]], axis=1), axis=0)
        for a, b in pairs:
            ra, rb = _find(parent, int(a)), _find(parent, int(b))
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)
                merged = True
    if not merged:
        return labels, int(n)
    roots = np.array([_find(parent, i) for i in range(n + 1)], dtype=np.int64)
    # renumber the roots 1..K in order of first appearance (scipy numbers by first pose, and a
    # root is the smallest label of its set, so sorting the distinct roots keeps that order)
    distinct = np.unique(roots[1:])
    new_id = np.zeros(n + 1, dtype=np.int32)
    new_id[distinct] = np.arange(1, distinct.size + 1, dtype=np.int32)
    relabel = new_id[roots]
    return relabel[labels].astype(np.int32, copy=False), int(distinct.size)


def label_areas_fast(
    good: npt.ArrayLike, wraps: Sequence[bool]
) -> tuple[npt.NDArray[np.int32], int]:
    """:func:`label_areas` by a compiled union-find (numba): the same labels, much faster.

    Parameters and returns as :func:`label_areas`.
    """
    mask = np.asarray(good, dtype=bool)
    if mask.ndim == 0:
        mask = mask.reshape(1)
    if len(wraps) != mask.ndim:
        raise ValueError(f"wraps has {len(wraps)} entries for a {mask.ndim}-D grid")
    packed = np.ascontiguousarray(mask).view(np.uint8).reshape(-1, 1)
    labels, n = label_packed(packed, 0, mask.shape, wraps)
    return labels.reshape(mask.shape), n


def label_packed(
    packed: npt.NDArray[np.uint8], k: int, shape: Sequence[int], wraps: Sequence[bool]
) -> tuple[npt.NDArray[np.int32], int]:
    """Areas of bit column k of packed rows, face-connected (compiled, releases the GIL).

    Parameters
    ----------
    packed
        Shape (P, B) uint8, P = prod(shape): row p holds the bits of pose p (C order), bit k of
        the row (``np.packbits(..., bitorder="little")``) True where the sign vector is good.
    shape, wraps
        The grid and its wrap flags, one per axis.

    Returns
    -------
    labels
        Shape (P,) int32: 0 outside areas, 1..n_areas by first pose in C order.
    n_areas
        Number of areas.
    """
    from rpmap.areas_kernels import label_cells

    labels = np.empty(packed.shape[0], dtype=np.int32)
    byte, bit = divmod(int(k), 8)
    n = label_cells(
        packed,
        byte,
        bit,
        np.asarray(shape, dtype=np.int64),
        np.asarray(wraps, dtype=np.bool_),
        labels,
    )
    return labels, int(n)


def label_shuffled(
    packed: npt.NDArray[np.uint8],
    k: int,
    shape: Sequence[int],
    wraps: Sequence[bool],
    n_values: int,
) -> tuple[int, IntArray, npt.NDArray[np.uint8]]:
    """:func:`label_packed` for writing: (n_areas, area sizes (n_areas,), the int32 labels padded
    with 0 to ``n_values`` and byte-shuffled as HDF5's shuffle filter stores them (4 n_values,))."""
    from rpmap.areas_kernels import label_cells_shuffled

    byte, bit = divmod(int(k), 8)
    n, sizes, shuffled = label_cells_shuffled(
        packed,
        byte,
        bit,
        np.asarray(shape, dtype=np.int64),
        np.asarray(wraps, dtype=np.bool_),
        int(n_values),
    )
    return int(n), sizes, shuffled


class AreaStitcher:
    """Areas of one mask labelled in slabs of whole hyperplanes along axis 0, joined.

    Label each slab on its own (:func:`label_packed` with axis 0 not wrapping), in order, and
    :meth:`add` it; provisional label l of slab j is ``l + offset`` (the areas of the earlier
    slabs come first), so provisional labels increase with the first pose. :meth:`add` joins the
    labels facing each other across the slab boundary (and, at :meth:`finish`, across the seam of
    a wrapping axis 0) in a union-find over provisional labels. :meth:`finish` renumbers the
    roots in increasing order: slab labels mapped through ``new_id[l + offset]`` equal
    :func:`label_areas` of the whole grid. Memory: two hyperplanes of labels and O(provisional
    areas).
    """

    def __init__(self, wrap_first_axis: bool, n_rows: int) -> None:
        self._seam = bool(wrap_first_axis) and n_rows >= 3
        self._parent = np.zeros(1, dtype=np.int32)  # union-find over labels 0..n_provisional
        self._sizes = np.zeros(1, dtype=np.int64)  # (grown by doubling)
        self._first_plane: np.ndarray | None = None
        self._last_plane: np.ndarray | None = None
        self.offsets: list[int] = []
        self.n_provisional = 0

    def add(
        self, n_areas: int, sizes: np.ndarray, first_plane: np.ndarray, last_plane: np.ndarray
    ) -> int:
        """Record the next slab: its area count, area sizes (n_areas,), its first and last
        hyperplane of slab labels (H,) int32. Returns the slab's label offset."""
        from rpmap.areas_kernels import join_labels

        offset = self.n_provisional
        end = offset + int(n_areas) + 1
        if end > self._parent.size:
            grown = max(end, 2 * self._parent.size)
            self._parent = np.concatenate(
                [self._parent[: offset + 1], np.zeros(grown - offset - 1, np.int32)]
            )
            self._sizes = np.concatenate(
                [self._sizes[: offset + 1], np.zeros(grown - offset - 1, np.int64)]
            )
        self._parent[offset + 1 : end] = np.arange(offset + 1, end, dtype=np.int32)
        self._sizes[offset + 1 : end] = sizes
        self.offsets.append(offset)
        self.n_provisional = end - 1
        first = np.where(first_plane > 0, first_plane + offset, 0).astype(np.int32)
        last = np.where(last_plane > 0, last_plane + offset, 0).astype(np.int32)
        if self._last_plane is None:
            self._first_plane = first if self._seam else None  # needed only for the seam
        else:
            join_labels(self._parent, self._last_plane, first)
        self._last_plane = last
        return offset

    def finish(self) -> tuple[npt.NDArray[np.int32], int, IntArray]:
        """new_id (n_provisional + 1,) int32, n_areas, sizes (n_areas,) of the whole grid."""
        from rpmap.areas_kernels import join_labels, renumber

        parent = self._parent[: self.n_provisional + 1]
        if self._seam and self._first_plane is not None:
            join_labels(parent, self._first_plane, self._last_plane)
        new_id, n = renumber(parent)
        provisional_sizes = self._sizes[: self.n_provisional + 1]
        sizes = np.bincount(new_id, weights=provisional_sizes, minlength=int(n) + 1)
        return new_id, int(n), np.rint(sizes[1:]).astype(np.int64)


def area_sizes(labels: npt.ArrayLike, n_areas: int) -> IntArray:
    """Shape (n_areas,): number of poses of areas 1..n_areas."""
    counts = np.bincount(np.asarray(labels).reshape(-1), minlength=n_areas + 1)
    return counts[1 : n_areas + 1].astype(np.int64)


def rank_signs(coverage: npt.ArrayLike) -> IntArray:
    """Sign indices sorted by coverage, descending; ties keep the smaller index first."""
    c = np.asarray(coverage, dtype=float)
    return np.argsort(-c, kind="stable").astype(np.int64)


@dataclass(frozen=True)
class AreaSummary:
    """Per-sign statistics of a map.

    Attributes
    ----------
    n_tested
        Number of tested poses (reachable and not singular).
    good_count
        Shape (S,): tested poses where sign s is good.
    coverage
        Shape (S,): good_count / n_tested (0 when nothing was tested).
    n_areas
        Shape (S,): number of areas of sign s.
    undecided
        Shape (S,): tested poses where the test of s was undecided.
    largest_share
        Shape (S,): size of the largest area of s over n_tested.
    rank
        Shape (S,): sign indices by coverage, descending.
    """

    n_tested: int
    good_count: IntArray
    coverage: npt.NDArray[np.float64]
    n_areas: IntArray
    undecided: IntArray
    largest_share: npt.NDArray[np.float64]
    rank: IntArray


def format_summary(
    summary: AreaSummary,
    sign_strings: Sequence[str],
    n_poses: int,
    n_reachable: int,
    n_singular: int,
    limit: int = 20,
    fixed_signs: npt.ArrayLike | None = None,
) -> str:
    """Plain-text summary table of a map, the best-covered sign vectors first.

    Parameters
    ----------
    limit
        At most this many sign vectors with any good pose are listed (0: all).
    fixed_signs
        Shape (n,): the drives' fixed signs (+1, −1; 0 free), None: all free. With fixed signs
        the count is of the admissible sign vectors, and a line names the fixed drives.
    """
    lines = [
        f"poses: {n_poses}   reachable: {n_reachable}   singular: {n_singular}   "
        f"tested: {summary.n_tested}",
    ]
    n_with = int(np.count_nonzero(summary.good_count))
    n_signs = len(sign_strings)
    if fixed_signs is not None and np.any(fixed_signs):
        n_free = int(np.count_nonzero(np.asarray(fixed_signs) == 0))
        lines.append(
            f"fixed signs: {fixed_signs_text(fixed_signs)} ('*' free); "
            f"admissible sign vectors: {2**n_free}"
        )
        lines.append(f"sign vectors with a good pose: {n_with} of {2**n_free} admissible")
    else:
        lines.append(f"sign vectors with a good pose: {n_with} of {n_signs}")
    width = max(4, max((len(s) for s in sign_strings), default=4))
    header = (
        f"{'rank':>4}  {'sign':<{width}}  {'coverage':>9}  {'areas':>6}  {'largest':>9}  "
        f"{'undecided':>9}"
    )
    lines.append(header)
    lines.append("-" * len(header))
    shown = 0
    for place, k in enumerate(summary.rank, start=1):
        if summary.good_count[k] == 0 and summary.undecided[k] == 0:
            continue
        if limit and shown >= limit:
            lines.append(f"... {n_with - shown} more")
            break
        lines.append(
            f"{place:>4}  {sign_strings[k]:<{width}}  {100 * summary.coverage[k]:>8.2f}%  "
            f"{summary.n_areas[k]:>6d}  {100 * summary.largest_share[k]:>8.2f}%  "
            f"{summary.undecided[k]:>9d}"
        )
        shown += 1
    total_undecided = int(summary.undecided.sum())
    if total_undecided:
        lines.append(f"undecided tests: {total_undecided} (never counted as good)")
    return "\n".join(lines)
