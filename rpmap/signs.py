"""Sign vectors of the drive forces and their indices.

Index rule (shared by every rpmap module and file): n drives give S = 2**n sign vectors, index k in
[0, S). Drive i (0-based) has sign -1 iff bit (n-1-i) of k is set, i.e. the string of k is its n-bit
binary with 0 -> '+' and 1 -> '-' read left to right: '+-+-' is k = 0b0101 = 5. Index k and
S-1-k are s and -s; k < S/2 exactly when drive 0 is '+' (the *canonical half*).
"""

from __future__ import annotations

import re

import numpy as np
import numpy.typing as npt

from rpmap.errors import PoseError

__all__ = [
    "INDEX_RULE",
    "MAX_DRIVES",
    "admissible_canonical",
    "admissible_indices",
    "admissible_mask",
    "canonical_index",
    "expand_canonical",
    "fixed_signs_text",
    "mirror_index",
    "parse_sign",
    "sign_index",
    "sign_matrix",
    "sign_string",
]

INDEX_RULE = (
    "drive i (0-based) has sign -1 iff bit (n-1-i) of the index is set: the n-bit binary of the "
    "index read left to right with 0 -> '+', 1 -> '-' ('+-+-' is 5); k and 2**n-1-k are s and -s"
)

#: Largest number of drives the sign-vector helpers accept (2**24 sign vectors).
MAX_DRIVES = 24

_TOKEN_SPLIT = re.compile(r"[\s,;]+")


def _check_n(n: int) -> int:
    if not isinstance(n, int | np.integer) or not 1 <= int(n) <= MAX_DRIVES:
        raise PoseError(f"number of drives must be an integer in 1..{MAX_DRIVES}, got {n!r}")
    return int(n)


def sign_matrix(n: int) -> npt.NDArray[np.int8]:
    """All 2**n sign vectors in index order.

    Returns
    -------
    numpy.ndarray
        Shape (2**n, n), int8, entries +1 / -1; row k is the sign vector of index k.
    """
    n = _check_n(n)
    k = np.arange(2**n, dtype=np.int64)[:, None]
    bits = (k >> np.arange(n - 1, -1, -1, dtype=np.int64)) & 1
    return (1 - 2 * bits).astype(np.int8)


def drive_bits(n: int) -> npt.NDArray[np.int64]:
    """Shape (n,) int64: the bit of drive i in a sign index, 2**(n−1−i) ('-' sets it)."""
    return np.int64(1) << np.arange(n - 1, -1, -1, dtype=np.int64)


def sign_vector(k: int, n: int) -> npt.NDArray[np.int8]:
    """The sign vector (n,) int8 of index ``k``: row k of :func:`sign_matrix` without building it."""
    n = _check_n(n)
    bits = (int(k) >> np.arange(n - 1, -1, -1, dtype=np.int64)) & 1
    return (1 - 2 * bits).astype(np.int8)


def sign_string(k: int, n: int) -> str:
    """The '+'/'-' string of sign index ``k`` for ``n`` drives: ``sign_string(5, 4) == '+-+-'``."""
    n = _check_n(n)
    if not 0 <= int(k) < 2**n:
        raise PoseError(f"sign index {k} out of range [0, {2**n}) for {n} drives")
    return format(int(k), f"0{n}b").replace("0", "+").replace("1", "-")


