"""Compiled kernels (numba) behind :mod:`rpmap.areas` and the map finalize of :mod:`rpmap.io.areas`.

Imported lazily (numba takes a while to import): nothing outside :mod:`rpmap.areas` and
:mod:`rpmap.io.areas` imports this module. Every kernel is ``nogil`` so that callers may run
several at once in threads. The pure-scipy :func:`rpmap.areas.label_areas` is the tested
reference of :func:`label_cells`.

Labels are *union-find* labels over the C-order grid: each good cell is joined to its backward
face neighbours (one step back along one axis), and along a wrapping axis of size ≥ 3 the cell at
index -1 is joined to the cell at index 0 of the same line (also earlier in C order). A cell with
no good earlier neighbour opens a new provisional label, so provisional labels increase with the
first cell, the smallest label of a set is the one its first cell opened, and renumbering the
roots (kept as the smallest label of their set) in increasing order gives 1..n_areas in order of
each area's first pose in C order — the numbering of :func:`rpmap.areas.label_areas`.
"""

from __future__ import annotations

import numpy as np

from rpmap._numba import njit


@njit(cache=True, nogil=True)
def _find(parent, i):
    """Root of label i (path halving); roots are the smallest label of their set."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True, nogil=True)
def _union(parent, root, label):
    """Join the set of ``label`` to the set rooted at ``root`` (0: none yet); return the new root."""
    r = _find(parent, label)
    if root == 0 or r == root:
        return r
    if r < root:
        parent[root] = r
        return r
    parent[r] = root
    return root


@njit(cache=True, nogil=True)
def _label_provisional(packed, byte, bit, shape, wraps, labels):
    """Provisional labels of :func:`label_cells` in ``labels`` (the root of each cell's set at
    the time it was visited) and the union-find ``parent`` over labels 0..n: (parent, n)."""
    d = shape.shape[0]
    P = packed.shape[0]
    mask = np.uint8(1 << bit)
    parent = np.empty(P + 1, dtype=np.int32)
    parent[0] = 0
    n = 0
    if P == 0:
        return parent, 0
    strides = np.empty(d, dtype=np.int64)
    step = 1
    for ax in range(d - 1, -1, -1):
        strides[ax] = step
        step *= shape[ax]
    line = shape[d - 1]  # cells along the last axis, processed as one run
    line_seam = wraps[d - 1] and line >= 3
    coord = np.zeros(d, dtype=np.int64)  # of the line's first cell (coord[d-1] stays 0)
    offsets = np.empty(2 * d, dtype=np.int64)  # backward neighbours of every cell of the line
    n_lines = P // line
    for line_index in range(n_lines):
        base = line_index * line
        m = 0
        for ax in range(d - 1):
            c = coord[ax]
            if c > 0:
                offsets[m] = strides[ax]
                m += 1
            if c == shape[ax] - 1 and wraps[ax] and shape[ax] >= 3:
                offsets[m] = c * strides[ax]
                m += 1
        # root of the previous cell of the line, 0 when it is not good (np.int64: numba would
        # compile _union once more for the literal 0)
        root = np.int64(0)
        for t in range(line):
            i = base + t
            if not (packed[i, byte] & mask):
                labels[i] = 0
                root = np.int64(0)
                continue
            left_good = root != 0
            for q in range(m):
                j = i - offsets[q]
                lj = labels[j]
                # when the left cell and its neighbour j - 1 are both good they are joined
                # already (through the left cell), so j needs no union
                if lj != 0 and lj != root and not (left_good and labels[j - 1] != 0):
                    root = _union(parent, root, lj)
            if line_seam and t == line - 1:
                lj = labels[base]
                if lj != 0 and lj != root:
                    root = _union(parent, root, lj)
            if root == 0:
                n += 1
                parent[n] = n
                root = n
            labels[i] = root
        # first cell of the next line
        ax = d - 2
        while ax >= 0:
            coord[ax] += 1
            if coord[ax] < shape[ax]:
                break
            coord[ax] = 0
            ax -= 1
    return parent, n


@njit(cache=True, nogil=True)
def label_cells(packed, byte, bit, shape, wraps, labels):
    """Label the face-connected areas of bit ``bit`` of byte column ``byte`` of ``packed``.

    Parameters
    ----------
    packed
        Shape (P, B) uint8: one row per cell of the grid ``shape`` in C order; the cell is good
        where ``(packed[p, byte] >> bit) & 1``.
    shape
        Shape (d,) int64: the grid, prod(shape) = P, d ≥ 1.
    wraps
        Shape (d,) bool: index 0 and -1 of the axis are face neighbours (sizes < 3 add nothing).
    labels
        Shape (P,) int32, written: 0 outside areas, else 1..n_areas by first cell in C order.

    Returns
    -------
    int
        n_areas.
    """
    parent, n = _label_provisional(packed, byte, bit, shape, wraps, labels)
    new_id = np.empty(n + 1, dtype=np.int32)
    count = _renumber_into(parent, n, new_id)
    for i in range(labels.shape[0]):
        labels[i] = new_id[labels[i]]
    return count


@njit(cache=True, nogil=True)
def label_cells_shuffled(packed, byte, bit, shape, wraps, n_values):
    """:func:`label_cells`, returning what a chunk of the labels dataset needs in one pass:
    (n_areas, sizes (n_areas,) int64, the labels as HDF5's shuffle filter leaves them: int32
    padded with zeros to n_values, little-endian bytes, the n_values lowest bytes first)."""
    P = packed.shape[0]
    labels = np.empty(P, dtype=np.int32)
    parent, n = _label_provisional(packed, byte, bit, shape, wraps, labels)
    new_id = np.empty(n + 1, dtype=np.int32)
    count = _renumber_into(parent, n, new_id)
    sizes = np.zeros(count + 1, dtype=np.int64)
    out = np.zeros(4 * n_values, dtype=np.uint8)
    for i in range(P):
        x = new_id[labels[i]]
        sizes[x] += 1
        u = np.uint32(x)
        out[i] = u & 255
        out[n_values + i] = (u >> 8) & 255
        out[2 * n_values + i] = (u >> 16) & 255
        out[3 * n_values + i] = (u >> 24) & 255
    return count, sizes[1:], out


@njit(cache=True, nogil=True)
def _renumber_into(parent, n, new_id):
    """new_id[l] = 1..count for labels 1..n by increasing root (roots: the smallest of their set)."""
    new_id[0] = 0
    count = 0
    for label in range(1, n + 1):
        p = parent[label]
        if p == label:
            count += 1
            new_id[label] = count
        else:
            new_id[label] = new_id[p]  # p < label: already final
    return count


@njit(cache=True, nogil=True)
def renumber(parent):
    """Shape (L,) int32 new ids of labels 0..L-1 (0 stays 0) and their count, for a union-find
    ``parent`` whose roots are the smallest label of their set."""
    n = parent.shape[0] - 1
    new_id = np.empty(n + 1, dtype=np.int32)
    count = _renumber_into(parent, n, new_id)
    return new_id, count


@njit(cache=True, nogil=True)
def join_labels(parent, a, b):
    """Union the labels a[i] and b[i] where both are > 0 (same-shape int arrays of labels)."""
    for i in range(a.shape[0]):
        x = a[i]
        y = b[i]
        if x > 0 and y > 0:
            _union(parent, np.int64(_find(parent, x)), y)  # the types of _label_provisional


@njit(cache=True, nogil=True)
def map_labels(labels, new_id, offset):
    """In place: labels[i] = new_id[labels[i] + offset] where labels[i] > 0."""
    for i in range(labels.shape[0]):
        x = labels[i]
        if x > 0:
            labels[i] = new_id[x + offset]


@njit(cache=True, nogil=True)
def count_sizes(labels, n):
    """Shape (n,) int64: cells of labels 1..n."""
    sizes = np.zeros(n + 1, dtype=np.int64)
    for i in range(labels.shape[0]):
        sizes[labels[i]] += 1
    return sizes[1:]


@njit(cache=True, nogil=True)
def bit_counts_bytes(packed):
    """Shape (8 B,) int64: rows of ``packed`` (P, B) uint8 with bit k = 8 b + i of the row set."""
    P, B = packed.shape
    counts = np.zeros(8 * B, dtype=np.int64)
    for p in range(P):
        for b in range(B):
            v = packed[p, b]
            for i in range(8):
                counts[8 * b + i] += (v >> i) & 1
    return counts


@njit(cache=True, nogil=True)
def bit_counts_words(words):
    """:func:`bit_counts_bytes` of rows viewed as little-endian uint64 words (P, W), B = 8 W.

    Byte-lane counters (SWAR): bit i of every byte of a word is added in one operation, and the
    lanes are flushed before they can overflow (255 rows).
    """
    P, W = words.shape
    counts = np.zeros(64 * W, dtype=np.int64)
    acc = np.zeros((8, W), dtype=np.uint64)
    lane = np.uint64(0x0101010101010101)
    for start in range(0, P, 255):
        for p in range(start, min(P, start + 255)):
            for w in range(W):
                x = words[p, w]
                for i in range(8):
                    acc[i, w] += (x >> np.uint64(i)) & lane
        for i in range(8):
            for w in range(W):
                a = acc[i, w]
                for j in range(8):
                    counts[8 * (8 * w + j) + i] += (a >> np.uint64(8 * j)) & np.uint64(255)
                acc[i, w] = 0
    return counts


@njit(cache=True, nogil=True)
def _reverse_bits64(x):
    x = ((x >> np.uint64(1)) & np.uint64(0x5555555555555555)) | (
        (x & np.uint64(0x5555555555555555)) << np.uint64(1)
    )
    x = ((x >> np.uint64(2)) & np.uint64(0x3333333333333333)) | (
        (x & np.uint64(0x3333333333333333)) << np.uint64(2)
    )
    x = ((x >> np.uint64(4)) & np.uint64(0x0F0F0F0F0F0F0F0F)) | (
        (x & np.uint64(0x0F0F0F0F0F0F0F0F)) << np.uint64(4)
    )
    x = ((x >> np.uint64(8)) & np.uint64(0x00FF00FF00FF00FF)) | (
        (x & np.uint64(0x00FF00FF00FF00FF)) << np.uint64(8)
    )
    x = ((x >> np.uint64(16)) & np.uint64(0x0000FFFF0000FFFF)) | (
        (x & np.uint64(0x0000FFFF0000FFFF)) << np.uint64(16)
    )
    return (x >> np.uint64(32)) | (x << np.uint64(32))


@njit(cache=True, nogil=True)
def mirror_differences_words(words):
    """Shape (W,) uint64: bit k set where bit column k differs from bit column S-1-k in some row,
    S = 64 W, rows viewed as little-endian uint64 words (P, W) (bit k of a row reversed is bit
    S-1-k: the words in reverse order, each bit-reversed)."""
    P, W = words.shape
    acc = np.zeros(W, dtype=np.uint64)
    for p in range(P):
        for w in range(W):
            acc[w] |= words[p, w] ^ _reverse_bits64(words[p, W - 1 - w])
    return acc


@njit(cache=True, nogil=True)
def mirror_differences_bytes(packed, S):
    """Shape (S,) bool: bit column k differs from bit column S-1-k in some row of ``packed``."""
    P = packed.shape[0]
    differs = np.zeros(S, dtype=np.bool_)
    for p in range(P):
        for k in range(S):
            j = S - 1 - k
            x = (packed[p, k >> 3] >> (k & 7)) & 1
            y = (packed[p, j >> 3] >> (j & 7)) & 1
            if x != y:
                differs[k] = True
    return differs


@njit(cache=True, nogil=True)
def sizes_and_shuffle(labels, n, n_values):
    """Area sizes (n,) int64 of labels 1..n, and HDF5's shuffle filter (4 n_values,) uint8 of the
    int32 ``labels`` padded with zeros to n_values (little-endian: all lowest bytes first)."""
    sizes = np.zeros(n + 1, dtype=np.int64)
    out = np.zeros(4 * n_values, dtype=np.uint8)
    for i in range(labels.shape[0]):
        x = labels[i]
        sizes[x] += 1
        u = np.uint32(x)
        out[i] = u & 255
        out[n_values + i] = (u >> 8) & 255
        out[2 * n_values + i] = (u >> 16) & 255
        out[3 * n_values + i] = (u >> 24) & 255
    return sizes[1:], out


@njit(cache=True, nogil=True)
def byte_columns(packed, columns):
    """Shape (len(columns), P) uint8: the byte columns ``columns`` of ``packed`` (P, B), each
    contiguous (labelling one sign vector then reads P bytes, not P rows)."""
    P = packed.shape[0]
    out = np.empty((columns.shape[0], P), dtype=np.uint8)
    for p in range(P):
        for j in range(columns.shape[0]):
            out[j, p] = packed[p, columns[j]]
    return out
