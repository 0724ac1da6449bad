"""Shared types of the anti-backlash feasibility engines: bounds, result, engine protocol.

The test (thesis 4.2.17 with the bounds of 4.2.21): sign vector s is *good* at a pose when

    exists T_as:  J⁺ᵀ D(s) T_as = 0,   T_min <= T_as <= T_max_eff,

with ``T_max_eff = T_max`` where finite and ``MAX_FORCE_RATIO * T_min`` where T_max is infinite.
The test is homogeneous up to the bounds and symmetric: s is good exactly when -s is good, so the
engines decide the canonical half (indices k < 2**(n-1), drive 0 '+') and mirror it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from rpmap._typing import BoolArray, FloatArray, JsonValue
from rpmap.errors import PoseError, RpmapError
from rpmap.signs import MAX_DRIVES, admissible_canonical, expand_canonical, sign_matrix

#: Largest ratio T_as,i / T_min,i allowed where T_max,i is infinite. The thesis's maps used
#: T_min = 1e-6 with no T_max; the unbounded homogeneous test is ill-posed in floating point at
#: symmetric poses (a chamber of width 1e-16 would count as good), so the force ratio is bounded:
#: this reproduces "T_max = 1 for T_min = 1e-6".
MAX_FORCE_RATIO = 1e6


#: A point returned by a solver is accepted as proof of "good" when the equality residual
#: |J⁺ᵀ D(s) T|_inf (unit rows) is <= VERIFY_RTOL * min(T_min) and every bound holds to VERIFY_RTOL
#: relative to that bound.
VERIFY_RTOL = 1e-4


def verify_point(
    A: FloatArray, T: FloatArray | None, lo: FloatArray, hi: FloatArray
) -> bool | BoolArray:
    """True when T (n,) satisfies A T = 0 and lo <= T <= hi within ``VERIFY_RTOL``.

    Parameters
    ----------
    A
        Shape (m, n): equality matrix J⁺ᵀ D(s) with unit rows (zero rows allowed); or (K, m, n)
        for K tests at once.
    T
        Shape (n,) candidate forces (scaled like the bounds), or None; (K, n) with A (K, m, n),
        rows with a non-finite entry (e.g. NaN for "no point") fail.
    lo, hi
        Shape (n,) (or broadcastable to (K, n)): bounds, 0 < lo <= hi.

    Returns
    -------
    bool, or (K,) bool array for a batch
    """
    if T is None:
        return False
    T = np.asarray(T, dtype=np.float64)
    A = np.asarray(A, dtype=np.float64)
    if A.ndim == 3:
        return _verify_points(A, T, lo, hi)
    if T.shape != lo.shape or not np.all(np.isfinite(T)):
        return False
    residual = np.max(np.abs(A @ T), initial=0.0)
    return bool(
        residual <= VERIFY_RTOL * np.min(lo)
        and np.all(T >= lo * (1.0 - VERIFY_RTOL))
        and np.all(T <= hi * (1.0 + VERIFY_RTOL))
    )


def _verify_points(A: FloatArray, T: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """:func:`verify_point` of K tests: A (K, m, n), T (K, n) -> (K,) bool."""
    K, _, n = A.shape
    if T.shape != (K, n):
        return np.zeros(K, dtype=bool)
    lo = np.broadcast_to(lo, (K, n))
    hi = np.broadcast_to(hi, (K, n))
    finite = np.all(np.isfinite(T), axis=1)
    T = np.where(finite[:, None], T, 0.0)
    residual = np.max(np.abs(np.matmul(A, T[:, :, None])[:, :, 0]), axis=1, initial=0.0)
    return (
        finite
        & (residual <= VERIFY_RTOL * np.min(lo, axis=1))
        & np.all(T >= lo * (1.0 - VERIFY_RTOL), axis=1)
        & np.all(T <= hi * (1.0 + VERIFY_RTOL), axis=1)
    )


def polish_point(
    A: FloatArray, T: FloatArray | None, lo: FloatArray, hi: FloatArray
) -> FloatArray | None:
    """A solver's approximate point turned into one that :func:`verify_point` can accept, or None.

    Solvers meet their tolerances in absolute terms (HiGHS: 1e-10 on the rows, piqp/clarabel
    ~1e-8 on the bounds), while :func:`verify_point` asks for a residual below
    ``VERIFY_RTOL * min(lo)``: when ``lo / hi`` is small (T_min = 1e-6 against T_max = 20 gives
    lo = 5e-8 for forces scaled to <= 1) a correct point fails the check. The test is homogeneous
    (A T = 0 is a cone), so the point is repaired exactly instead of loosening the tolerance:
    T is projected onto null(A) (least squares, residual ~1e-16 |T|) and, if every entry is then
    > 0, scaled by ``max(lo / T)`` so that its smallest entry relative to its bound is exactly
    the bound. The caller must still run :func:`verify_point` on the result (the upper bounds
    may fail).

    Parameters
    ----------
    A
        Shape (m, n): equality matrix J⁺ᵀ D(s) with unit rows (zero rows allowed).
    T
        Shape (n,) candidate forces (scaled like the bounds), or None.
    lo, hi
        Shape (n,): bounds, 0 < lo <= hi.

    Returns
    -------
    numpy.ndarray or None
        Shape (n,): the polished point, or None when T is missing, not finite, or not strictly
        positive after the projection. With A (K, m, n) and T (K, n): (K, n), NaN rows where a
        single call would give None.
    """
    if T is None:
        return None
    T = np.asarray(T, dtype=np.float64)
    A = np.asarray(A, dtype=np.float64)
    if A.ndim == 3:
        return _polish_points(A, T, lo, hi)
    if T.shape != lo.shape or not np.all(np.isfinite(T)):
        return None
    correction, *_ = np.linalg.lstsq(A.T, T, rcond=None)  # A.T w ~ T: the row-space part of T
    T = T - A.T @ correction
    if not np.all(T > 0):
        return None
    return T * float(np.max(lo / T))


def _polish_points(A: FloatArray, T: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """:func:`polish_point` of K tests: A (K, m, n), T (K, n) -> (K, n), NaN rows for None.

    The row-space part of T is removed with the SVD of A and the cut-off of ``numpy.linalg.lstsq``
    (``rcond=None``: singular values <= eps * max(m, n) * largest count as zero).
    """
    K, m, n = A.shape
    out = np.full((K, n), np.nan)
    if T.shape != (K, n) or K == 0:
        return out
    lo = np.broadcast_to(lo, (K, n))
    finite = np.all(np.isfinite(T), axis=1)
    T = np.where(finite[:, None], T, 0.0)
    _, singular_values, Vt = np.linalg.svd(A, full_matrices=False)  # Vt (K, min(m, n), n)
    cutoff = np.finfo(np.float64).eps * max(m, n) * singular_values[:, :1]
    coefficients = np.matmul(Vt, T[:, :, None])[:, :, 0] * (singular_values > cutoff)
    T = T - np.matmul(coefficients[:, None, :], Vt)[:, 0, :]
    positive = finite & np.all(T > 0, axis=1)
    ratio = np.max(lo[positive] / T[positive], axis=1)
    out[positive] = T[positive] * ratio[:, None]
    return out


#: Relative rounding allowance of a Farkas certificate: each entry of c = Aᵀy is taken to be
#: anywhere within ``FARKAS_RTOL * (|A|ᵀ|y|)_i`` of its computed value (the rounding of the
#: product is <= m * 1.1e-16 of that for m <= 16 rows: a margin of ~500), and the bound on c·T
#: must clear zero by ``FARKAS_RTOL`` of the sum of its terms.
FARKAS_RTOL = 1e-12


def verify_infeasibility(
    A: FloatArray, y: FloatArray | None, lo: FloatArray, hi: FloatArray
) -> bool | BoolArray:
    """True when y (m,) proves that no T has A T = 0 and lo <= T <= hi (Farkas' lemma).

    Every such T has c·T = yᵀ A T = 0 for c = Aᵀy; if c·T > 0 over the whole box, i.e.
    ``sum_i min(c_i lo_i, c_i hi_i) > 0``, no T of the box solves A T = 0 (likewise with -c, so
    the solver's dual sign convention does not matter). The rounding of c is accounted for
    entry by entry (see ``FARKAS_RTOL``): an entry that is zero up to rounding is taken at its
    worst sign, where it costs ``(rounding) * hi_i``. (The previous rule compared the bound with
    ``FARKAS_RTOL * sum_i |c_i| hi_i``; with ``lo / hi`` below FARKAS_RTOL, e.g. the octapod's
    T_min / T_max = 5e-10, it rejected every valid certificate and the QP engine left the test
    undecided.)

    Parameters
    ----------
    A
        Shape (m, n): equality matrix J⁺ᵀ D(s) with unit rows; or (K, m, n) for K tests at once.
    y
        Shape (m,): candidate certificate (e.g. a solver's equality dual), or None; (K, m) with
        A (K, m, n), rows with a non-finite entry fail.
    lo, hi
        Shape (n,) (or broadcastable to (K, n)): bounds, 0 < lo <= hi.

    Returns
    -------
    bool, or (K,) bool array for a batch
    """
    if y is None:
        return False
    y = np.asarray(y, dtype=np.float64)
    A = np.asarray(A, dtype=np.float64)
    if A.ndim == 3:
        return _verify_certificates(A, y, lo, hi)
    if y.shape != (A.shape[0],) or not np.all(np.isfinite(y)):
        return False
    c = A.T @ y
    rounding = FARKAS_RTOL * (np.abs(A).T @ np.abs(y))
    for direction in (c, -c):
        worst = direction - rounding  # a lower bound on the exact entry
        terms = np.minimum(worst * lo, worst * hi)  # min over [lo_i, hi_i] of worst_i T_i
        bottom = float(np.sum(terms))
        if bottom > 0 and bottom > FARKAS_RTOL * float(np.sum(np.abs(terms))):
            return True
    return False


def _verify_certificates(A: FloatArray, y: FloatArray, lo: FloatArray, hi: FloatArray) -> BoolArray:
    """:func:`verify_infeasibility` of K tests: A (K, m, n), y (K, m) -> (K,) bool."""
    K, m, n = A.shape
    if y.shape != (K, m):
        return np.zeros(K, dtype=bool)
    finite = np.all(np.isfinite(y), axis=1)
    y = np.where(finite[:, None], y, 0.0)
    c = np.matmul(y[:, None, :], A)[:, 0, :]  # (K, n): Aᵀy per test
    rounding = FARKAS_RTOL * np.matmul(np.abs(y)[:, None, :], np.abs(A))[:, 0, :]
    proved = np.zeros(K, dtype=bool)
    for direction in (c, -c):
        worst = direction - rounding
        terms = np.minimum(worst * lo, worst * hi)
        bottom = np.sum(terms, axis=1)
        proved |= (bottom > 0) & (bottom > FARKAS_RTOL * np.sum(np.abs(terms), axis=1))
    return proved & finite


#: Outcome codes of one (pose, sign vector) test.
GOOD, NOT_GOOD, UNDECIDED = 1, 0, -1


def classify_solutions(
    A: FloatArray,
    T: FloatArray,
    y: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    certify: Callable[..., bool | BoolArray] = verify_infeasibility,
) -> np.ndarray:
    """Outcome of K solved tests, each proved by us, never taken on the solver's word.

    Per test: the certificate first (exact; ``certify``, :func:`verify_infeasibility` by default,
    called once on the whole batch) -> NOT_GOOD; else the point as returned, or polished
    (:func:`polish_point`), verified by :func:`verify_point` -> GOOD; else UNDECIDED.

    Parameters
    ----------
    A
        Shape (K, m, n): equality matrices J⁺ᵀ D(s) with unit rows.
    T
        Shape (K, n): the solvers' points (NaN rows: none).
    y
        Shape (K, m): the solvers' equality duals (NaN rows: none).
    lo, hi
        Shape (n,): scaled bounds.

    Returns
    -------
    numpy.ndarray
        Shape (K,) int8: GOOD, NOT_GOOD or UNDECIDED.
    """
    K = A.shape[0]
    outcome = np.full(K, UNDECIDED, dtype=np.int8)
    certified = np.broadcast_to(np.asarray(certify(A, y, lo, hi), dtype=bool), (K,))
    outcome[certified] = NOT_GOOD
    rest = np.flatnonzero(~certified)
    if rest.size:
        good = np.asarray(verify_point(A[rest], T[rest], lo, hi), dtype=bool)  # (K',) here
        unproved = rest[~good]
        if unproved.size:
            polished = polish_point(A[unproved], T[unproved], lo, hi)
            good[~good] = verify_point(A[unproved], polished, lo, hi)
        outcome[rest[good]] = GOOD
    return outcome


@dataclass(frozen=True)
class DriveBounds:
    """Bounds of the anti-backlash forces T_as = D(s) T_a (drive units: N or N·m).

    Parameters
    ----------
    T_min
        Shape (n,): lower bounds, finite and > 0 (the backlash reserve).
    T_max
        Shape (n,): upper bounds, >= T_min, ``inf`` allowed (then ``MAX_FORCE_RATIO * T_min``
        is used, see :attr:`T_max_eff`).
    """

    T_min: FloatArray
    T_max: FloatArray

    def __post_init__(self) -> None:
        T_min = np.array(self.T_min, dtype=np.float64).reshape(-1)
        T_max = np.array(self.T_max, dtype=np.float64).reshape(-1)
        if T_max.size == 1 and T_min.size > 1:
            T_max = np.full_like(T_min, T_max[0])
        if T_min.size == 0 or T_min.size > MAX_DRIVES:
            raise RpmapError(f"drive bounds: need 1..{MAX_DRIVES} drives, got {T_min.size}")
        if T_max.shape != T_min.shape:
            raise RpmapError(
                f"drive bounds: T_min has {T_min.size} entries, T_max has {T_max.size}"
            )
        if not (np.all(np.isfinite(T_min)) and np.all(T_min > 0)):
            raise RpmapError(f"drive bounds: T_min must be finite and > 0, got {T_min.tolist()}")
        if np.any(np.isnan(T_max)) or np.any(T_max < T_min):
            raise RpmapError(
                f"drive bounds: T_max must be >= T_min (inf allowed), got {T_max.tolist()}"
            )
        T_min.setflags(write=False)
        T_max.setflags(write=False)
        object.__setattr__(self, "T_min", T_min)
        object.__setattr__(self, "T_max", T_max)

    @property
    def n(self) -> int:
        """Number of drives."""
        return int(self.T_min.size)

    @property
    def T_max_eff(self) -> FloatArray:
        """Shape (n,): T_max where finite, else ``MAX_FORCE_RATIO * T_min``."""
        return np.where(np.isfinite(self.T_max), self.T_max, MAX_FORCE_RATIO * self.T_min)


@dataclass(frozen=True)
class FeasibilityResult:
    """Outcome of the anti-backlash test for every pose and every sign vector.

    Attributes
    ----------
    good
        Shape (P, 2**n) bool: s is good at the pose (decided yes).
    undecided
        Shape (P, 2**n) bool: the solver stopped early or failed even after a retry; such entries
        are never reported as good, and must not be read as "not good".
    engine
        Name of the engine that produced the result.
    solver
        Solver (or method) used first, "" for the solver-free nullspace engine.
    n_solves
        Number of solver calls (first attempts and retries).
    n_retries
        Number of (pose, canonical sign) pairs retried with the fallback solver/method.
    """

    good: BoolArray
    undecided: BoolArray
    engine: str
    solver: str = ""
    n_solves: int = 0
    n_retries: int = 0
    stats: dict = field(default_factory=dict)

    @classmethod
    def from_canonical(
        cls,
        good_half: BoolArray,
        undecided_half: BoolArray,
        engine: str,
        solver: str = "",
        n_solves: int = 0,
        n_retries: int = 0,
        stats: dict[str, Any] | None = None,
    ) -> FeasibilityResult:
        """Build the full result from the canonical half (P, 2**(n-1)) by s <=> -s symmetry."""
        return cls(
            good=expand_canonical(np.asarray(good_half, dtype=bool)),
            undecided=expand_canonical(np.asarray(undecided_half, dtype=bool)),
            engine=engine,
            solver=solver,
            n_solves=n_solves,
            n_retries=n_retries,
            stats={} if stats is None else stats,
        )

    @property
    def n_poses(self) -> int:
        return int(self.good.shape[0])

    @property
    def n_signs(self) -> int:
        return int(self.good.shape[1])

    @property
    def n_undecided(self) -> int:
        """Number of undecided (pose, sign vector) entries, mirrored pairs counted twice."""
        return int(np.count_nonzero(self.undecided))

    def check(self) -> None:
        """Raise :class:`RpmapError` unless the result is consistent.

        Consistent: equal (P, 2**n) shapes, no entry both good and undecided, and the s / -s
        symmetry ``good[:, k] == good[:, 2**n - 1 - k]`` (same for ``undecided``).
        """
        if self.good.shape != self.undecided.shape or self.good.ndim != 2:
            raise RpmapError(
                f"feasibility result: shapes {self.good.shape} and {self.undecided.shape} differ"
            )
        S = self.good.shape[1]
        if S < 2 or S & (S - 1):
            raise RpmapError(f"feasibility result: {S} sign vectors is not a power of two >= 2")
        if np.any(self.good & self.undecided):
            raise RpmapError("feasibility result: entries both good and undecided")
        if np.any(self.good != self.good[:, ::-1]) or np.any(
            self.undecided != self.undecided[:, ::-1]
        ):
            raise RpmapError("feasibility result: s and -s disagree")


class FeasibilityEngine(Protocol):
    """What every engine declares: the runner (:mod:`rpmap.jobs`) and the CLI use nothing else.

    Attributes
    ----------
    name
        Registry key (:data:`rpmap.feasibility.ENGINES`), stored with every map.
    solver
        Solver (or method) of the first attempt, "" for a solver-free engine.
    max_force_ratio
        T_max_eff / T_min where T_max is infinite (stored with every map).
    """

    @property
    def name(self) -> str: ...

    @property
    def solver(self) -> str: ...

    @property
    def max_force_ratio(self) -> float: ...

    def settings(self) -> dict[str, JsonValue]:
        """Everything else that defines the engine's answers (named tolerances, method, solver
        options; JSON values), stored as provenance and compared on ``--resume``."""
        ...

    def runs_in_threads(self, n: int, m: int) -> bool:
        """True when :meth:`test_bits` with ``compiled=True`` does all its work in nogil compiled
        kernels for n drives and m coordinates (the runner then uses threads, not processes)."""
        ...

    def seconds_per_pose(self, n: int, m: int, compiled: bool = True) -> float:
        """Rough wall time of one pose on the reference machine (benchmarks/RESULTS.md),
        kinematics included, for the cost model (:mod:`rpmap.jobs.cost`)."""
        ...

    def solves_per_pose(self, n: int) -> int:
        """Solver problems per pose (one per canonical sign vector), 0 for a solver-free engine."""
        ...

    def test(
        self, jacobians: FloatArray, bounds: DriveBounds, admissible: BoolArray | None = None
    ) -> FeasibilityResult:
        """Decide every sign vector at every pose; ``jacobians`` (P, n, m) J⁺ = dΦ/dX.

        ``admissible`` (2**n,) bool, or None for all: the sign vectors the caller will read (those
        that agree with fixed drive signs, :func:`rpmap.signs.admissible_mask`). An engine may
        skip a canonical test when neither s nor −s is admissible
        (:func:`rpmap.signs.admissible_canonical`); the entries of a skipped test are False (not
        good, not undecided). The entries of the admissible sign vectors are the same with or
        without it, bit for bit."""
        ...

    def test_bits(
        self,
        jacobians: FloatArray,
        bounds: DriveBounds,
        compiled: bool = True,
        admissible: BoolArray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`test` bit-packed, as stored in a map: good and undecided, each
        (P, ceil(2**n / 8)) uint8, bit order "little" (bit k of a row is sign vector k), never
        both set. ``compiled``: the compiled kernels may be used (same answers);
        ``admissible``: as for :meth:`test` (the caller clears the other bits)."""
        ...


def pack_bits(good: BoolArray, undecided: BoolArray) -> tuple[np.ndarray, np.ndarray]:
    """(P, S) good and undecided tables -> bit-packed (P, ceil(S / 8)) uint8 (bit order
    "little"), good cleared where undecided; for :meth:`FeasibilityEngine.test_bits`."""
    g = np.asarray(good, dtype=bool)
    u = np.asarray(undecided, dtype=bool)
    return (
        np.packbits(g & ~u, axis=-1, bitorder="little"),
        np.packbits(u, axis=-1, bitorder="little"),
    )


def pack_result(result: FeasibilityResult) -> tuple[np.ndarray, np.ndarray]:
    """:func:`pack_bits` of a result's ``good`` and ``undecided`` tables."""
    return pack_bits(result.good, result.undecided)


class OneSolvePerSign:
    """What the solver engines (qp, lp) share: one solve per pose and canonical sign vector
    under the interpreter — its cost model and the bit-packed :meth:`test_bits`. A subclass sets
    :attr:`seconds_per_solve` and implements :meth:`test`."""

    #: Wall time of one solve on this project's machine (measured; see the engine's module), s.
    seconds_per_solve: float = 1e-4

    def runs_in_threads(self, n: int, m: int) -> bool:
        """False: the solvers hold the interpreter (worker processes)."""
        return False

    def seconds_per_pose(self, n: int, m: int, compiled: bool = True) -> float:
        """:attr:`seconds_per_solve` per canonical sign vector."""
        return self.seconds_per_solve * 2.0 ** (n - 1)

    def solves_per_pose(self, n: int) -> int:
        """One solve per canonical sign vector: 2**(n − 1)."""
        return 2 ** (n - 1)

    def test(
        self, jacobians: FloatArray, bounds: DriveBounds, admissible: BoolArray | None = None
    ) -> FeasibilityResult:
        raise NotImplementedError

    def test_bits(
        self,
        jacobians: FloatArray,
        bounds: DriveBounds,
        compiled: bool = True,
        admissible: BoolArray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`test`, bit-packed (see :meth:`FeasibilityEngine.test_bits`)."""
        return pack_result(self.test(jacobians, bounds, admissible))


def check_jacobians(jacobians: npt.ArrayLike, bounds: DriveBounds) -> FloatArray:
    """Validate the engines' input and return it as a float64 (P, n, m) array.

    Raises
    ------
    PoseError
        Wrong shape, n different from the bounds, m >= n, or non-finite entries (unreachable
        poses must be masked by the caller before testing).
    """
    J = np.asarray(jacobians, dtype=np.float64)
    if J.ndim != 3:
        raise PoseError(f"jacobians must have shape (P, n, m), got {J.shape}")
    _, n, m = J.shape
    if n != bounds.n:
        raise PoseError(f"jacobians have {n} drives (rows), the drive bounds have {bounds.n}")
    if not 1 <= m < n:
        raise PoseError(f"anti-backlash test needs 1 <= m < n (redundant drives), got n={n}, m={m}")
    bad = ~np.all(np.isfinite(J), axis=(1, 2))
    if np.any(bad):
        raise PoseError(
            f"jacobians are not finite at {int(bad.sum())} of {J.shape[0]} poses (first: pose "
            f"{int(np.flatnonzero(bad)[0])}); mask unreachable/singular poses before testing"
        )
    return J


def normalised_equality_rows(J: FloatArray) -> FloatArray:
    """J⁺ᵀ with each row scaled to unit length (zero rows kept), shape (P, m, n).

    Scaling an equality row does not change the solutions of J⁺ᵀ D(s) T = 0; it makes a solver's
    absolute residual tolerance mean the same thing for every row.
    """
    A = np.swapaxes(J, 1, 2)
    norms = np.linalg.norm(A, axis=2, keepdims=True)
    return A / np.where(norms > 0, norms, 1.0)


#: One attempt at a (pose, sign) test: (A (m, n) = J⁺ᵀD(s) with unit rows, lo, hi) →
#: (outcome, unconfirmed) with outcome 1 good, 0 not good, −1 undecided, and ``unconfirmed`` True
#: when the solver claimed infeasibility without a certificate that checked.
Attempt = Callable[[FloatArray, FloatArray, FloatArray], tuple[int, bool]]


@functools.cache
def canonical_signs(n: int) -> FloatArray:
    """Shape (2**(n−1), n) float, read-only: the canonical sign vectors (drive 0 '+')."""

    signs = sign_matrix(n)[: 2 ** (n - 1)].astype(np.float64)
    signs.setflags(write=False)
    return signs


@dataclass(frozen=True)
class ScaledTests:
    """The tests of a batch of poses in the solvers' scaling (see the engines' docstrings).

    Attributes
    ----------
    A
        Shape (P, m, n): J⁺ᵀ with unit rows; the test of canonical sign k is ``A[p] * signs[k]``.
    signs
        Shape (2**(n−1), n) float: the canonical sign vectors (drive 0 '+'), in index order.
    lo, hi
        Shape (n,): T_min and T_max_eff divided by ``max(T_max_eff)`` (forces <= 1: solver
        tolerances become meaningful).
    """

    A: FloatArray
    signs: FloatArray
    lo: FloatArray
    hi: FloatArray

    @classmethod
    def build(cls, jacobians: npt.ArrayLike, bounds: DriveBounds) -> ScaledTests:
        """Check ``jacobians`` (P, n, m) and scale the tests (raises PoseError, see
        :func:`check_jacobians`)."""
        J = check_jacobians(jacobians, bounds)
        scale = float(np.max(bounds.T_max_eff))
        return cls(
            normalised_equality_rows(J),
            canonical_signs(J.shape[1]),
            bounds.T_min / scale,
            bounds.T_max_eff / scale,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """(P, 2**(n−1)): poses and canonical sign vectors."""
        return self.A.shape[0], self.signs.shape[0]


def retry_each_undecided(
    tests: ScaledTests, outcome: np.ndarray, attempts: Sequence[Attempt]
) -> tuple[int, int]:
    """Run ``attempts`` in turn on every test with ``outcome == UNDECIDED``, in place.

    Parameters
    ----------
    outcome
        Shape (P, 2**(n−1)) int8, updated in place (still UNDECIDED when every attempt failed).

    Returns
    -------
    n_solves, n_unconfirmed
        Solver calls made, and how many of them claimed infeasibility without a certificate.
    """
    n_solves = n_unconfirmed = 0
    for p, k in zip(*np.nonzero(outcome == UNDECIDED), strict=True):
        A = tests.A[p] * tests.signs[k]
        result = UNDECIDED
        for attempt in attempts:
            result, unconfirmed = attempt(A, tests.lo, tests.hi)
            n_solves += 1
            n_unconfirmed += bool(unconfirmed)
            if result != UNDECIDED:
                break
        outcome[p, k] = result
    return n_solves, n_unconfirmed


def canonical_tests(admissible: BoolArray | None, n: int) -> BoolArray:
    """Shape (2**(n−1),) bool: the canonical tests to solve for the ``admissible`` sign vectors
    ((2**n,) bool, None: all), :func:`rpmap.signs.admissible_canonical`.

    Raises
    ------
    PoseError
        ``admissible`` is not a (2**n,) vector.
    """
    if admissible is None:
        return np.ones(2 ** (n - 1), dtype=bool)
    wanted = np.asarray(admissible, dtype=bool)
    if wanted.shape != (2**n,):
        raise PoseError(
            f"admissible sign vectors: expected shape ({2**n},) for {n} drives, got {wanted.shape}"
        )
    return admissible_canonical(wanted)


def decide_each_sign(
    jacobians: npt.ArrayLike,
    bounds: DriveBounds,
    attempts: Sequence[Attempt],
    admissible: BoolArray | None = None,
) -> tuple[np.ndarray, int, int, int]:
    """The solver engines' loop: every pose and canonical sign vector (those of
    :func:`canonical_tests` of ``admissible``; the others are NOT_GOOD, never solved), each
    attempt in turn until one decides (the later ones are the retries).

    Returns
    -------
    outcome : (P, 2**(n−1)) int8 — 1 good, 0 not good, −1 undecided after every attempt.
    n_solves, n_retries, n_unconfirmed : counts over all tests.
    """
    tests = ScaledTests.build(jacobians, bounds)
    needed = canonical_tests(admissible, tests.signs.shape[1])
    outcome = np.full(tests.shape, UNDECIDED, dtype=np.int8)
    outcome[:, ~needed] = NOT_GOOD
    n_first = int(np.count_nonzero(outcome == UNDECIDED))
    n_solves, n_unconfirmed = retry_each_undecided(tests, outcome, attempts)
    n_retries = n_solves - n_first
    return outcome, n_solves, n_retries, n_unconfirmed