def sign_index(signs: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Indices of sign vectors, vectorised.

    Parameters
    ----------
    signs
        Shape (..., n): entries whose sign is taken (< 0 is '-', anything else '+').

    Returns
    -------
    numpy.ndarray
        Shape (...,), int64 indices in [0, 2**n).
    """
    s = np.asarray(signs)
    n = s.shape[-1]
    return (s < 0).astype(np.int64) @ drive_bits(n)


def parse_sign(text: str, n: int) -> int:
    """Index of a sign vector written as text.

    Accepted forms: ``'+-+-'``, ``'[+1 -1 +1 -1]'``, ``'1,-1,1,-1'`` (brackets optional, tokens
    separated by spaces, commas or semicolons; tokens ``+1``, ``1``, ``-1``, ``+``, ``-``).

    Raises
    ------
    PoseError
        Text that is not a sign vector of length ``n``.
    """
    n = _check_n(n)
    body = str(text).strip()
    if body[:1] in "[(" and body[-1:] in "])" and body:
        body = body[1:-1].strip()
    if body and set(body) <= {"+", "-"}:
        tokens = list(body)
    else:
        tokens = [t for t in _TOKEN_SPLIT.split(body) if t]
    values = {"+": 1, "+1": 1, "1": 1, "-": -1, "-1": -1}
    bad = [t for t in tokens if t not in values]
    if bad or not tokens:
        raise PoseError(
            f"sign vector {text!r}: expected '+'/'-' characters or +1/-1 entries, "
            f"got {bad or text!r}"
        )
    if len(tokens) != n:
        raise PoseError(f"sign vector {text!r} has {len(tokens)} entries, the robot has {n} drives")
    return int(sign_index(np.array([values[t] for t in tokens])))


def mirror_index(k: npt.ArrayLike, n: int) -> npt.NDArray[np.int64]:
    """Index of -s for the index k of s: ``2**n - 1 - k``."""
    return (2 ** _check_n(n) - 1) - np.asarray(k, dtype=np.int64)


def canonical_index(k: npt.ArrayLike, n: int) -> npt.NDArray[np.int64]:
    """Index of whichever of s, -s has drive 0 '+' (the one < 2**(n-1))."""
    k = np.asarray(k, dtype=np.int64)
    return np.minimum(k, mirror_index(k, n))


def expand_canonical(half: npt.ArrayLike) -> np.ndarray:
    """Full table over all 2**n sign vectors from the canonical half, using s good <=> -s good.

    Parameters
    ----------
    half
        Shape (..., 2**(n-1)): values for indices k < 2**(n-1).

    Returns
    -------
    numpy.ndarray
        Shape (..., 2**n): entry k and entry 2**n-1-k both equal ``half[..., k]``.
    """
    half = np.asarray(half)
    return np.concatenate([half, half[..., ::-1]], axis=-1)


def check_fixed_signs(fixed_signs: npt.ArrayLike) -> npt.NDArray[np.int8]:
    """Fixed drive signs as (n,) int8 with entries +1, −1 or 0 (free); PoseError otherwise."""
    fixed = np.asarray(fixed_signs)
    if fixed.ndim != 1 or not np.all(np.isin(fixed, (-1, 0, 1))):
        raise PoseError(f"fixed signs must be a vector of +1, -1 or 0 entries, got {fixed!r}")
    _check_n(fixed.shape[0])
    return fixed.astype(np.int8)


def admissible_mask(fixed_signs: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Shape (2**n,) bool: the sign vectors that agree with the fixed signs (n,) (+1, −1, or 0
    for a free drive); all True when every drive is free. A robot with f fixed drives has
    2**(n−f) admissible sign vectors; a pure cable robot has one, all '+'."""
    fixed = check_fixed_signs(fixed_signs)
    n = fixed.shape[0]
    k = np.arange(2**n, dtype=np.int64)
    minus = drive_bits(n)[fixed < 0]  # bits that must be set ('-')
    plus = drive_bits(n)[fixed > 0]  # bits that must be clear ('+')
    must_set = np.int64(minus.sum()) if minus.size else np.int64(0)
    must_clear = np.int64(plus.sum()) if plus.size else np.int64(0)
    return ((k & must_set) == must_set) & ((k & must_clear) == 0)


def admissible_indices(fixed_signs: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Sorted indices (2**(n−f),) of the sign vectors admissible under the fixed signs (n,)."""
    return np.flatnonzero(admissible_mask(fixed_signs)).astype(np.int64)


def admissible_canonical(admissible: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """The canonical tests an engine must decide to answer the admissible sign vectors.

    Parameters
    ----------
    admissible
        Shape (2**n,) bool: the sign vectors wanted (e.g. :func:`admissible_mask`).

    Returns
    -------
    numpy.ndarray
        Shape (2**(n−1),) bool: entry k (drive 0 '+') is True when s_k or −s_k (index
        2**n − 1 − k) is admissible. With one drive fixed or more, exactly one of s, −s is
        admissible, so a robot with f ≥ 1 fixed drives needs 2**(n−f) of the 2**(n−1) tests.
    """
    wanted = np.asarray(admissible, dtype=bool)
    S = wanted.shape[0] if wanted.ndim == 1 else 0
    if S < 2 or S & (S - 1):
        raise PoseError(
            f"admissible sign vectors: expected a (2**n,) bool vector, got shape {wanted.shape}"
        )
    return wanted[: S // 2] | wanted[::-1][: S // 2]


def fixed_signs_text(fixed_signs: npt.ArrayLike) -> str:
    """The fixed signs as one string, '+'/'-' for fixed drives and '*' for free ones
    (``'++*'``): how files and plots say which drives are fixed."""
    fixed = check_fixed_signs(fixed_signs)
    return "".join({1: "+", -1: "-", 0: "*"}[int(s)] for s in fixed)
