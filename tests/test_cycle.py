"""Cycle files: validation, exact sampling (checked against finite differences), loads, CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rpmap.errors import RobotFileError
from rpmap.forces.cycle import load_cycle, parse_cycle, read_cycle_csv, sample_cycle

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PLANAR = ("x", "y", "psi")


def crosshead_like() -> dict:
    return {
        "time_step": 0.005,
        "start": {"x": -0.1, "y": -0.05, "psi_deg": 0},
        "segments": [
            {
                "line": {
                    "to": {"x": 0.0},
                    "profile": "accelerate",
                    "v0": 0,
                    "v1": 0.2,
                    "load": {"normal": 50, "constant": [1, 2, 0.5]},
                }
            },
            {
                "arc": {
                    "center": {"x": 0.0, "y": 0.0},
                    "angle_deg": 360,
                    "profile": "constant",
                    "load": {"normal": 50, "tangential": -3},
                }
            },
            {"arc": {"center": {"x": 0.0, "y": -0.1}, "angle_deg": -180, "profile": "decelerate"}},
            {"dwell": {"duration": 0.2}},
        ],
    }


def sampled(doc=None, coords=PLANAR):
    return sample_cycle(parse_cycle(doc or crosshead_like(), coords))


def test_positions_continuous_and_end_where_expected():
    c = sampled()
    step = np.linalg.norm(np.diff(c.X[:, :2], axis=0), axis=1)
    # no jump larger than max speed · dt (speed ≤ 0.2 m/s)
    assert np.max(step) <= 0.2 * 0.005 * (1 + 1e-9)
    np.testing.assert_allclose(c.X[0], [-0.1, -0.05, 0.0], atol=1e-15)
    np.testing.assert_allclose(c.X[-1], [0.0, -0.15, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.Xd[-1], 0.0, atol=1e-12)
    # durations: 2L/v = 1 s, 2π·0.05/0.2, π·0.05·2/0.2, 0.2
    total = 1.0 + 2 * np.pi * 0.05 / 0.2 + np.pi * 0.05 * 2 / 0.2 + 0.2
    np.testing.assert_allclose(c.t[-1], total, rtol=1e-12)
    assert np.all(np.diff(c.t) > 0)


def test_derivatives_match_finite_differences():
    """Oracle only: central differences of the sampled X inside each segment."""
    c = sampled()
    dt = 0.005
    inner = (c.segment[:-2] == c.segment[1:-1]) & (c.segment[2:] == c.segment[1:-1])
    inner &= np.isclose(np.diff(c.t)[:-1], dt) & np.isclose(np.diff(c.t)[1:], dt)
    idx = np.flatnonzero(inner) + 1
    vel_fd = (c.X[idx + 1] - c.X[idx - 1]) / (2 * dt)
    acc_fd = (c.X[idx + 1] - 2 * c.X[idx] + c.X[idx - 1]) / dt**2
    # central differences are O(dt²): |X'''| ≤ v³/R² + … ~ 3.2 m/s³ here → error ≤ 1e-5
    np.testing.assert_allclose(vel_fd, c.Xd[idx], atol=2e-5)
    np.testing.assert_allclose(acc_fd, c.Xdd[idx], atol=2e-3)


def test_arc_radius_constant_and_speeds():
    c = sampled()
    on_circle = c.segment == 1
    r = np.hypot(c.X[on_circle, 0], c.X[on_circle, 1])
    np.testing.assert_allclose(r, 0.05, rtol=1e-12)
    speed = np.linalg.norm(c.Xd[on_circle, :2], axis=1)
    np.testing.assert_allclose(speed, 0.2, rtol=1e-12)
    acc = np.linalg.norm(c.Xdd[on_circle, :2], axis=1)
    np.testing.assert_allclose(acc, 0.2**2 / 0.05, rtol=1e-12)  # centripetal v²/R
    half = c.segment == 2
    np.testing.assert_allclose(np.hypot(c.X[half, 0], c.X[half, 1] + 0.1), 0.05, rtol=1e-12)
    np.testing.assert_allclose(c.X[:, 2], 0.0, atol=1e-15)


def test_orientation_interpolated_linearly_along_lines():
    doc = {
        "time_step": 0.01,
        "start": {"x": 0, "y": 0, "psi_deg": 0},
        "segments": [
            {"line": {"to": {"x": 0.5, "psi_deg": 5}, "profile": "accelerate", "v1": 1}},
            {"line": {"to": {"x": 1.0, "psi_deg": 10}, "profile": "decelerate"}},
        ],
    }
    c = sampled(doc)
    np.testing.assert_allclose(c.X[:, 2], np.radians(10) * c.X[:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(c.Xd[:, 2], np.radians(10) * c.Xd[:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(c.X[-1], [1.0, 0.0, np.radians(10)], atol=1e-12)
    # turning the platform with a different rate on the second line is a velocity jump
    doc["segments"][1]["line"]["to"]["psi_deg"] = 20
    with pytest.raises(RobotFileError, match=r"segments\[1\].line: velocity jumps"):
        parse_cycle(doc, PLANAR)


def test_loads_normal_toward_centre_and_tangential_along_motion():
    c = sampled()
    arc = c.segment == 1
    radial = c.X[arc, :2] / np.linalg.norm(c.X[arc, :2], axis=1, keepdims=True)
    tangent = c.Xd[arc, :2] / np.linalg.norm(c.Xd[arc, :2], axis=1, keepdims=True)
    F = c.F_e[arc, :2]
    np.testing.assert_allclose(np.sum(F * radial, axis=1), -50.0, rtol=1e-12)
    np.testing.assert_allclose(np.sum(F * tangent, axis=1), -3.0, atol=1e-12)
    # line along +x: left normal is +y, plus the constant part
    line = c.segment == 0
    np.testing.assert_allclose(c.F_e[line], np.tile([1.0, 52.0, 0.5], (line.sum(), 1)), atol=1e-12)
    assert np.all(c.F_e[c.segment == 2] == 0)


def test_circle_of_fig_5_5():
    c = load_cycle(CONFIGS / "circle_3rr.yaml", ("x", "y"))
    assert c.n_points == 100 and c.quasi_static
    np.testing.assert_allclose(np.hypot(c.X[:, 0], c.X[:, 1]), 0.1, rtol=1e-12)
    np.testing.assert_allclose(c.F_e, np.tile([5.0, 0.0], (100, 1)))
    assert np.all(c.Xd == 0) and np.all(c.Xdd == 0)
    assert len(np.unique(np.round(c.X, 12), axis=0)) == 100


def test_crosshead_config_samples():
    c = load_cycle(CONFIGS / "crosshead_cycle.yaml", PLANAR)
    assert not c.quasi_static
    np.testing.assert_allclose(c.X[0], [0.2, 0.25, 0.0])
    np.testing.assert_allclose(c.X[-1], [0.3, 0.15, 0.0], atol=1e-12)
    np.testing.assert_allclose(c.Xd[[0, -1]], 0.0, atol=1e-12)
    assert np.all(c.X[:, 2] == 0)


def test_csv_round_trip(tmp_path):
    c = sampled()
    cols = [
        "t",
        "x",
        "y",
        "psi_deg",
        "dx",
        "dy",
        "dpsi_deg",
        "ddx",
        "ddy",
        "ddpsi_deg",
        "Fe_x",
        "Fe_psi",
    ]
    deg = np.degrees
    data = np.column_stack(
        [
            c.t,
            c.X[:, 0],
            c.X[:, 1],
            deg(c.X[:, 2]),
            c.Xd[:, 0],
            c.Xd[:, 1],
            deg(c.Xd[:, 2]),
            c.Xdd[:, 0],
            c.Xdd[:, 1],
            deg(c.Xdd[:, 2]),
            c.F_e[:, 0],
            c.F_e[:, 2],
        ]
    )
    path = tmp_path / "c.csv"
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")
    back = read_cycle_csv(path, PLANAR)
    for name in ("t", "X", "Xd", "Xdd"):
        np.testing.assert_allclose(getattr(back, name), getattr(c, name), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(back.F_e[:, [0, 2]], c.F_e[:, [0, 2]])
    assert np.all(back.F_e[:, 1] == 0) and not back.quasi_static


@pytest.mark.parametrize(
    ("header", "rows", "key"),
    [
        ("t,x,y,psi", ["0,0,0,0"], "column psi"),  # angle without _deg
        ("t,x,y,psi_deg,dx", ["0,0,0,0,0"], "column dy"),  # partial derivatives
        ("t,x,psi_deg", ["0,0,0"], "column y"),  # missing coordinate
        ("t,x,y,psi_deg", ["0,0,0,0", "0,1,1,1"], "row 3, column t"),
        ("t,x,y,psi_deg", ["0,0,zero,0"], "row 2, column y"),
    ],
)
def test_bad_csv(tmp_path, header, rows, key):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join([header, *rows]) + "\n")
    with pytest.raises(RobotFileError) as e:
        read_cycle_csv(path, PLANAR)
    assert e.value.key_path == key
    assert "\n" not in str(e.value)


def edit(path_keys, value):
    doc = crosshead_like()
    node = doc
    for k in path_keys[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path_keys[-1]]
    else:
        node[path_keys[-1]] = value
    return doc


@pytest.mark.parametrize(
    ("doc", "key", "words"),
    [
        (edit(["segments", 1, "arc", "angle_deg"], 0), "segments[1].arc.angle_deg", "non-zero"),
        (edit(["segments", 3, "dwell", "duration"], -1.0), "segments[3].dwell.duration", "> 0"),
        (edit(["segments", 3, "dwell", "duration"], 0), "segments[3].dwell.duration", "> 0"),
        (edit(["segments", 1, "arc", "radius"], 2), "segments[1].arc.radius", "unknown key"),
        (
            edit(["segments", 0, "line", "to"], {"q": 1}),
            "segments[0].line.to.q",
            "unknown coordinate",
        ),
        (edit(["segments", 0, "line", "to"], {"psi": 1}), "segments[0].line.to.psi", "psi_deg"),
        (edit(["start"], {"x": 0, "y": 0}), "start", "missing coordinate psi_deg"),
        (edit(["time_step"], 0), "time_step", "> 0"),
        (edit(["segments", 1, "arc", "from"], {"x": 0.01}), "segments[1].arc.from", "continue"),
        # velocity jump: the circle turns the other way at B
        (edit(["segments", 1, "arc", "angle_deg"], -360), "segments[1].arc", "velocity jumps"),
        # velocity jump: constant speed different from the line's end speed
        (edit(["segments", 1, "arc", "speed"], 0.3), "segments[1].arc", "velocity jumps"),
        (edit(["segments", 0, "line", "profile"], "jerk"), "segments[0].line.profile", "one of"),
        (edit(["segments", 0, "line", "v1"], KeyError), "segments[0].line", "needs v1 or duration"),
        (edit(["segments", 2, "arc", "v1"], 0.5), "segments[2].arc.v1", "decelerate"),
        (
            edit(["segments", 0, "line", "load"], {"constant": [1, 2]}),
            "segments[0].line.load.constant",
            "3 values",
        ),
        (edit(["segments", 3, "dwell", "load"], {"normal": 5}), "segments[3].dwell.load", "dwell"),
        (edit(["segments", 2], {"spiral": {}}), "segments[2].spiral", "unknown segment kind"),
        (edit(["segments"], []), "segments", "non-empty"),
        (edit(["speed"], 1), "speed", "unknown key"),
    ],
)
def test_bad_cycles_name_segment_and_key(doc, key, words):
    with pytest.raises(RobotFileError) as e:
        parse_cycle(doc, PLANAR, path="c.yaml")
    assert e.value.key_path == key
    assert words in e.value.message
    assert str(e.value).startswith(f"c.yaml: {key}: ")
    assert "\n" not in str(e.value)


def test_corner_needs_a_stop():
    doc = {
        "time_step": 0.01,
        "start": {"x": 0, "y": 0},
        "segments": [
            {"line": {"to": {"x": 1}, "speed": 1}},
            {"line": {"to": {"y": 1}, "speed": 1}},
        ],
    }
    with pytest.raises(RobotFileError, match=r"segments\[1\].line: velocity jumps"):
        parse_cycle(doc, ("x", "y"))
    ok = {
        "time_step": 0.01,
        "start": {"x": 0, "y": 0},
        "segments": [
            {"line": {"to": {"x": 1}, "profile": "accelerate", "v1": 1}},
            {"line": {"to": {"x": 2}, "profile": "decelerate"}},
            {"dwell": {"duration": 0.1}},
            {"line": {"to": {"y": 1}, "profile": "accelerate", "duration": 1}},
        ],
    }
    c = sample_cycle(parse_cycle(ok, ("x", "y")))
    np.testing.assert_allclose(c.X[-1], [2.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(c.Xd[-1], [0.0, 2.0], atol=1e-12)  # 2L/T


def test_unknown_coordinates_follow_the_robot():
    doc = {
        "time_step": 0.1,
        "start": {"x": 0, "y": 0, "z": 0},
        "segments": [{"line": {"to": {"z": 0.1}, "duration": 1}}],
    }
    c = sample_cycle(parse_cycle(doc, ("x", "y", "z")))
    np.testing.assert_allclose(c.Xd[:, 2], 0.1)
    with pytest.raises(RobotFileError, match="start.z: unknown coordinate"):
        parse_cycle(doc, ("x", "y"))


def test_yaml_file_errors(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(crosshead_like()))
    assert load_cycle(p, PLANAR).n_points > 100
    p.write_text("segments: [unclosed\n")
    with pytest.raises(RobotFileError, match="invalid YAML"):
        load_cycle(p, PLANAR)
    with pytest.raises(RobotFileError, match="no such file"):
        load_cycle(tmp_path / "missing.yaml", PLANAR)
