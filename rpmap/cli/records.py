"""The JSON documents that ``--json`` prints: one plain dict per command (keys in docs/json.md).

Values are plain Python (numbers, strings, lists; NaN becomes null through
:func:`rpmap.cli.common.to_jsonable`); units are those of the text summary (m, deg, N, N m).
"""

from __future__ import annotations

import math

import numpy as np

from rpmap.signs import sign_string


def map_record(mf, output: str) -> dict:
    """``rpmap areas --json``: the map's counts and every sign vector with a good or undecided pose,
    best covered first (coverage and largest_share as fractions of the tested poses)."""
    signs = [
        {
            "sign": mf.sign_strings[k],
            "coverage": float(mf.coverage[k]),
            "good": int(mf.good_count[k]),
            "areas": int(mf.n_areas[k]),
            "largest_share": float(mf.largest_share[k]),
            "undecided": int(mf.undecided[k]),
        }
        for k in mf.rank
        if mf.good_count[k] or mf.undecided[k]
    ]
    return {
        "output": output,
        "axes": [
            {"name": name, "unit": unit, "size": int(values.size), "wraps": bool(wraps)}
            for (name, values, unit), wraps in zip(mf.axes, mf.wraps)
        ],
        "n": int(mf.n),
        "m": int(mf.m),
        "poses": int(math.prod(mf.shape)),
        "reachable": int(mf.n_reachable),
        "singular": int(mf.n_singular),
        "tested": int(mf.n_tested),
        "sign_vectors": int(mf.n_signs),
        "sign_vectors_with_good_pose": int(np.count_nonzero(mf.good_count)),
        "signs": signs,
    }


def capacity_record(cf, output: str) -> dict:
    """``rpmap capacity --json``: counts, the best margin's statistics and the sign vectors most
    often best (poses and share of the tested poses)."""
    tested = cf.reachable & ~cf.singular
    n_tested = int(tested.sum())
    best = cf.best_margin[tested]
    finite = best[np.isfinite(best)]
    signs = cf.best_sign[tested]
    counts = np.bincount(signs[signs >= 0], minlength=len(cf.sign_strings))
    order = [int(k) for k in np.argsort(-counts, kind="stable") if counts[k] > 0]
    return {
        "output": output,
        "robot": cf.attrs.get("robot_name", ""),
        "poses": int(np.prod(cf.shape)),
        "reachable": int(cf.reachable.sum()),
        "tested": n_tested,
        "unit": cf.unit,
        "positive_margin_poses": int(np.count_nonzero(best > 0)),
        "best_margin": {
            "min": float(finite.min()) if finite.size else None,
            "median": float(np.median(finite)) if finite.size else None,
            "max": float(finite.max()) if finite.size else None,
        },
        "best_signs": [
            {"sign": cf.sign_strings[k], "poses": int(counts[k]), "share": counts[k] / n_tested}
            for k in order
        ],
    }


def trajectory_record(robot, res, output: str, placement=None) -> dict:
    """``rpmap trajectory --json``: the sign vectors serving the cycle, the chosen one or the
    sign intervals, peak |T_a| per drive, the smallest robustness radius and unsolved points."""
    n, s = robot.n, res.search
    solved = res.status == 0
    record = {
        "output": output,
        "robot": robot.name,
        "points": int(res.cycle.n_points),
        "method": s.method,
        "candidates": len(s.candidates),
        "feasible": [
            {"sign": sign_string(int(k), n), "objective": float(v)}
            for k, v in zip(s.feasible, s.objective_values, strict=True)
        ],
        "undecided": [sign_string(int(k), n) for k in s.undecided],
        "chosen": sign_string(res.intervals[0].sign_index, n) if res.single_sign else None,
        "intervals": [
            {
                "start": int(iv.start),
                "stop": int(iv.stop),
                "sign": sign_string(iv.sign_index, n) if iv.sign_index >= 0 else None,
            }
            for iv in res.intervals
        ],
        "force_units": list(robot.force_units),
        "peak_abs_T_a": np.nanmax(np.abs(res.T_a), axis=0) if solved.any() else None,
        "min_rho": float(np.nanmin(res.rho)) if solved.any() else None,
        "unsolved_points": int((~solved).sum()),
        "perturbation_fraction_held": (
            None if res.perturbation is None else float(res.perturbation.fraction_held)
        ),
    }
    if placement is not None:
        record["from_map"] = {"sign": sign_string(placement.sign_index, n)}
    return record


def robot_record(robot, path: str) -> dict:
    """``rpmap robot show --json``: n, m, coordinates, legs with limits, the default grid."""
    return {
        "path": path,
        "name": robot.name,
        "platform": robot.platform.name,
        "n": int(robot.n),
        "m": int(robot.m),
        "coordinates": list(robot.file_coordinate_names()),
        "sign_vectors": 2**robot.n,
        "legs": [
            {
                "kind": leg.kind,
                "base": np.asarray(leg.base, dtype=float),
                "T_min": float(leg.T_min),
                "T_max": float(leg.T_max),
                "k_phi": float(leg.k_phi),
                "gear_ratio": float(leg.gear_ratio),
                "force_unit": leg.force_unit,
            }
            for leg in robot.legs
        ],
        "grid": [
            {
                "name": name,
                "unit": "deg" if axis.angular else "m",
                "lo": float(np.degrees(axis.values[0]) if axis.angular else axis.values[0]),
                "hi": float(np.degrees(axis.values[-1]) if axis.angular else axis.values[-1]),
                "points": int(len(axis.values)),
            }
            for axis, name in zip(robot.workspace, robot.file_coordinate_names())
        ],
        "grid_poses": int(np.prod(robot.grid_shape())),
    }
