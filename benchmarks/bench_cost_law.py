"""Cost law of the anti-backlash test against n and m, and the fraction of the core's peak it reaches.

    python benchmarks/bench_cost_law.py --plot benchmarks/cost_law.png   # ~8-15 min on 2 cores
    python benchmarks/bench_cost_law.py --quick --plot /tmp/c.png   # smoke test (seconds)

Prints Markdown (benchmarks/RESULTS.md, sections "Cost law" and "Fraction of peak") and draws
the time per pose against n and against m (``--plot``).

*Cost growth.* Random robots with n telescopic legs (UPS on a spatial platform, m = 6; RPR on a
planar platform, m = 3; legs to a point, m = 2 and 3), built as YAML text and loaded with
:func:`rpmap.load_robot_text`; poses from the robot's grid (the first chunk), all reachable and
non-singular. Each case times, with the kernels warmed and the minimum of ``--repeat`` runs:
the map task itself (:func:`rpmap.jobs.areas.evaluate_chunks`, what :func:`rpmap.map_areas`
runs per chunk: kinematics, masks, the engine, bit tables), and the engine alone
(``NullspaceEngine().test_bits`` on the same J⁺). Times are process CPU time (robust on a shared
machine) beside wall time.

*The law* (read from rpmap/feasibility/facets.py, see :func:`facet_law_features`): per pose the
facet method visits K = C(n, m−1) subsets; per subset it builds one facet normal (m determinants
of order m−1 for m ≥ 4, a closed form for m ≤ 3), projects the n generators on it (a = J c), and
marks 2·2^(m−1) bad sign vectors; per pose it takes an SVD and a QR for the bases and clears and
packs a table of 2^n entries. So

    t(n, m) = C(n, m−1) · (A_m + B·n) + D·2^n + S(n, m),

with D·2^n and S measured alone per case (:func:`table_seconds`, :func:`basis_seconds`), A_m and
B fitted by least squares on relative errors; checked by how far each measurement lies from it
and by predicting the two largest n from a fit without them.

*The limit.* The floating-point operations of the compiled octapod path (the kinematics kernel:
J⁺ and its conditioning; the nullspace kernel: the null-space basis and the chamber test) are
counted exactly, by running the kernels' Python source (numba's ``py_func``) on numbers that count
every +, −, ×, ÷, √ and sin/cos/asin (:class:`Counted`); the same run must reproduce the compiled
kernels' answers bit for bit, and its count of the null-space basis must equal the count by hand
(:func:`null_bases_flops`). Divided by the measured time per pose, that is the GFLOP/s reached, reported
against a single-thread DGEMM (numpy ``@``, OpenBLAS, in a child process with one thread and
OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE unset) and against the core's theoretical peak from
``lscpu`` (FMA units × SIMD width × clock, at the nominal clock and at the clock measured by a
chain of dependent additions).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import time
import types
from math import comb
from pathlib import Path

import numpy as np

import rpmap
from rpmap.feasibility import DriveBounds, NullspaceEngine
from rpmap.grid import build_axes, poses_of_chunk

ROOT = Path(__file__).resolve().parent.parent
OCTAPOD = ROOT / "robots" / "octapod.yaml"
SINGULAR = 1e-3  # rpmap.jobs.areas.DEFAULT_SINGULAR_THRESHOLD

# ------------------------------------------------------------------------------ random robots

#: Workspace grids (4096 poses each) around the home pose of the generated robots.
WORKSPACES = {
    "point2d": "  x: [-0.1, 0.1, 64]\n  y: [-0.1, 0.1, 64]\n",
    "planar": "  x: [-0.1, 0.1, 16]\n  y: [-0.1, 0.1, 16]\n  psi_deg: [-20, 20, 16]\n",
    "point3d": "  x: [-0.1, 0.1, 16]\n  y: [-0.1, 0.1, 16]\n  z: [0.4, 0.6, 16]\n",
    "spatial": "  x: [-0.05, 0.05, 4]\n  y: [-0.05, 0.05, 4]\n  z: [0.45, 0.55, 4]\n"
    "  roll_deg: [-5, 5, 4]\n  pitch_deg: [-5, 5, 4]\n  yaw_deg: [-5, 5, 4]\n",
}
M_OF_KIND = {"point2d": 2, "planar": 3, "point3d": 3, "spatial": 6}


def robot_yaml(kind: str, n: int, seed: int = 0) -> str:
    """A robot with n telescopic legs: base points at random angles on a circle of 0.5 m (random
    heights ±5 cm in 3-D), platform anchors on a circle of 0.15 m turned by up to ±0.8 rad from
    their base point (none for point platforms); T_min 1e-6, T_max 2000 as the octapod."""
    rng = np.random.default_rng(seed)
    a = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    b = a + rng.uniform(-0.8, 0.8, n)
    legs = []
    for i in range(n):
        base = [0.5 * math.cos(a[i]), 0.5 * math.sin(a[i])]
        anchor = [0.15 * math.cos(b[i]), 0.15 * math.sin(b[i])]
        if kind in ("point3d", "spatial"):
            base.append(float(rng.uniform(-0.05, 0.05)))
            anchor.append(0.0)
        text = ", ".join(f"{v:.6f}" for v in base)
        extra = "" if kind.startswith("point") else ", anchor: [" + ", ".join(
            f"{v:.6f}" for v in anchor) + "]"
        legs.append(f"  - {{kind: telescopic, base: [{text}]{extra}}}")
    return (
        f"name: random_{kind}_{n}\nplatform: {{kind: {kind}}}\n"
        "drives: {T_min: 1.0e-6, T_max: 2000}\nlegs:\n" + "\n".join(legs)
        + "\nworkspace:\n" + WORKSPACES[kind]
    )


def chambers(n: int, r: int) -> int:
    """Sign vectors of the chambers of n generic central hyperplanes in R^r: every good sign
    vector of a generic pose with a wide force range (Cover 1965 / Zaslavsky)."""
    return 2 * sum(comb(n - 1, i) for i in range(r))


# ------------------------------------------------------------------------------------ timing


#: :func:`timed` repeats a call until this many seconds have passed (0 with --quick).
MIN_TOTAL_S = 0.3


def timed(fn, repeat: int, spread: float = 1.0) -> tuple[float, float]:
    """(min wall, min CPU) seconds of ``fn()`` over at least ``repeat`` calls (more while the
    total is below ``spread`` × ``MIN_TOTAL_S``, up to 50 calls; a longer spread lets a short
    measurement outlast a burst of load from other processes)."""
    walls, cpus = [], []
    total = 0.0
    while len(walls) < repeat or (total < spread * MIN_TOTAL_S and len(walls) < 50):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        walls.append(w)
        cpus.append(c)
        total += w
    return min(walls), min(cpus)


def method_of(engine: NullspaceEngine, J: np.ndarray, bounds: DriveBounds) -> str:
    """The method the engine decides these poses with (compiled kernel, or the numpy methods)."""
    n, m = J.shape[1], J.shape[2]
    if engine.runs_in_threads(n, m):
        return "closed form (compiled)" if n - m == 1 else "chambers (compiled)"
    _, stats = engine.test_canonical(J[:4], bounds)
    used = [k for k, v in stats["poses_by_method"].items() if v and k != "svd"]
    return "+".join(used)


def measure_case(kind: str, n: int, repeat: int, budget: float, quick: bool) -> dict:
    """Time per pose of the map task and of the engine alone for one random robot."""
    from rpmap.jobs.areas import evaluate_chunks
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

    robot = rpmap.load_robot_text(robot_yaml(kind, n, seed=n), source=f"<random {kind} n={n}>")
    m = robot.m
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    bounds = DriveBounds(robot.T_min, robot.T_max)
    engine = NullspaceEngine()
    compiled = CompiledRobot.of(robot)
    pilot_P = 8
    X = poses_of_chunk(axes, pilot_P, 0)
    _, J, _ = compiled_kinematics(compiled, X)  # compile / load the kernels
    engine.test_bits(J, bounds)
    start = time.process_time()
    engine.test_bits(J, bounds)
    per_pose = max((time.process_time() - start) / pilot_P, 1e-7)
    low, high = (16, 256) if quick else (256, 4096)
    P = int(min(high, max(low, budget / per_pose)))
    X = poses_of_chunk(axes, P, 0)
    reachable, J, cond = compiled_kinematics(compiled, X)
    tested = reachable & (cond >= SINGULAR)
    Jt = J[tested]
    good = np.unpackbits(engine.test_bits(Jt, bounds)[0], axis=1, bitorder="little")
    wall_k, cpu_k = timed(lambda: compiled_kinematics(compiled, X), repeat)
    wall_e, cpu_e = timed(lambda: engine.test_bits(Jt, bounds), repeat)
    wall_t, cpu_t = timed(
        lambda: evaluate_chunks(robot, axes, P, [0], engine, bounds, SINGULAR), repeat
    )
    table = basis = math.nan
    if n - m >= 3:  # the numpy methods' per-pose terms of the law
        table = table_seconds(n, min(len(Jt), 256), repeat)
        basis = basis_seconds(Jt[:256], repeat)
    return {
        "table_cpu": table, "basis_cpu": basis, "per_pose_cpu": table + basis,
        "kind": kind, "n": n, "m": m, "r": n - m, "P": P, "tested": int(tested.sum()),
        "method": method_of(engine, Jt, bounds),
        "task_wall": wall_t / P, "task_cpu": cpu_t / P,
        "engine_wall": wall_e / len(Jt), "engine_cpu": cpu_e / len(Jt),
        "kin_cpu": cpu_k / P,
        "good": float(good[:, : 2**n].sum(axis=1).mean()), "chambers": chambers(n, n - m),
    }


def crossover(repeat: int, quick: bool) -> list[dict]:
    """Vertex against facet method on the same bases (m = 6), where the engine switches."""
    from rpmap.feasibility.base import normalised_equality_rows
    from rpmap.feasibility.facets import facet_work, good_half_facets
    from rpmap.feasibility.nullspace import (
        _facets_are_cheaper,
        _orthogonal_complement,
        good_half_vertices,
        null_space_bases,
    )
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

    rows = []
    for n, P in ([(9, 8)] if quick else [(9, 256), (10, 256), (11, 32)]):
        robot = rpmap.load_robot_text(robot_yaml("spatial", n, seed=n))
        axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
        _, J, _ = compiled_kinematics(CompiledRobot.of(robot), poses_of_chunk(axes, P, 0))
        bounds = DriveBounds(robot.T_min, robot.T_max)
        scale = float(np.max(bounds.T_max_eff))
        lo, hi = bounds.T_min / scale, bounds.T_max_eff / scale
        A = normalised_equality_rows(J)
        U, _ = null_space_bases(np.swapaxes(A, 1, 2))
        N = U[:, :, 6:]
        r = n - 6
        vertices = timed(lambda N=N, lo=lo, hi=hi: good_half_vertices(N, lo, hi), repeat)[1]
        facets = timed(
            lambda N=N, lo=lo, hi=hi: good_half_facets(_orthogonal_complement(N), lo, hi), repeat
        )[1]
        same = np.array_equal(
            good_half_vertices(N, lo, hi), good_half_facets(_orthogonal_complement(N), lo, hi)
        )
        rows.append({
            "n": n, "r": r, "P": P, "vertex_work": comb(n, r) * 2 * 4 ** (r - 1),
            "facet_work": facet_work(n, 6), "vertices": vertices / P, "facets": facets / P,
            "chosen": "facets" if _facets_are_cheaper(n, r) else "vertices", "same": same,
        })
    return rows


# -------------------------------------------------------------------------------- the law


def facet_law_features(n: int, m: int) -> list[float]:
    """The fitted part of the facet method's law per pose (rpmap/feasibility/facets.py), one
    column per coefficient: [K·[m=2], K·[m=3], K·[m=6], K·n], K = C(n, m−1) facet subsets. The
    per-facet constant A_m depends on m (the normal: a closed form for m ≤ 3, m determinants of
    order m−1 above; the 2·2^(m−1) marks), so it is one coefficient per m."""
    K = comb(n, m - 1)
    return [K * (m == 2), K * (m == 3), K * (m == 6), K * n]


LAW_TERMS = ["A_2 (per facet, m = 2)", "A_3 (per facet, m = 3)", "A_6 (per facet, m = 6)",
             "B (per facet and drive)"]


def table_seconds(n: int, P: int, repeat: int) -> float:
    """CPU s per pose of the table work of the facet path (the D·2^n term), measured alone: the
    same numpy steps as ``facets.bad_sign_vectors`` (a zeroed (P, 2^n) table),
    ``good_half_facets`` (its canonical half negated), ``NullspaceEngine.test_canonical`` (the
    half copied into its result) and ``test_packed`` (the half and its mirror packed to bits)."""

    def steps() -> None:
        bad = np.zeros((P, 2**n), dtype=bool)
        half = np.zeros((P, 2 ** (n - 1)), dtype=bool)
        half[np.arange(P)] = ~bad[:, : 2 ** (n - 1)]
        np.packbits(np.concatenate([half, half[:, ::-1]], axis=1), axis=-1, bitorder="little")

    return timed(steps, repeat, spread=4.0)[1] / P


def basis_seconds(J: np.ndarray, repeat: int) -> float:
    """CPU s per pose of the per-pose linear algebra before the facets (the S(n, m) term),
    measured alone: ``NullspaceEngine.test_canonical``'s unit rows and SVD for the null-space basis
    N, and ``_orthogonal_complement``'s complete QR for the generators."""
    from rpmap.feasibility.base import normalised_equality_rows
    from rpmap.feasibility.nullspace import _orthogonal_complement, null_space_bases

    m = J.shape[2]

    def steps() -> None:
        U, _ = null_space_bases(np.swapaxes(normalised_equality_rows(J), 1, 2))
        _orthogonal_complement(U[:, :, m:])

    return timed(steps, repeat, spread=4.0)[1] / len(J)


