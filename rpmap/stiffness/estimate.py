"""Directional stiffness estimated from forces measured at two nearby poses (thesis 5.1.2).

The experiment holds the drive torques constant, measures the effective load F_e repeatedly at
two nearby platform poses X_A and X_B, and estimates (5.1.1)

    K_Sm = ΔF_eᵀ ΔX / ΔXᵀ ΔX,        ΔX = X_B − X_A,  ΔF_e = mean F_e(B) − mean F_e(A),

with the error estimate (5.1.2), linear propagation of twice the sample standard deviations
(twice, because each ΔF_i comes from two measured means):

    S_Ks = Σ_i |∂K_Sm/∂ΔF_i| · 2 S_Fi = 2 / (ΔXᵀΔX) · Σ_i |ΔX_i| S_Fi.

The thesis has one S_Fi per component; from raw readings at two poses this module takes
S_Fi = (s_A,i + s_B,i) / 2, the mean of the two poses' sample standard deviations (ddof = 1), so
that 2 S_Fi = s_A,i + s_B,i (identical to the thesis when both are equal). Components with
ΔX_i = 0 (e.g. the rotation held fixed, its moment not measured) drop out of both formulas and
may be left unmeasured (NaN).

CSV format read by :func:`read_force_measurements` (one row per reading, header required):

- ``pose``: a label naming the pose of the reading; exactly two distinct labels, the first one
  to appear is pose A;
- one column per platform coordinate, named as the robot's coordinates (default ``x``, ``y``):
  lengths in m; an angular coordinate is given in degrees as ``<name>_deg`` (e.g. ``psi_deg``);
- one column ``F_<name>`` per coordinate with the measured load component (N, or N·m for an
  angle); a missing ``F_`` column means "not measured" and is allowed only where ΔX_i = 0.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from rpmap.errors import PoseError
from rpmap.inputfile import MAX_CSV_BYTES, read_text_file
from rpmap.stiffness.matrices import FloatArray

#: Readings of one pose may differ in their recorded coordinates by at most this much (m or rad).
POSE_SPREAD_TOL = 1e-6


def estimate_directional_stiffness(
    delta_X: ArrayLike, delta_F: ArrayLike, S_F: ArrayLike
) -> tuple[float, float]:
    """K_Sm (5.1.1) and its error estimate S_Ks (5.1.2).

    Parameters
    ----------
    delta_X
        (m,) pose change ΔX = X_B − X_A (m, rad); not all zero.
    delta_F
        (m,) change of the mean measured load ΔF_e (N, N·m); NaN allowed where ΔX_i = 0.
    S_F
        (m,) sample standard deviation of each measured component (N, N·m); NaN allowed where
        ΔX_i = 0.

    Returns
    -------
    (K_Sm, S_Ks)
        Directional stiffness along ΔX and its error, N/m.
    """
    dX = np.asarray(delta_X, dtype=np.float64)
    dF = np.asarray(delta_F, dtype=np.float64)
    sF = np.asarray(S_F, dtype=np.float64)
    if dX.ndim != 1 or dF.shape != dX.shape or sF.shape != dX.shape:
        raise PoseError(
            "delta_X, delta_F, S_F must be 1-D of one length, got "
            f"{dX.shape}, {dF.shape}, {sF.shape}"
        )
    norm2 = float(dX @ dX)
    if not np.isfinite(norm2) or norm2 == 0.0:
        raise PoseError(f"the two poses must differ: delta_X = {dX.tolist()}")
    used = dX != 0
    if not np.all(np.isfinite(dF[used])) or not np.all(np.isfinite(sF[used])):
        raise PoseError("every load component along which the pose changes must be measured")
    K_Sm = float(dF[used] @ dX[used]) / norm2
    S_Ks = 2.0 / norm2 * float(np.abs(dX[used]) @ sF[used])
    return K_Sm, S_Ks


@dataclass(frozen=True)
class StiffnessEstimate:
    """Result of :func:`estimate_from_readings`; arrays are (m,), NaN for unmeasured components."""

    coordinates: tuple[str, ...]
    labels: tuple[str, str]
    X_a: FloatArray
    X_b: FloatArray
    mean_F_a: FloatArray
    mean_F_b: FloatArray
    std_F_a: FloatArray
    std_F_b: FloatArray
    count_a: int
    count_b: int
    delta_X: FloatArray
    delta_F: FloatArray
    S_F: FloatArray
    K_Sm: float
    S_Ks: float


def estimate_from_readings(
    X_a: ArrayLike,
    F_a: ArrayLike,
    X_b: ArrayLike,
    F_b: ArrayLike,
    coordinates: tuple[str, ...] = ("x", "y"),
    labels: tuple[str, str] = ("A", "B"),
) -> StiffnessEstimate:
    """Estimate K_S from repeated readings at two poses.

    Parameters
    ----------
    X_a, X_b
        (m,) the two poses (m, rad).
    F_a, F_b
        (N_a, m), (N_b, m) load readings (N, N·m) at each pose, at least 2 each; a column of NaN
        marks an unmeasured component.
    """
    Fa = np.atleast_2d(np.asarray(F_a, dtype=np.float64))
    Fb = np.atleast_2d(np.asarray(F_b, dtype=np.float64))
    if Fa.shape[0] < 2 or Fb.shape[0] < 2:
        raise PoseError(
            f"need at least 2 readings per pose for a sample standard deviation, got "
            f"{Fa.shape[0]} and {Fb.shape[0]}"
        )
    xa = np.asarray(X_a, dtype=np.float64)
    xb = np.asarray(X_b, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        mean_a, mean_b = Fa.mean(axis=0), Fb.mean(axis=0)
        std_a, std_b = Fa.std(axis=0, ddof=1), Fb.std(axis=0, ddof=1)
    dX = xb - xa
    dF = mean_b - mean_a
    S_F = 0.5 * (std_a + std_b)
    K_Sm, S_Ks = estimate_directional_stiffness(dX, dF, S_F)
    return StiffnessEstimate(
        coordinates=tuple(coordinates),
        labels=(str(labels[0]), str(labels[1])),
        X_a=xa,
        X_b=xb,
        mean_F_a=mean_a,
        mean_F_b=mean_b,
        std_F_a=std_a,
        std_F_b=std_b,
        count_a=int(Fa.shape[0]),
        count_b=int(Fb.shape[0]),
        delta_X=dX,
        delta_F=dF,
        S_F=S_F,
        K_Sm=K_Sm,
        S_Ks=S_Ks,
    )


def read_force_measurements(
    path: str | Path,
    coordinates: tuple[str, ...] = ("x", "y"),
    angular: tuple[bool, ...] | None = None,
) -> StiffnessEstimate:
    """Read the CSV described in the module docstring and estimate K_S (5.1.1, 5.1.2).

    Parameters
    ----------
    coordinates
        Platform coordinate names, e.g. ``("x", "y")`` or ``("x", "y", "psi")``.
    angular
        Per coordinate, whether it is an angle (read from ``<name>_deg`` in degrees). Default:
        none is.
    """
    path = Path(path)
    ang = tuple(False for _ in coordinates) if angular is None else tuple(angular)
    reader = csv.DictReader(io.StringIO(read_text_file(path, MAX_CSV_BYTES), newline=""))
    columns = [c.strip() for c in reader.fieldnames or []]
    repeated = sorted({c for c in columns if c and columns.count(c) > 1})
    if repeated:
        raise PoseError(f"{path}: line 1: column {', '.join(repeated)} given twice")
    rows = list(reader)
    if not rows:
        raise PoseError(f"{path}: no readings (a header and one row per reading are needed)")
    header = set(rows[0])
    pose_cols = [f"{c}_deg" if a else c for c, a in zip(coordinates, ang, strict=True)]
    missing = [c for c in ["pose", *pose_cols] if c not in header]
    if missing:
        raise PoseError(f"{path}: missing column(s) {', '.join(missing)}; found {sorted(header)}")
    force_cols = [f"F_{c}" for c in coordinates]
    labels: list[str] = []
    X: dict[str, list[list[float]]] = {}
    F: dict[str, list[list[float]]] = {}
    for line, row in enumerate(rows, start=2):
        label = (row["pose"] or "").strip()
        if label not in X:
            labels.append(label)
            X[label], F[label] = [], []
        try:
            x = [float(row[c]) for c in pose_cols]
            fv = [
                float(row[c]) if c in header and row[c] not in (None, "") else np.nan
                for c in force_cols
            ]
        except ValueError as e:
            raise PoseError(f"{path}: line {line}: not a number: {e}") from e
        X[label].append([np.deg2rad(v) if a else v for v, a in zip(x, ang, strict=True)])
        F[label].append(fv)
    if len(labels) != 2:
        raise PoseError(f"{path}: column pose must name exactly 2 poses, found {labels}")
    poses = []
    for label in labels:
        xs = np.asarray(X[label])
        if np.any(np.ptp(xs, axis=0) > POSE_SPREAD_TOL):
            raise PoseError(f"{path}: readings of pose {label!r} give different coordinates")
        poses.append(xs.mean(axis=0))
    return estimate_from_readings(
        poses[0],
        np.asarray(F[labels[0]]),
        poses[1],
        np.asarray(F[labels[1]]),
        coordinates=tuple(coordinates),
        labels=(labels[0], labels[1]),
    )
