"""rpmap.io: one base for every result kind, the same refusals and guarantees for all of them.

Good files of each kind come from small real runs through the CLI; damaged copies are made with
h5py directly (not through rpmap.io), and every reading command must refuse each of them with
exit status 2 and one stderr line naming the file.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.errors import ResultFileError
from rpmap.io.base import KINDS, open_result, write_result
from rpmap.io.stiffness import read_stiffness_file
from rpmap.robot import load_robot

ROOT = Path(__file__).resolve().parent.parent
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
CIRCLE_3RR = ROOT / "configs" / "circle_3rr.yaml"
CROSSHEAD = ROOT / "robots" / "crosshead.yaml"
CROSSHEAD_CYCLE = ROOT / "configs" / "crosshead_cycle.yaml"
PLANAR_4RR_DESIGN = ROOT / "designs" / "planar_4rr.yaml"
GRID_3RR = ["--grid", "x=-0.2:0.2:9", "--grid", "y=-0.2:0.2:9"]
GRID_4RR = ["--grid", "x=0.0:0.5:6", "--grid", "y=0.0:0.5:5"]

RUNS = {
    "areas": ["areas", PLANAR_3RR, *GRID_3RR, "-q", "-j", "1"],
    "capacity": ["capacity", PLANAR_3RR, *GRID_3RR],
    "stiffness": ["stiffness", "control", PLANAR_4RR, "--task", "max-k11", "--load", "4,4"]
    + GRID_4RR,
    "trajectory": ["trajectory", PLANAR_3RR, CIRCLE_3RR, "--t-min", "0.02", "-q"],
    "simulation": ["simulate", CROSSHEAD, CROSSHEAD_CYCLE, "--distribution", "min-norm"]
    + ["--start", "0.9", "--duration", "0.005"],
    "design": ["design", PLANAR_4RR_DESIGN, "--maxiter", "0", "--popsize", "1", "--confirm", "1"],
}
# a good file of another rpmap kind, which the reader of the kind must refuse (capacity readers
# accept an areas map: it can hold /capacity)
OTHER_KIND = {
    "areas": "trajectory",
    "capacity": "stiffness",
    "stiffness": "areas",
    "trajectory": "areas",
    "simulation": "trajectory",
    "design": "areas",
}
DAMAGES = ["truncated", "zero-byte", "partial", "foreign", "other-kind", "incomplete", "future"]


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args])


def readers(kind: str, bad: Path, good: dict[str, Path], tmp: Path) -> list[list]:
    """The CLI commands that read a file of ``kind``."""
    if kind == "areas":
        return [
            ["export", bad, "-o", tmp / "x.csv"],
            ["compare", bad, good["areas"]],
            ["compare", good["areas"], bad],
            ["plot", "areas", bad, "-o", tmp / "x.png"],
        ]
    return [["plot", kind, bad, "-o", tmp / "x.png"]]


@pytest.fixture(scope="module")
def good(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("good")
    files = {}
    for kind, args in RUNS.items():
        out = d / f"{kind}.h5"
        result = invoke([*args, "-o", out])
        assert result.exit_code == 0, result.output
        files[kind] = out
    return files


def damaged_copy(good: dict[str, Path], kind: str, damage: str, d: Path) -> Path:
    """A copy of the good ``kind`` file damaged as named, written with h5py alone."""
    src = good[kind]
    bad = d / f"{kind}_{damage}.h5"
    data = src.read_bytes()
    if damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    elif damage == "zero-byte":
        bad.write_bytes(b"")
    elif damage == "partial":  # a work file left by an interrupted run, given by its name
        bad = d / f"{kind}_partial.h5.partial"
        bad.write_bytes(data)
        with h5py.File(bad, "r+") as f:
            f.attrs["complete"] = False
    elif damage == "foreign":
        with h5py.File(bad, "w") as f:
            f["values"] = np.arange(10.0)
            f.attrs["format"] = "someone-else"
            f.attrs["format_version"] = 1
    elif damage == "other-kind":
        shutil.copyfile(good[OTHER_KIND[kind]], bad)
    elif damage == "incomplete":
        bad.write_bytes(data)
        with h5py.File(bad, "r+") as f:
            f.attrs["complete"] = False
    elif damage == "future":
        bad.write_bytes(data)
        with h5py.File(bad, "r+") as f:
            f.attrs["format_version"] = int(f.attrs["format_version"]) + 1
    else:  # pragma: no cover - DAMAGES lists every case
        raise AssertionError(damage)
    return bad


@pytest.mark.parametrize("damage", DAMAGES)
@pytest.mark.parametrize("kind", list(RUNS))
def test_every_reader_refuses_a_bad_file_in_one_line(good, tmp_path, kind, damage):
    bad = damaged_copy(good, kind, damage, tmp_path)
    for args in readers(kind, bad, good, tmp_path):
        result = invoke(args)
        assert result.exit_code == 2, (args, result.output, result.exception)
        assert isinstance(result.exception, SystemExit), result.exception
        lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1, (args, result.stderr)
        assert lines[0].startswith("rpmap: error:") and str(bad) in lines[0], lines[0]
        assert "Traceback" not in result.output
    with pytest.raises(ResultFileError, match="^" + str(bad).replace(".", r"\.")):
        open_result(bad, kind).close()


@pytest.mark.parametrize("kind", list(RUNS))
def test_good_file_of_each_kind_carries_the_common_root_attrs(good, kind):
    with h5py.File(good[kind], "r") as f:
        a = f.attrs
        assert a["format"] == KINDS[kind].format
        assert int(a["format_version"]) == KINDS[kind].version
        assert bool(a["complete"]) is True
        for key in ("rpmap_version", "robot_name", "robot_path", "robot_yaml", "command"):
            assert str(a[key]), key
        robot_file = Path(str(a["robot_path"]))
        assert str(a["robot_yaml"]) == robot_file.read_text(encoding="utf-8")
        for key in ("started", "finished"):  # ISO 8601 UTC, seconds
            assert np.datetime64(str(a[key]).removesuffix("Z"), "s"), key
            assert str(a[key]).endswith("Z")
        assert str(a["started"]) <= str(a["finished"])
    assert not Path(str(good[kind]) + ".partial").exists()
    assert not Path(str(good[kind]) + ".tmp").exists()


@pytest.mark.parametrize("kind", list(RUNS))
def test_every_dataset_of_every_kind_has_a_unit(good, kind):
    missing = []

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset) and not str(obj.attrs.get("unit", "")):
            missing.append(name)

    with h5py.File(good[kind], "r") as f:
        f.visititems(visit)
    assert missing == []


def test_stiffness_files_are_complete_with_units_of_the_quantities(good):
    robot = load_robot(PLANAR_4RR)
    with h5py.File(good["stiffness"], "r") as f:
        assert bool(f.attrs["complete"]) is True
        units = {}
        f.visititems(
            lambda name, obj: (
                units.__setitem__(name, str(obj.attrs["unit"]))
                if isinstance(obj, h5py.Dataset)
                else None
            )
        )
    assert robot.m == 2 and not any(robot.angular)  # x, y in m, loads in N
    for name in ("result/K_Xa", "result/K_Xp", "result/K_X", "result/eigenvalues"):
        assert units[name] == "N/m", name
    assert units["result/F_e"] == "N, N"
    assert units["result/T"] == ", ".join(robot.force_units)
    assert units["poses/values"] == "m, m"
    assert units["grid/x"] == "m" and units["grid/y"] == "m"
    assert units["result/status"] == "1"


def test_stiffness_file_of_format_version_1_still_reads(good, tmp_path):
    """Version 1 had no ``complete`` (files were renamed into place when written)."""
    old = tmp_path / "v1.h5"
    shutil.copyfile(good["stiffness"], old)
    with h5py.File(old, "r+") as f:
        f.attrs["format_version"] = 1
        del f.attrs["complete"]
    sf = read_stiffness_file(old)
    new = read_stiffness_file(good["stiffness"])
    np.testing.assert_array_equal(sf.data["result/status"], new.data["result/status"])
    np.testing.assert_array_equal(sf.data["result/K_X"], new.data["result/K_X"])


def test_stored_version_1_maps_open(tmp_path):
    for path in sorted((ROOT / "tests" / "maps").glob("*.areas.h5")):
        with open_result(path, "areas") as f:
            assert int(f.attrs["format_version"]) == 1


def test_a_failed_write_leaves_neither_the_result_nor_the_work_file(tmp_path):
    out = tmp_path / "t.h5"
    out.write_bytes(b"previous result")
    with pytest.raises(RuntimeError), write_result(out, "trajectory") as f:
        f.create_dataset("t", data=np.arange(3.0))
        assert Path(str(out) + ".partial").exists()
        raise RuntimeError("interrupted")
    assert out.read_bytes() == b"previous result"
    assert not Path(str(out) + ".partial").exists()


def test_an_interrupted_write_is_refused_by_its_final_name(tmp_path):
    out = tmp_path / "t.h5"
    with h5py.File(Path(str(out) + ".partial"), "w") as f:
        f.attrs["format"] = "rpmap-trajectory"
    for kind in KINDS:
        with pytest.raises(ResultFileError, match="was not completed"):
            open_result(out, kind)