def fit_law(rows: list[dict], key: str = "engine_cpu") -> np.ndarray:
    """Coefficients (s) of the fitted part, A_m and B: non-negative least squares on relative
    error, after the measured per-pose terms (table, basis) are taken off."""
    from scipy.optimize import nnls

    F = np.array([facet_law_features(r["n"], r["m"]) for r in rows], dtype=float)
    t = np.array([r[key] for r in rows])
    rest = t - np.array([r["per_pose_cpu"] for r in rows])
    used = F.any(axis=0)
    coef = np.zeros(F.shape[1])
    coef[used], _ = nnls(F[:, used] / t[:, None], rest / t)
    return coef


def predict(coef: np.ndarray, row: dict) -> float:
    """The law's time per pose for a measured case: the fitted facet part plus its measured
    per-pose terms."""
    return float(np.dot(facet_law_features(row["n"], row["m"]), coef)) + row["per_pose_cpu"]


def normals_share(n: int, m: int, P: int, repeat: int) -> tuple[float, float]:
    """CPU s per (pose, facet) of the facet normals alone (``facets._normals`` over every block
    of subsets: the generalised cross products by determinants) and of the whole facet method,
    on the generators the engine passes (spatial robot, orthonormal basis of range(J⁺))."""
    from itertools import combinations

    from rpmap.feasibility.base import normalised_equality_rows
    from rpmap.feasibility.facets import SUBSET_BLOCK, _normals, good_half_facets
    from rpmap.feasibility.nullspace import _orthogonal_complement, null_space_bases
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

    robot = rpmap.load_robot_text(robot_yaml("spatial", n, seed=n))
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    _, J, _ = compiled_kinematics(CompiledRobot.of(robot), poses_of_chunk(axes, P, 0))
    U, _ = null_space_bases(np.swapaxes(normalised_equality_rows(J), 1, 2))
    G = _orthogonal_complement(U[:, :, m:])
    subsets = list(combinations(range(n), m - 1))
    blocks = [np.array(subsets[i : i + SUBSET_BLOCK]) for i in range(0, len(subsets),
                                                                      SUBSET_BLOCK)]
    bounds = DriveBounds(robot.T_min, robot.T_max)
    scale = float(np.max(bounds.T_max_eff))
    lo, hi = bounds.T_min / scale, bounds.T_max_eff / scale
    t_normals = timed(lambda: [_normals(G[:, block]) for block in blocks], repeat)[1]
    t_all = timed(lambda: good_half_facets(G, lo, hi), repeat)[1]
    return t_normals / (P * len(subsets)), t_all / (P * len(subsets))


def loglog_slope(x: np.ndarray, y: np.ndarray) -> float:
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


# ----------------------------------------------------------------------------- flop counting

OPS = {"add": 0, "mul": 0, "div": 0, "sqrt": 0, "trig": 0, "cmp": 0}


def _v(x):
    return x.v if isinstance(x, Counted) else float(x)


def _divide(a: float, b: float) -> float:
    """a / b as IEEE arithmetic (numba's error_model="numpy"): ±inf or nan for b = 0."""
    if b != 0.0:
        return a / b
    if a == 0.0 or a != a:
        return math.nan
    return math.copysign(math.inf, a) * math.copysign(1.0, b)


class Counted:
    """A float that counts the arithmetic done on it (+ and − as "add", ×, ÷, √, sin/cos/asin;
    comparisons apart: they are no flops). Sign changes and abs are free, as on hardware (bit
    operations)."""

    __slots__ = ("v",)

    def __init__(self, v: float) -> None:
        self.v = float(v)

    def __float__(self) -> float:
        return self.v

    def __repr__(self) -> str:
        return f"Counted({self.v!r})"

    def _op(self, kind: str, value: float) -> Counted:
        OPS[kind] += 1
        return Counted(value)

    def __add__(self, o):
        return self._op("add", self.v + _v(o))

    __radd__ = __add__

    def __sub__(self, o):
        return self._op("add", self.v - _v(o))

    def __rsub__(self, o):
        return self._op("add", _v(o) - self.v)

    def __mul__(self, o):
        return self._op("mul", self.v * _v(o))

    __rmul__ = __mul__

    def __truediv__(self, o):
        return self._op("div", _divide(self.v, _v(o)))

    def __rtruediv__(self, o):
        return self._op("div", _divide(_v(o), self.v))

    def __pow__(self, p):
        if p == 2:
            return self._op("mul", self.v * self.v)
        raise NotImplementedError(p)

    def __neg__(self):
        return Counted(-self.v)

    def __abs__(self):
        return Counted(abs(self.v))

    def _cmp(self, o, f) -> bool:
        OPS["cmp"] += 1
        return f(self.v, _v(o))

    def __lt__(self, o):
        return self._cmp(o, lambda a, b: a < b)

    def __le__(self, o):
        return self._cmp(o, lambda a, b: a <= b)

    def __gt__(self, o):
        return self._cmp(o, lambda a, b: a > b)

    def __ge__(self, o):
        return self._cmp(o, lambda a, b: a >= b)

    def __eq__(self, o):
        return self._cmp(o, lambda a, b: a == b)

    def __ne__(self, o):
        return self._cmp(o, lambda a, b: a != b)

    __hash__ = None  # type: ignore[assignment]


class CountedArray(np.ndarray):
    """An object array whose float entries are all :class:`Counted`: a float written into it (a
    literal such as the identity block of a basis) is wrapped, so that the arithmetic later done
    on it is counted as the compiled code does it."""

    def __setitem__(self, key, value):
        if isinstance(value, float | int) and not isinstance(value, bool):
            value = Counted(value)
        super().__setitem__(key, value)


def _counted_array(a) -> np.ndarray:
    out = np.empty(np.shape(a), dtype=object)
    flat = out.reshape(-1)
    for i, x in enumerate(np.asarray(a, dtype=float).reshape(-1)):
        flat[i] = Counted(x)
    return out.view(CountedArray)


class _NumpyShim:
    """``np`` inside the counting kernels: float arrays become arrays of Counted zeros."""

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def _float(shape, dtype):
        if dtype is None or np.dtype(dtype) == np.float64:
            return _counted_array(np.zeros(shape))
        return np.zeros(shape, dtype=dtype)

    def empty(self, shape, dtype=None):
        return self._float(shape, dtype)

    def zeros(self, shape, dtype=None):
        return self._float(shape, dtype)


class _MathShim:
    def __getattr__(self, name):
        return getattr(math, name)

    @staticmethod
    def sqrt(x):
        OPS["sqrt"] += 1
        return Counted(math.sqrt(_v(x)))

    @staticmethod
    def _trig(f, x):
        OPS["trig"] += 1
        return Counted(f(_v(x)))

    def sin(self, x):
        return self._trig(math.sin, x)

    def cos(self, x):
        return self._trig(math.cos, x)

    def asin(self, x):
        return self._trig(math.asin, x)

    @staticmethod
    def isfinite(x):
        return math.isfinite(_v(x))


def counting(dispatcher, memo: dict | None = None):
    """The Python source of a numba function (and of every numba function it calls), run with
    ``np`` and ``math`` replaced so that the arithmetic on its data is counted."""
    memo = {} if memo is None else memo
    if id(dispatcher) in memo:
        return memo[id(dispatcher)]
    func = dispatcher.py_func
    glb = dict(func.__globals__)
    glb["np"] = _NumpyShim()
    glb["math"] = _MathShim()
    new = types.FunctionType(func.__code__, glb, func.__name__, func.__defaults__,
                             func.__closure__)
    memo[id(dispatcher)] = new
    for name, value in list(glb.items()):
        if hasattr(value, "py_func") and name != func.__name__:
            glb[name] = counting(value, memo)
    glb[func.__name__] = new
    return new


def count_octapod_flops(P: int) -> dict:
    """Exact operation counts per pose of the compiled octapod path, kinematics and nullspace
    kernels (setup outside the pose loops excluded: the difference of P and 0 poses)."""
    from rpmap.feasibility import _kernels as nk
    from rpmap.feasibility.nullspace import (
        ANGLE_EPS,
        BOX_RTOL,
        FAST_SIGMA_MIN,
        MIN_PROBE_WIDTH,
        QUICK_PROBE_WIDTH,
    )
    from rpmap.kinematics import _kernels as kk
    from rpmap.kinematics.compiled import (
        CONDITIONING_SVD_BELOW,
        LEG_SINGULARITY_TOLERANCE,
        CompiledRobot,
        compiled_kinematics,
    )

    robot = rpmap.load_robot(OCTAPOD)
    rc = CompiledRobot.of(robot)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    rng = np.random.default_rng(1)
    X_all = poses_of_chunk(axes, 15625, 0)
    X = X_all[rng.choice(len(X_all), size=P, replace=False)]
    bounds = DriveBounds(robot.T_min, robot.T_max)
    scale = float(np.max(bounds.T_max_eff))
    lo, hi = bounds.T_min / scale, bounds.T_max_eff / scale
    kin = counting(kk.kinematics_kernel)
    bases = counting(nk.null_bases)  # the octapod's path: r = 2
    decide = counting(nk.decide_r2)
    n, m = robot.n, robot.m

    def run(Xp):
        Q = len(Xp)
        reachable = np.empty(Q, dtype=np.bool_)
        jac = _counted_array(np.zeros((Q, n, m)))
        cond = _counted_array(np.zeros(Q))
        OPS.update(dict.fromkeys(OPS, 0))
        kin(_counted_array(Xp), rc.platform, rc.dim, rc.leg_kind, _counted_array(rc.base),
            _counted_array(rc.anchor), _counted_array(rc.params), _counted_array(rc.scale),
            2.0 * LEG_SINGULARITY_TOLERANCE, CONDITIONING_SVD_BELOW, reachable, jac, cond)
        kin_ops = dict(OPS)
        bits = np.zeros((Q, 2**n // 8), dtype=np.uint8)
        N = _counted_array(np.zeros((Q, n, n - m)))
        proven = np.zeros(Q, dtype=np.bool_)
        OPS.update(dict.fromkeys(OPS, 0))
        bases(jac, FAST_SIGMA_MIN, N, proven)
        fallback = ~proven
        decide(N, proven, _counted_array(lo), _counted_array(hi), BOX_RTOL, QUICK_PROBE_WIDTH,
               MIN_PROBE_WIDTH, ANGLE_EPS, bits, fallback)
        return kin_ops, dict(OPS), reachable, jac, cond, bits, fallback

    k0, n0, *_ = run(X[:0])
    k1, n1, reachable, jac, cond, bits, fallback = run(X)
    # the counting run must be the compiled run, bit for bit
    ok_c, J_c, cond_c = compiled_kinematics(rc, X)
    J_f = np.vectorize(float, otypes=[float])(jac)
    same_kin = bool(np.array_equal(ok_c, reachable) and np.array_equal(J_c, J_f))
    bits_c = NullspaceEngine().test_packed(J_c, bounds)
    same_null = bool(np.array_equal(bits_c[~fallback], bits[~fallback]))
    per_pose = {
        "kinematics": {k: (k1[k] - k0[k]) / P for k in OPS},
        "nullspace": {k: (n1[k] - n0[k]) / P for k in OPS},
    }
    return {"P": P, "per_pose": per_pose, "same": same_kin and same_null,
            "fallback": int(fallback.sum()), "X": X, "robot": robot}


def null_bases_flops(n: int, m: int) -> int:
    """Flops of ``_kernels.null_bases`` for m > 3 by hand, from its loops: LU with partial pivoting
    of B (m x m) carried onto the r + m right-hand sides [C, I], the m pivot reciprocals, back
    substitution of r + m columns, the rank proof (column norms of J⁺ and of B⁻¹), Gram–Schmidt
    of the r = 2 columns re-orthogonalised once (2 square roots, 2 divisions)."""
    r = n - m
    lu = sum(j * (1 + 2 * j + 2 * (r + m)) for j in range(m)) + m
    return lu + m + (r + m) * m * m + m * (2 * n + 2 * m + 2) + 1 + 14 * n + 4


def count_null_bases(n: int, m: int, seed: int = 0) -> float:
    """Flops of ``_kernels.null_bases`` counted on one random full-rank J⁺ (n, m)."""
    from rpmap.feasibility import _kernels as nk

    J = _counted_array(np.random.default_rng(seed).normal(size=(1, n, m)))
    N = _counted_array(np.zeros((1, n, n - m)))
    proven = np.zeros(1, dtype=np.bool_)
    OPS.update(dict.fromkeys(OPS, 0))
    counting(nk.null_bases)(J, 1e-6, N, proven)
    return flops(OPS)


def flops(ops: dict) -> float:
    """Floating-point operations: +, −, ×, ÷, √ and sin/cos/asin each one."""
    return sum(ops[k] for k in ("add", "mul", "div", "sqrt", "trig"))


def facet_flops_per_pose(n: int, m: int) -> float:
    """Arithmetic of the facet method per pose (rpmap/feasibility/facets.py), for the fraction of
    peak: per subset m LU determinants of order m−1 (≈ 2k³/3 each), the normal's norm and scale
    (3m), a = J c (2nm), scale, weights and the sum Σ lo|a| (≈ 5n); the SVD and QR of the basis
    (≈ 4n²m + 2n³ each, LAPACK's counts rounded) once per pose."""
    K = comb(n, m - 1)
    k = m - 1
    per_subset = (m * (2 * k**3 / 3) if m >= 4 else 2 * m) + 3 * m + 2 * n * m + 5 * n
    return K * per_subset + 2 * (4 * n * n * m + 2 * n**3)


# ------------------------------------------------------------------------------------- peak


PEAK_CHILD = r"""
import ctypes, glob, os, sys, time
import numpy as np
size = int(sys.argv[1]); repeat = int(sys.argv[2])
lib = glob.glob(os.path.join(os.path.dirname(np.__file__), "..", "numpy.libs", "*openblas*.so*"))
core = "?"
if lib:
    ob = ctypes.CDLL(lib[0])
    for name in ("scipy_openblas_get_corename64_", "openblas_get_corename64_",
                 "openblas_get_corename"):
        if hasattr(ob, name):
            f = getattr(ob, name); f.restype = ctypes.c_char_p; core = f().decode(); break
a = np.random.default_rng(0).standard_normal((size, size)); b = a.T.copy()
a @ b
best_wall = best_cpu = float("inf")
for _ in range(repeat):
    c0 = time.process_time(); w0 = time.perf_counter(); a @ b
    best_wall = min(best_wall, time.perf_counter() - w0)
    best_cpu = min(best_cpu, time.process_time() - c0)
print(core, 2 * size**3 / best_wall / 1e9, 2 * size**3 / best_cpu / 1e9)
"""


def measured_peak(size: int, repeat: int) -> tuple[str, float, float]:
    """Single-thread DGEMM GFLOP/s (wall, CPU) and OpenBLAS's kernel name, in a child process
    with one BLAS thread and OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE unset (they slow a current
    numpy); the environment of this process is unchanged."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", PEAK_CHILD, str(size), str(repeat)], env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    return out[0], float(out[1]), float(out[2])


def lscpu() -> dict[str, str]:
    try:
        text = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {}
    return {k.strip(): v.strip() for k, _, v in (line.partition(":") for line in
                                                  text.splitlines())}


def _dependent_adds(k: int, x: float, c: float) -> float:
    """4·k additions, each waiting for the one before (compiled by :func:`add_latency_clock`)."""
    for _ in range(k):
        x = x + c
        x = x + c
        x = x + c
        x = x + c
    return x


def add_latency_clock(latency_cycles: float, quick: bool = False) -> float:
    """The clock the core really runs at (GHz), from a chain of dependent double additions in a
    numba loop (no vectorisation or reassociation possible): latency_cycles / CPU time per add.
    The VM reports only the nominal (TSC) clock; this sees the boost."""
    from numba import njit

    chain = njit(cache=True)(_dependent_adds)
    chain(10, 1.0, 1e-9)
    k = 2_000_000 if quick else 20_000_000
    best = math.inf
    for _ in range(5):
        start = time.process_time()
        chain(k, 1.0, 1e-9)
        best = min(best, time.process_time() - start)
    return latency_cycles * 4 * k / best / 1e9


def theoretical_peak(quick: bool = False) -> dict:
    """Double-precision GFLOP/s of one core from lscpu: FMA pipes × doubles per register × 2 ×
    clock, vector and scalar, at the nominal clock and at the clock measured by
    :func:`add_latency_clock`. Two FMA pipes for AVX2 + FMA cores (Haswell and later, AMD Zen 2
    and later), 8 doubles with AVX-512."""
    info = lscpu()
    flags = info.get("Flags", "").split()
    mhz = math.nan
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                mhz = float(line.split(":")[1])
                break
    except OSError:
        pass
    if math.isnan(mhz) and info.get("CPU max MHz"):
        mhz = float(info["CPU max MHz"])
    vendor, family = info.get("Vendor ID", ""), info.get("CPU family", "")
    width = 8 if "avx512f" in flags else 4 if "avx2" in flags else 2
    units = 2 if "fma" in flags and "avx2" in flags else 1
    latency = math.nan
    if vendor == "AuthenticAMD" and family in ("23", "25", "26"):
        core = {"23": "Zen 1/2", "25": "Zen 3/4", "26": "Zen 5"}[family]
        core = f"AMD family {family} ({int(family):x}h, {core})"
        latency = 3.0  # FADD latency of every Zen core
    else:
        core = f"{vendor} family {family}"
    nominal = mhz / 1e3
    measured = add_latency_clock(latency, quick) if not math.isnan(latency) else math.nan
    simd = "AVX-512" if width == 8 else "AVX2" if width == 4 else "SSE2"
    return {
        "vector": units * width * 2 * nominal, "scalar": units * 2 * nominal,
        "vector_measured": units * width * 2 * measured, "scalar_measured": units * 2 * measured,
        "nominal_ghz": nominal, "measured_ghz": measured,
        "how": f"{core}, {simd}{' + FMA' if 'fma' in flags else ''}: {units} FMA pipes × "
        f"{width} doubles × 2 flops per cycle",
    }


# ------------------------------------------------------------------------------------- plot


def draw(n_rows: list[dict], m_rows: list[dict], coef: np.ndarray, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2), dpi=90)
    markers = {"chambers (compiled)": "o", "vertices": "s", "facets": "^"}
    for method, marker in markers.items():
        rows = [r for r in n_rows if r["method"] == method]
        if rows:
            ax1.semilogy([r["n"] for r in rows], [1e6 * r["engine_cpu"] for r in rows], marker,
                         ms=7, label=f"engine: {method}")
    ax1.semilogy([r["n"] for r in n_rows], [1e6 * r["task_cpu"] for r in n_rows], "k.",
                 label="map task (kinematics included)")
    law_rows = [r for r in n_rows if r["method"] == "facets"]
    ax1.semilogy([r["n"] for r in law_rows], [1e6 * predict(coef, r) for r in law_rows], "C2--",
                 label="law C(n,5)·(A₆ + B·n) + D·2ⁿ + S")
    ax1.set_xlabel("drives n (m = 6, r = n − 6)")
    ax1.set_ylabel("CPU µs per pose (all 2ⁿ sign vectors)")
    ax1.set_title("against n: spatial, 6 DOF")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    for i, r_fixed in enumerate(sorted({r["r"] for r in m_rows})):
        rows = sorted((r for r in m_rows if r["r"] == r_fixed), key=lambda r: (r["m"], r["kind"]))
        ax2.semilogy([r["m"] for r in rows], [1e6 * r["engine_cpu"] for r in rows], "o",
                     color=f"C{i}", label=f"r = {r_fixed} measured")
        ax2.semilogy([r["m"] for r in rows], [1e6 * predict(coef, r) for r in rows],
                     "--", color=f"C{i}", label=f"r = {r_fixed} law")
    ax2.set_xticks([2, 3, 6])
    ax2.set_xlabel("platform coordinates m (n = m + r; m = 3: planar and point3d)")
    ax2.set_ylabel("CPU µs per pose")
    ax2.set_title("against m at fixed r: facet method")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ------------------------------------------------------------------------------------- main


def fmt_us(seconds: float) -> str:
    us = 1e6 * seconds
    return f"{us:.3g}" if us < 100 else f"{us:,.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="few sizes and poses (smoke test, seconds)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs per case (minimum kept)")
    parser.add_argument("--budget", type=float, default=1.0,
                        help="CPU seconds per timed call, which sets the poses per case")
    parser.add_argument("--plot", type=Path, default=None, help="write the figure (PNG) here")
    args = parser.parse_args()
    quick = args.quick
    global MIN_TOTAL_S
    MIN_TOTAL_S = 0.0 if quick else MIN_TOTAL_S
    repeat = 1 if quick else args.repeat
    budget = 0.02 if quick else args.budget
    load0 = os.getloadavg()
    print("## machine\n")
    import numba
    import scipy

    peak = theoretical_peak(quick)
    vector, scalar = peak["vector_measured"], peak["scalar_measured"]
    if math.isnan(vector):
        vector, scalar = peak["vector"], peak["scalar"]
    info = lscpu()
    print(f"- CPU: {info.get('Model name', platform.processor())}, {os.cpu_count()} logical "
          f"cores, {info.get('L1d cache', '?')} L1d, {info.get('L2 cache', '?')} L2")
    print(f"- load average at start: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    print(f"- Python {platform.python_version()}, numpy {np.__version__}, scipy "
          f"{scipy.__version__}, numba {numba.__version__}; OPENBLAS_CORETYPE="
          f"{os.environ.get('OPENBLAS_CORETYPE', '(unset)')}")
    print(f"- command: `{' '.join([Path(sys.executable).name, *sys.argv])}`\n")

    # ---- cost growth
    n_values = [8, 10, 11] if quick else list(range(8, 17))
    r_values = [4] if quick else [4, 6, 8]
    cache: dict[tuple[str, int], dict] = {}

    def case(kind: str, n: int) -> dict:
        if (kind, n) not in cache:
            print(f"  {kind} n = {n}", file=sys.stderr, flush=True)
            cache[kind, n] = measure_case(kind, n, repeat, budget, quick)
        return cache[kind, n]

    n_rows = [case("spatial", n) for n in n_values]
    m_rows = [case(kind, M_OF_KIND[kind] + r)
              for r in r_values for kind in ("point2d", "planar", "point3d", "spatial")]
    print("## cost law\n")
    print("| robot | n | m | r | poses | method | task µs/pose (CPU) | task µs/pose (wall) | "
          "engine µs/pose (CPU) | kinematics µs/pose | ns per pose × sign vector | "
          "good per pose | chambers 2Σ_{i<r}C(n−1,i) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    rows = list(cache.values())
    for r in rows:
        print(f"| {r['kind']} | {r['n']} | {r['m']} | {r['r']} | {r['tested']} | {r['method']} | "
              f"{fmt_us(r['task_cpu'])} | {fmt_us(r['task_wall'])} | {fmt_us(r['engine_cpu'])} | "
              f"{fmt_us(r['kin_cpu'])} | {1e9 * r['engine_cpu'] / 2 ** r['n']:.3g} | "
              f"{r['good']:.0f} | {r['chambers']} |")
    facet_rows = [r for r in rows if r["method"] == "facets"]
    coef = fit_law(facet_rows)
    t = np.array([r["engine_cpu"] for r in facet_rows])
    pred = np.array([predict(coef, r) for r in facet_rows])
    rel = pred / t - 1
    worst = facet_rows[int(np.argmax(np.abs(rel)))]
    print("\nLaw of the facet method per pose, t = C(n, m−1)·(A_m + B·n) + D·2^n + S(n, m): the "
          "table term D·2^n (`table_seconds`) and the basis term S (`basis_seconds`: SVD and QR) "
          "measured alone per case; A_m and B fitted (non-negative least squares on relative "
          f"error) to the {len(facet_rows)} facet-method engine times (CPU µs per pose):\n")
    print("| robot | n | m | facets C(n, m−1) | measured | D·2^n | S | C(n, m−1)·(A_m + B·n) | law | "
          "error |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r, p_, e in zip(facet_rows, pred, rel, strict=True):
        print(f"| {r['kind']} | {r['n']} | {r['m']} | {comb(r['n'], r['m'] - 1)} | "
              f"{fmt_us(r['engine_cpu'])} | {fmt_us(r['table_cpu'])} | {fmt_us(r['basis_cpu'])} | "
              f"{fmt_us(p_ - r['per_pose_cpu'])} | {fmt_us(p_)} | {100 * e:+.1f} % |")
    print("\n| coefficient | fitted |")
    print("|---|---|")
    for name, c in zip(LAW_TERMS, coef, strict=True):
        print(f"| {name} | {1e9 * c:.4g} ns |")
    print(f"\nFit: median |error| {100 * np.median(np.abs(rel)):.1f} %, largest "
          f"{100 * np.max(np.abs(rel)):.1f} % ({worst['kind']} n = {worst['n']}).")
    n_big = max(r["n"] for r in facet_rows if r["m"] == 6)
    held = [r for r in facet_rows if r["m"] == 6 and r["n"] >= n_big - 1]
    rest = [r for r in facet_rows if r not in held]
    if len(rest) >= 5 and held:
        c2 = fit_law(rest)
        errs = ", ".join(
            f"n = {r['n']}: predicted {1e3 * predict(c2, r):.2f} ms, measured "
            f"{1e3 * r['engine_cpu']:.2f} ms ({100 * (predict(c2, r) / r['engine_cpu'] - 1):+.1f} %)"
            for r in held)
        print(f"Hold-out: fitted without spatial n ≥ {n_big - 1}, the law predicts {errs}.")
    six = [r for r in facet_rows if r["m"] == 6]
    if len(six) >= 2:
        K = np.array([comb(r["n"], 5) for r in six], dtype=float)
        ts = np.array([r["engine_cpu"] for r in six])
        print(f"m = 6, n = {six[0]['n']}…{six[-1]['n']}: log-log slope of t against C(n, 5) "
              f"{loglog_slope(K, ts):.2f} (1 for a constant cost per facet); CPU time per facet "
              f"{1e9 * (ts / K).min():.0f}–{1e9 * (ts / K).max():.0f} ns.")
    by_m: dict[int, list[float]] = {}
    for r in facet_rows:
        by_m.setdefault(r["m"], []).append(
            1e9 * r["engine_cpu"] / (comb(r["n"], r["m"] - 1) * 2 ** r["m"]))
    print("The engine's own cost model, `facet_work` = C(n, m−1)·2·2^(m−1) marks, costs per mark: "
          + ", ".join(f"m = {mm}: {min(v):.0f}–{max(v):.0f} ns" for mm, v in sorted(by_m.items()))
          + ".")
    n_share = 10 if quick else 12
    t_norm, t_facet = normals_share(n_share, 6, 32 if quick else 256, repeat)
    print(f"Within a facet (spatial n = {n_share}, m = 6): the normal alone (`facets._normals`, "
          f"6 determinants of order 5 through `np.linalg.det`) {1e9 * t_norm:.0f} ns of "
          f"{1e9 * t_facet:.0f} ns ({100 * t_norm / t_facet:.0f} %).")
    print("\nVertex against facet method on the same orthonormal bases (spatial, m = 6, CPU µs "
          "per pose), where the engine switches:\n")
    print("| n | r | poses | vertex work C(n,r)·2·4^(r−1) | facet work | vertices µs/pose | "
          "facets µs/pose | engine picks | faster | same answers |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for c in crossover(repeat, quick):
        faster = "facets" if c["facets"] < c["vertices"] else "vertices"
        print(f"| {c['n']} | {c['r']} | {c['P']} | {c['vertex_work']} | {c['facet_work']} | "
              f"{fmt_us(c['vertices'])} | {fmt_us(c['facets'])} | {c['chosen']} | {faster} | "
              f"{'yes' if c['same'] else 'NO'} |")

    # ---- the limit
    print("\n## fraction of peak\n")
    counted = count_octapod_flops(20 if quick else 300)
    from rpmap.kinematics.compiled import CompiledRobot, compiled_kinematics

    robot = counted["robot"]
    rc = CompiledRobot.of(robot)
    axes = build_axes(robot.coordinates, robot.angular, robot.workspace)
    X = poses_of_chunk(axes, 4096, 0)
    _, J, _ = compiled_kinematics(rc, X)
    bounds = DriveBounds(robot.T_min, robot.T_max)
    engine = NullspaceEngine()
    engine.test_packed(J, bounds)
    rep = 3 if quick else 20
    _, cpu_kin = timed(lambda: compiled_kinematics(rc, X), rep)
    _, cpu_null = timed(lambda: engine.test_packed(J, bounds), rep)
    core, dgemm_wall, dgemm_cpu = measured_peak(512 if quick else 2048, 2 if quick else 7)
    print(f"DGEMM, one thread (numpy `@`, OpenBLAS kernel `{core}`, "
          f"{512 if quick else 2048}² matrices): {dgemm_wall:.1f} GFLOP/s wall, "
          f"{dgemm_cpu:.1f} GFLOP/s CPU time (best runs).")
    print(f"Theoretical peak of one core ({peak['how']}): at the nominal "
          f"{peak['nominal_ghz']:.3f} GHz of /proc/cpuinfo {peak['vector']:.1f} GFLOP/s vector, "
          f"{peak['scalar']:.1f} scalar; at the {peak['measured_ghz']:.2f} GHz the core runs at "
          "(a chain of dependent additions, 3 cycles each) "
          f"{peak['vector_measured']:.1f} GFLOP/s vector, {peak['scalar_measured']:.1f} scalar. "
          "The fractions below are of the latter.\n")
    print(f"Octapod, {counted['P']} poses of its grid, operations counted per pose "
          f"(counting run equal to the compiled kernels: {'yes' if counted['same'] else 'NO'}; "
          f"poses left to the numpy fallback: {counted['fallback']}):\n")
    print("| kernel | + − | × | ÷ | √ | sin/cos/asin | flops | compares | CPU µs/pose | GFLOP/s "
          "| of DGEMM | of vector peak | of scalar peak |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    total_f = 0.0
    total_t = 0.0
    for name, secs in (("kinematics (J⁺, conditioning)", cpu_kin), ("nullspace (basis, chambers)",
                                                                    cpu_null)):
        ops = counted["per_pose"]["kinematics" if name.startswith("kin") else "nullspace"]
        f = flops(ops)
        per = secs / len(X)
        total_f += f
        total_t += per
        g = f / per / 1e9
        print(f"| {name} | {ops['add']:.0f} | {ops['mul']:.0f} | {ops['div']:.0f} | "
              f"{ops['sqrt']:.0f} | {ops['trig']:.0f} | {f:.0f} | {ops['cmp']:.0f} | "
              f"{1e6 * per:.3f} | {g:.2f} | {100 * g / dgemm_cpu:.1f} % | {100 * g / vector:.1f} % "
              f"| {100 * g / scalar:.1f} % |")
    g = total_f / total_t / 1e9
    print(f"| **J⁺ + test** | | | | | | {total_f:.0f} | | {1e6 * total_t:.3f} | {g:.2f} | "
          f"{100 * g / dgemm_cpu:.1f} % | {100 * g / vector:.1f} % | {100 * g / scalar:.1f} % |")
    print(f"\nCheck of the counter: the null-space basis alone (`null_bases`, n = 8, m = 6) counts "
          f"{count_null_bases(8, 6):.0f} flops; by hand from its loops (`null_bases_flops`) "
          f"{null_bases_flops(8, 6)}.")
    big_n = [r for r in rows if r["method"] == "facets" and r["m"] == 6]
    if big_n:
        r = big_n[-1]
        f = facet_flops_per_pose(r["n"], 6)
        g = f / r["engine_cpu"] / 1e9
        print(f"\nFacet method, spatial n = {r['n']}: ≈ {f / 1e6:.2f} Mflop per pose (estimated "
              f"from the code, `facet_flops_per_pose`) in {1e3 * r['engine_cpu']:.2f} ms: "
              f"{g:.3f} GFLOP/s, {100 * g / dgemm_cpu:.2f} % of DGEMM.")
    load1 = os.getloadavg()
    print(f"\nLoad average at the end: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}.")
    if args.plot:
        draw(n_rows, [r for r in m_rows if r["method"] == "facets"], coef, args.plot)
        print(f"\nFigure: {args.plot} ({args.plot.stat().st_size / 1e3:.0f} kB).")


if __name__ == "__main__":
    main()
