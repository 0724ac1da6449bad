"""Attacks on the output side (issue 15): outputs that are inputs, failing writes, damaged or
forged HDF5 files, early interrupts and the resume identity.

Every CLI case runs under a time limit, must give one line ``rpmap: error: …`` with exit 2 (or exit
0), no traceback, and must leave every input file byte for byte as it was (the helpers of
tests/test_attacks_inputs.py).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

import rpmap.io.areas as io_areas
from rpmap.cli import main
from rpmap.errors import ResultFileError
from rpmap.io.areas import VOLATILE_ATTRS, partial_path, read_map
from rpmap.io.workfile import work_progress
from tests.test_attacks_inputs import assert_one_line_error, run, time_limit
from tests.test_reliability import assert_same_files

ROOT = Path(__file__).resolve().parents[1]
PLANAR_3RR = ROOT / "robots" / "planar_3rr.yaml"
CIRCLE_3RR = ROOT / "configs" / "circle_3rr.yaml"
STORED_MAP = ROOT / "tests" / "maps" / "planar_3rr.areas.h5"
#: A small grid of planar_3rr (coordinates x, y): 63 poses, a map in well under a second.
SMALL_GRID = ["--grid", "x=-0.1:0.1:9", "--grid", "y=-0.1:0.1:7"]
SUBPROCESS_SECONDS = 60
DESIGN = ROOT / "designs" / "planar_4rr.yaml"


@pytest.fixture
def inputs(tmp_path):
    """Copies of a robot, a cycle and a stored map in a temporary directory."""
    paths = {
        "robot": tmp_path / "R.yaml",
        "cycle": tmp_path / "C.yaml",
        "map": tmp_path / "M.h5",
    }
    shutil.copy(PLANAR_3RR, paths["robot"])
    shutil.copy(CIRCLE_3RR, paths["cycle"])
    shutil.copy(STORED_MAP, paths["map"])
    return paths


def files_in(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


# ---------------------------------------------------------------------------------------------
# class 1: an output that is an input


def _same_file_cases(p):
    link = p["robot"].parent / "link.yaml"
    os.link(p["robot"], link)
    r, c, m = p["robot"], p["cycle"], p["map"]
    return [
        (["areas", r, "-o", r, "-q"], "-o is the input ROBOT_FILE"),
        (["areas", r, "-o", link, "-q"], "-o is the input ROBOT_FILE"),  # a hard link
        (["export", m, "-o", m], "-o is the input MAP_FILE"),
        (["capacity", r, "-o", r, "-q"], "-o is the input ROBOT.yaml"),
        (["trajectory", r, c, "--t-min", "0.02", "--csv", c, "-q"], "--csv is the input CYCLE"),
        (["trajectory", r, c, "-o", c, "-q"], "-o is the input CYCLE.yaml"),
        (["trajectory", r, c, "--areas", m, "-o", m, "-q"], "-o is the input --areas"),
        (["trajectory", r, c, "-o", "X", "--csv", "X", "-q"], "-o and --csv are the same file"),
        (["stiffness", "control", r, "--task", "isotropic", "-o", r], "-o is the input ROBOT"),
        (["robot", "draw", r, "-o", link], "-o is the input ROBOT.yaml"),
        (["plot", "coverage", m, "-o", m], "-o is the input MAP.h5"),
        (["simulate", r, c, "--csv", c], "--csv is the input CYCLE.yaml"),
        (["simulate", r, c, "-o", "X", "--csv", "X"], "-o and --csv are the same file"),
        (["plot", "simulation", m, "-o", m], "-o is the input RESULT.h5"),
        (["robot", "import", "caspr", c, r, "-o", c], "-o is the input BODIES.xml"),
    ]


def test_no_command_writes_over_its_input(inputs):
    folder = inputs["robot"].parent
    for args, message in _same_file_cases(inputs):
        before = files_in(folder)
        result = run(args, list(inputs.values()))
        assert_one_line_error(result, message, "nothing was written")
        assert files_in(folder) == before, args  # no output, no work file


def test_dash_for_a_file_output_is_refused_not_written(inputs, monkeypatch):
    """``-o -`` where the output is an HDF5 result or a figure: one line, nothing written (no
    file named ``-``, no work file)."""
    folder = inputs["robot"].parent
    monkeypatch.chdir(folder)
    r, c, m = inputs["robot"], inputs["cycle"], inputs["map"]
    for args in (
        ["areas", r, *SMALL_GRID, "-q", "-o", "-"],
        ["capacity", r, "-q", "-o", "-"],
        ["trajectory", r, c, "--t-min", "0.02", "-q", "-o", "-"],
        ["stiffness", "control", r, "--task", "isotropic", "-o", "-"],
        ["plot", "coverage", m, "-o", "-"],
        ["robot", "draw", r, "-o", "-"],
    ):
        before = files_in(folder)
        result = run(args, list(inputs.values()))
        assert_one_line_error(result, "-o -", "not standard output")
        assert files_in(folder) == before, args


def test_dash_is_stdout_never_a_file_of_that_name(inputs, monkeypatch):
    """``-o -`` / ``--csv -`` write to stdout: a file named ``-`` (here even the input cycle) is
    neither refused as the same file nor written."""
    folder = inputs["robot"].parent
    monkeypatch.chdir(folder)
    dash = folder / "-"
    shutil.copy(inputs["cycle"], dash)
    before = dash.read_bytes()
    runner = CliRunner()
    result = runner.invoke(main, ["export", str(inputs["map"]), "-o", "-"])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("x,y,")
    args = ["trajectory", str(inputs["robot"]), "./-", "--t-min", "0.02", "-o", "T.h5"]
    result = runner.invoke(main, [*args, "--csv", "-", "-q"])
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("t,")
    assert dash.read_bytes() == before
    assert files_in(folder) == {"R.yaml", "C.yaml", "M.h5", "-", "T.h5"}


# ---------------------------------------------------------------------------------------------
# class 3: write errors, atomic writers


def test_writes_to_unwritable_places_are_one_line(inputs, tmp_path):
    r, c, m = inputs["robot"], inputs["cycle"], inputs["map"]
    missing = tmp_path / "no" / "such" / "dir"
    full_png = tmp_path / "full.png"
    full_png.symlink_to("/dev/full")  # a full disk
    t = tmp_path / "t.h5"
    cases = [
        (["export", m, "-o", missing / "m.csv"], missing / "m.csv"),
        (["export", m, "-o", "/dev/full"], "/dev/full"),
        (["robot", "draw", r, "-o", missing / "r.png"], missing / "r.png"),
        (["plot", "coverage", m, "-o", full_png], full_png),
        (["plot", "coverage", m, "-o", missing / "c.png"], missing / "c.png"),
        (["trajectory", r, c, "--t-min", "0.02", "-o", missing / "t.h5", "-q"], missing / "t.h5"),
        (["trajectory", r, c, "--t-min", "0.02", "-o", t, "--csv", "/dev/full", "-q"], "/dev/full"),
        (["areas", r, *SMALL_GRID, "-j", "1", "-q", "-o", missing / "a.h5"], missing / "a.h5"),
        (["design", DESIGN, "--maxiter", "1", "-o", missing / "d.h5"], missing / "d.h5"),
    ]
    for args, target in cases:
        result = run(args, list(inputs.values()))
        line = assert_one_line_error(result, f"{target}", "cannot be written")
        assert "No such file" in line or "No space left" in line, line
    assert os.path.realpath(full_png) == "/dev/full"  # written in place, never replaced
    assert not list(tmp_path.rglob("*.tmp")) and not list(tmp_path.rglob("*.partial"))


def _limited(seconds_limit_bytes: int):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (seconds_limit_bytes, seconds_limit_bytes))

    return limit


def rpmap_subprocess(args, cwd, limit_bytes=None, **kwargs):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "rpmap", *map(str, args)],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=SUBPROCESS_SECONDS,
        preexec_fn=None if limit_bytes is None else _limited(limit_bytes),
        **kwargs,
    )


def test_a_file_size_limit_is_one_line_and_leaves_the_previous_files(inputs, tmp_path):
    """``ulimit -f``: trajectory (HDF5 and CSV) and export give one line, the previous outputs stay
    as they were, no temporary file is left; areas is refused before it starts (HDF5 crashes the
    process when its own writes fail)."""
    r, c, m = inputs["robot"], inputs["cycle"], inputs["map"]
    (tmp_path / "t.h5").write_bytes(b"previous result")
    (tmp_path / "m.csv").write_text("previous csv")
    before = files_in(tmp_path)
    for args, path in [
        (["trajectory", r, c, "--t-min", "0.02", "-o", "t.h5", "-q"], "t.h5"),
        (["export", m, "-o", "m.csv"], "m.csv"),
        (["areas", r, "-j", "1", "-q", "-o", "a.h5"], "a.h5"),
    ]:
        result = rpmap_subprocess(args, tmp_path, limit_bytes=4096)
        lines = result.stderr.splitlines()
        assert result.returncode == 2 and len(lines) == 1, (args, result.returncode, result.stderr)
        assert lines[0].startswith(f"rpmap: error: {path}: "), lines
        assert "File too large" in lines[0] or "file-size limit" in lines[0], lines
        assert result.stdout == ""  # trajectory does not print a result it then loses
    assert files_in(tmp_path) == before
    assert (tmp_path / "t.h5").read_bytes() == b"previous result"
    assert (tmp_path / "m.csv").read_text() == "previous csv"


def test_a_disk_filling_during_a_map_is_one_line_then_resume(tmp_path, monkeypatch):
    """ENOSPC in the middle of ``areas`` (after the first chunks, half-way through a record):
    one line naming the work file, exit 2; with space again, ``--resume`` gives the map of an
    uninterrupted run."""
    import errno

    import rpmap.io.workfile as workfile

    robot_file = tmp_path / "R.yaml"
    shutil.copy(PLANAR_3RR, robot_file)
    args = ["areas", robot_file, *SMALL_GRID, "--chunk-size", "8", "-j", "1", "-q"]
    assert run([*args, "-o", tmp_path / "ref.h5"], [robot_file]).exit_code == 0
    real_write_all = workfile._write_all
    # the disk fills 500 bytes into the chunk records (the header, written first, is not
    # counted: its size changes with the file layout)
    budget = {"calls": 0, "bytes": 500}

    def filling(fd, data):
        budget["calls"] += 1
        view = memoryview(data).cast("B")
        if budget["calls"] == 1:
            return real_write_all(fd, view)
        room = max(0, min(view.nbytes, budget["bytes"]))
        budget["bytes"] -= room
        real_write_all(fd, view[:room])
        if room < view.nbytes:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    out = tmp_path / "m.h5"
    with monkeypatch.context() as patch:
        patch.setattr(workfile, "_write_all", filling)
        result = run([*args, "-o", out], [robot_file])
    assert_one_line_error(result, f"{out}.partial: cannot be written: No space left on device")
    assert not out.exists() and partial_path(out).exists()
    done = work_progress(partial_path(out))
    assert 0 < done.sum() < done.size
    result = run([*args, "-o", out, "--resume"], [robot_file])
    assert result.exit_code == 0, result.output
    assert_same_files(out, tmp_path / "ref.h5", ignore_attrs=SAME_MAP_IGNORES)


#: Attributes that differ between two runs of one command (times, the command line) and HDF5's
#: own dimension-scale bookkeeping.
SAME_MAP_IGNORES = set(VOLATILE_ATTRS) | {"created"}

#: ``python -c`` program: ``rpmap ARGS -o OUT`` in this process for every (limit, OUT) given, each
#: under a file-size limit (``ulimit -f``, RLIMIT_FSIZE; SIGXFSZ ignored, so a write fails with
#: EFBIG) that is lifted again after it; one JSON line per run. The commands' up-front check of
#: the limit is switched off: it stands for a disk that fills while the command runs, which no
#: check can see coming.
UNDER_FILE_SIZE_LIMITS = r"""
import json, resource, signal, sys
import joblib  # before any limit: its import probes shared memory (a file)
import rpmap.outputfile
rpmap.outputfile.check_size_limit = lambda path, n_bytes: None
from click.testing import CliRunner
from rpmap.cli import main
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
args, runs = json.loads(sys.argv[1]), json.loads(sys.argv[2])
_, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
for limit, out in runs:
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, hard))
    try:
        result = CliRunner().invoke(main, [*args, "-o", out])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (hard, hard))
    crashed = result.exception is not None and not isinstance(result.exception, SystemExit)
    print(json.dumps([limit, out, result.exit_code, result.output, crashed]), flush=True)
"""

#: The chunked commands on a small grid of 8 chunks: a map with every kind of per-pose result
#: (``--capacity``) and a capacity file (one runner, two work-file writers).
CHUNKED_COMMANDS = {
    "areas": ["areas", "R.yaml", *SMALL_GRID, "--chunk-size", "8", "-j", "1", "-q"],
    "areas --capacity": [
        "areas", "R.yaml", *SMALL_GRID, "--chunk-size", "8", "-j", "1", "-q", "--capacity",
    ],
    "capacity": ["capacity", "R.yaml", *SMALL_GRID, "--chunk-size", "8", "-j", "1", "-q"],
}  # fmt: skip


def _work_file_sizes(command, tmp_path, monkeypatch) -> tuple[int, int]:
    """Bytes of the command's work file with its header only, and with every chunk written."""
    import rpmap.io.areas
    import rpmap.io.capacity

    writer = rpmap.io.capacity.CapacityWriter if command[0] == "capacity" else (
        rpmap.io.areas.MapWriter
    )
    sizes = []
    for method in ("write_chunks", "finalize"):
        out = tmp_path / f"s{len(sizes):07d}.h5"  # as long as the runs' names: same header

        def interrupted(self, *args, **kwargs):
            raise KeyboardInterrupt

        with monkeypatch.context() as patch:
            patch.setattr(writer, method, interrupted)
            assert run([*command, "-o", out]).exit_code == 130
        sizes.append(partial_path(out).stat().st_size)
        partial_path(out).unlink()
    return sizes[0], sizes[1]


@pytest.mark.parametrize("name", ["areas --capacity", "capacity"])
def test_a_file_size_limit_anywhere_is_one_line_and_resume_gives_the_same_file(
    name, tmp_path, monkeypatch
):
    """A file-size limit that the work file (header, each chunk record, mid-record) or the
    final file reaches: one line and exit 2, never a traceback; then, with the limit lifted,
    ``--resume`` finishes the work file into the file of an uninterrupted run (every dataset
    and attribute but the times), or — when no work file was made — says in one line that
    there is nothing to resume."""
    shutil.copy(PLANAR_3RR, tmp_path / "R.yaml")
    monkeypatch.chdir(tmp_path)
    command = CHUNKED_COMMANDS[name]
    assert run([*command, "-o", "ref.h5"]).exit_code == 0
    header, work = _work_file_sizes(command, tmp_path, monkeypatch)
    final = (tmp_path / "ref.h5").stat().st_size
    assert header < work < final
    limits = sorted(
        {header // 2, header - 1, header, work - 1, work, (work + final) // 2}
        | {header + (work - header) * i // 5 + i for i in range(1, 5)}  # in the chunk records
        | {work - (work - header) // 50}  # in the last write
    )
    runs = [(limit, f"m{limit:07d}.h5") for limit in limits]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.run(
        [sys.executable, "-c", UNDER_FILE_SIZE_LIMITS, json.dumps(command), json.dumps(runs)],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=SUBPROCESS_SECONDS * 2,
    )  # fmt: skip
    assert child.returncode == 0, child.stderr
    results = [json.loads(line) for line in child.stdout.splitlines()]
    assert [r[0] for r in results] == limits
    for limit, out, code, output, crashed in results:
        lines = output.splitlines()
        assert not crashed and code == 2 and len(lines) == 1, (limit, code, output)
        assert lines[0].startswith(f"rpmap: error: {out}."), (limit, lines)
        assert "cannot be written: File too large" in lines[0], (limit, lines)
        assert not Path(out).exists() and not Path(f"{out}.tmp").exists(), limit
        kept = partial_path(out).exists()
        resumed = run([*command, "-o", out, "--resume"])
        if kept:
            assert resumed.exit_code == 0, (limit, resumed.output)
            assert_same_files(Path(out), Path("ref.h5"), ignore_attrs=SAME_MAP_IGNORES)
        else:  # the header was never whole: nothing was kept
            assert limit < header, limit
            assert_one_line_error(resumed, "nothing to resume", "run without --resume")
    assert not list(tmp_path.glob("*.tmp"))


def test_a_work_file_cut_or_damaged_anywhere_resumes_to_the_same_map(tmp_path, monkeypatch):
    """What a kill leaves at any moment — the work file cut after any byte — and bytes damaged
    after the fact: ``--resume`` keeps the chunk records that are whole and match their
    checksums, computes the others again and gives the map of an uninterrupted run; a cut or
    damaged header is refused in one line (run without --resume)."""
    shutil.copy(PLANAR_3RR, tmp_path / "R.yaml")
    monkeypatch.chdir(tmp_path)
    command = CHUNKED_COMMANDS["areas"]
    assert run([*command, "-o", "ref.h5"]).exit_code == 0
    header, work = _work_file_sizes(command, tmp_path, monkeypatch)
    with monkeypatch.context() as patch:
        patch.setattr(io_areas.MapWriter, "finalize", lambda self, **k: (_ for _ in ()).throw(
            KeyboardInterrupt))
        assert run([*command, "-o", "whole.h5"]).exit_code == 130
    whole = partial_path(Path("whole.h5")).read_bytes()
    assert len(whole) == work and work_progress(Path("whole.h5.partial")).all()
    cuts = {header, header + 1, header + (work - header) // 3, (header + work) // 2, work - 1}
    damages = {f"cut at {n}": whole[:n] for n in sorted(cuts)}
    for n in (header + 5, (header + 2 * work) // 3):  # one byte flipped in a record
        damages[f"byte {n} flipped"] = whole[:n] + bytes([whole[n] ^ 0x10]) + whole[n + 1 :]
    damages["garbage after the records"] = whole + os.urandom(100)
    for what, content in damages.items():
        out = Path(f"m{len(content)}-{abs(hash(what)) % 1000}.h5")
        partial_path(out).write_bytes(content)
        result = run([*command, "-o", out, "--resume"])
        assert result.exit_code == 0, (what, result.output)
        assert_same_files(out, Path("ref.h5"), ignore_attrs=SAME_MAP_IGNORES)
    for n in (0, 7, header // 2, header - 1):  # the header cut or damaged
        for content in {whole[:n], whole[:n] + bytes([whole[n] ^ 1]) + whole[n + 1 :]}:
            out = Path(f"h{n}-{len(content)}.h5")
            partial_path(out).write_bytes(content)
            result = run([*command, "-o", out, "--resume"])
            assert_one_line_error(result, "damaged work file", "run without --resume")


def test_export_is_atomic(inputs, tmp_path, monkeypatch):
    """A write failing half-way leaves the previous CSV as it was and no temporary file."""
    out = tmp_path / "m.csv"
    out.write_text("previous csv")
    real = io_areas.MapFile.poses_file_units

    def poses_then_fail(self):
        poses = real(self)
        return np.concatenate([poses, np.full((1, poses.shape[1]), np.nan)])  # one row too many

    monkeypatch.setattr(io_areas.MapFile, "poses_file_units", poses_then_fail)
    with time_limit(20):
        result = CliRunner().invoke(main, ["export", str(inputs["map"]), "-o", str(out)])
    assert isinstance(result.exception, IndexError)  # after some rows were written
    assert out.read_text() == "previous csv"
    assert files_in(tmp_path) == {"m.csv", *(p.name for p in inputs.values())}


# ---------------------------------------------------------------------------------------------
# class 7: damaged or forged HDF5


def _forge(path: Path, how: str) -> None:
    with h5py.File(path, "r+") as f:
        if how == "soft-link loop":
            del f["grid/x"]
            f["grid/x"] = h5py.SoftLink("/grid/x")
        elif how == "external link":
            del f["summary/coverage"]
            f["summary/coverage"] = h5py.ExternalLink("/etc/passwd", "/x")
        elif how == "self link":
            f["summary/self"] = h5py.SoftLink("/summary")
        elif how == "string bit table":
            shape = f["result/good"].shape
            del f["result/good"]
            f.create_dataset("result/good", data=np.full(shape, "ff", dtype="S2"))
        elif how == "wrong-shape labels":
            labels = f["areas/labels"][()]
            del f["areas/labels"]
            f.create_dataset("areas/labels", data=labels[:, :-1])
        elif how == "NaN grid":
            f["grid/x"][2] = np.nan
        elif how == "complete 'false'":
            f.attrs["complete"] = "false"
        elif how == "complete 1":
            f.attrs["complete"] = 1
        elif how == "reversed sign strings":
            strings = f["signs/strings"][()]
            del f["signs/strings"]
            f.create_dataset("signs/strings", data=strings[::-1])


FORGERIES = {
    "soft-link loop": "soft link",
    "external link": "link to another file",
    "self link": "soft link",
    "string bit table": "result/good has type |S2, expected uint8",
    "wrong-shape labels": "areas/labels has shape",
    "NaN grid": "grid axis x must be a non-empty list of finite numbers",
    "complete 'false'": "was not completed",
    "complete 1": "was not completed",
    "reversed sign strings": "sign strings or the sign matrix are not those of n = 3",
}


@pytest.mark.parametrize("how", list(FORGERIES))
def test_forged_maps_are_one_line(inputs, how):
    m = inputs["map"]
    _forge(m, how)
    for args in (["export", m, "-o", "-"], ["plot", "coverage", m, "-o", m.with_suffix(".png")]):
        result = run(args, [m])
        assert_one_line_error(result, str(m), FORGERIES[how])
    with pytest.raises(ResultFileError, match=FORGERIES[how].replace("|", r"\|")):
        read_map(m)


def test_a_forged_trajectory_file_is_one_line(inputs, tmp_path):
    t = tmp_path / "t.h5"
    args = ["trajectory", inputs["robot"], inputs["cycle"], "--t-min", "0.02", "-q", "-o", t]
    assert run(args, [inputs["robot"], inputs["cycle"]]).exit_code == 0
    with h5py.File(t, "r+") as f:
        rows = f["T_a"].shape[0]
        del f["T_a"]
        f.create_dataset("T_a", data=np.full((rows, 3), "1.0", dtype="S3")).attrs["unit"] = "N m"
    result = run(["plot", "trajectory", t, "-o", tmp_path / "t.png"], [t])
    assert_one_line_error(result, f"{t}: T_a has type |S3")


def _flip_bytes(path: Path, dataset: str, count: int = 200) -> None:
    """Invert ``count`` bytes in the middle of the stored data of ``dataset``."""
    with h5py.File(path, "r") as f:
        ds = f[dataset]
        if ds.chunks:
            info = ds.id.get_chunk_info(0)
            offset, size = info.byte_offset, info.size
        else:
            offset, size = ds.id.get_offset(), ds.id.get_storage_size()
    count = min(count, size // 2)
    start = offset + (size - count) // 2
    with open(path, "r+b") as fh:
        fh.seek(start)
        data = bytearray(fh.read(count))
        fh.seek(start)
        fh.write(bytes(b ^ 0xFF for b in data))


@pytest.fixture(scope="module")
def fresh_map(tmp_path_factory):
    """A planar_3rr map made now (with checksums): small grid."""
    folder = tmp_path_factory.mktemp("fresh")
    out = folder / "fresh.areas.h5"
    result = run(["areas", PLANAR_3RR, *SMALL_GRID, "-j", "1", "-q", "-o", out], [PLANAR_3RR])
    assert result.exit_code == 0, result.output
    return out


@pytest.mark.parametrize(
    ("dataset", "why"),
    [("summary/coverage", "checksum"), ("grid/y", "checksum"), ("result/good", "zlib checksum")],
)
def test_flipped_bytes_in_a_dataset_are_found(fresh_map, tmp_path, dataset, why):
    with h5py.File(fresh_map, "r") as f:
        assert f["summary/coverage"].fletcher32 and f["poses/reachable"].fletcher32
    m = tmp_path / "m.h5"
    shutil.copy(fresh_map, m)
    _flip_bytes(m, dataset)
    result = run(["export", m, "-o", os.devnull], [m])
    assert_one_line_error(result, f"{m}: dataset {dataset} is damaged ({why})")


def test_checksums_do_not_change_the_values(fresh_map, tmp_path):
    """The same map with and without Fletcher32 (the stored maps have none): equal datasets."""
    plain = tmp_path / "plain.h5"
    with h5py.File(fresh_map, "r") as src, h5py.File(plain, "w") as dst:
        for key, value in src.attrs.items():
            dst.attrs[key] = value

        def copy(name, obj):
            if isinstance(obj, h5py.Dataset):
                dst.create_dataset(name, data=obj[()])
            else:
                dst.require_group(name)
            for key, value in obj.attrs.items():
                dst[name].attrs[key] = value

        src.visititems(copy)
        assert not dst["summary/coverage"].fletcher32
    a, b = read_map(fresh_map), read_map(plain)
    for what in ("good_bits", "undecided_bits", "reachable", "singular", "conditioning", "coverage"):
        assert np.array_equal(getattr(a, what), getattr(b, what)), what


# ---------------------------------------------------------------------------------------------
# class 8: Ctrl-C in the first milliseconds


def test_an_interrupt_while_the_header_is_written_leaves_a_resumable_file_or_none(
    tmp_path, monkeypatch
):
    out = tmp_path / "m.h5"
    robot_file = tmp_path / "R.yaml"
    shutil.copy(PLANAR_3RR, robot_file)

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(io_areas, "write_grid", interrupted)  # half-way through the header
    result = run(["areas", robot_file, *SMALL_GRID, "-j", "1", "-q", "-o", out], [robot_file])
    assert result.exit_code == 130
    assert "nothing written" in result.output
    assert files_in(tmp_path) == {"R.yaml"}  # no work file, no half-written header


def test_an_interrupt_is_never_swallowed(tmp_path, monkeypatch):
    """A Ctrl-C outside the chunk loop (here: while the robot is loaded) ends with 130, not
    click's 'Aborted!' and 1."""
    import rpmap.robot

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(rpmap.robot, "load_robot", interrupted)
    result = run(["areas", PLANAR_3RR, "-q", "-o", tmp_path / "m.h5"])
    assert result.exit_code == 130 and "Aborted" not in result.output


#: ``python -m rpmap ARGS`` that says "started" once Python is up and rpmap's code begins (a
#: SIGINT while the interpreter itself starts is Python's, before any rpmap code); SIGINT is
#: then the default action until rpmap/__main__.py takes it over.
STARTED = (
    "import signal, sys, runpy; signal.signal(signal.SIGINT, signal.SIG_DFL); "
    "print('started', flush=True); sys.argv = ['rpmap', *sys.argv[1:]]; "
    "runpy.run_module('rpmap', run_name='__main__')"
)


def test_sigint_in_the_first_milliseconds_then_resume(tmp_path):
    """SIGINT at several early moments of ``rpmap areas``: exit 130 (or killed by SIGINT before
    the command starts), and ``--resume`` accepts whatever work file is left and gives the map
    of an uninterrupted run."""
    robot_file = tmp_path / "R.yaml"
    shutil.copy(PLANAR_3RR, robot_file)
    args = ["areas", robot_file, *SMALL_GRID, "--chunk-size", "8", "-j", "1", "-q"]
    assert run([*args, "-o", tmp_path / "ref.h5"], [robot_file]).exit_code == 0
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    expected = read_map(tmp_path / "ref.h5")
    for delay in (0.0, 0.05, 0.5):
        out = tmp_path / f"m{delay}.h5"
        proc = subprocess.Popen(
            [sys.executable, "-c", STARTED, *map(str, args), "-o", out.name],
            cwd=tmp_path,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout.readline() == "started\n"
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=SUBPROCESS_SECONDS)
        assert "Traceback" not in stderr, stderr
        if out.exists():  # finished before the signal came
            assert proc.returncode in (0, 130), (delay, proc.returncode, stderr)
        else:
            assert proc.returncode in (130, -signal.SIGINT), (delay, proc.returncode, stderr)
            resume = [*args, "-o", out.name] + (["--resume"] if partial_path(out).exists() else [])
            again = rpmap_subprocess(resume, tmp_path)
            assert again.returncode == 0, (delay, again.stderr)
        got = read_map(out)
        for what in ("good_bits", "undecided_bits", "reachable", "singular", "conditioning"):
            assert np.array_equal(getattr(got, what), getattr(expected, what)), (delay, what)


def console_entry_point() -> tuple[str, str]:
    """(module, function) of the ``rpmap`` console script, as pyproject.toml declares it."""
    import tomllib

    spec = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["rpmap"]
    module, _, function = spec.partition(":")
    return module, function


#: The ``rpmap`` console script as pip writes it for the entry point ``{module}:{function}``
#: (``import re, sys; from MODULE import FUNCTION; sys.exit(FUNCTION())``), saying "started"
#: between the import of the entry point and the call; ``python -c CONSOLE ARGS``.
CONSOLE = (
    "import re, sys; from {module} import {function}; print('started', flush=True); "
    "sys.argv[0] = 'rpmap'; sys.exit({function}())"
)

#: Sends this process SIGINT when the import of module ``sys.argv[1]`` begins (the interrupt
#: lands inside that import), then runs the rest of ``sys.argv`` as ``rpmap``, through the
#: console script's entry point or ``python -m rpmap``.
INTERRUPTED_IMPORT = """
import os, runpy, signal, sys
target, route = sys.argv[1], sys.argv[2]
class InterruptAtImport:
    def find_spec(self, name, path=None, target_module=None):
        if name == target:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, InterruptAtImport())
sys.argv = ['rpmap', *sys.argv[3:]]
if route == 'module':
    runpy.run_module('rpmap', run_name='__main__', alter_sys=True)
else:
    module, function = route.split(':')
    entry = getattr(__import__(module, fromlist=[function]), function)
    sys.exit(entry())
"""


def _assert_one_interrupted_line(proc: subprocess.CompletedProcess | subprocess.Popen, stderr):
    assert "Traceback" not in stderr, stderr
    assert proc.returncode == 130, (proc.returncode, stderr)
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted" in lines[0], stderr


@pytest.mark.parametrize("route", ["console script", "python -m rpmap"])
@pytest.mark.parametrize("module", ["rpmap.cli", "click", "numpy", "h5py"])
def test_an_interrupt_during_the_imports_is_one_line_and_130(route, module, tmp_path):
    """SIGINT while the CLI and the command's libraries are imported (the first few hundred
    milliseconds; here delivered exactly when the import of ``module`` begins): one line
    ``rpmap: interrupted``, exit status 130, no traceback — through the entry point of the
    console script (read from pyproject.toml) and through ``python -m rpmap``."""
    shutil.copy(PLANAR_3RR, tmp_path / "R.yaml")
    entry = ":".join(console_entry_point()) if route == "console script" else "module"
    args = ["areas", "R.yaml", *SMALL_GRID, "-j", "1", "-q", "-o", "m.h5"]
    proc = subprocess.run(
        [sys.executable, "-c", INTERRUPTED_IMPORT, module, entry, *args],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
        text=True, timeout=SUBPROCESS_SECONDS,
    )  # fmt: skip
    _assert_one_interrupted_line(proc, proc.stderr)
    assert files_in(tmp_path) == {"R.yaml"}


def test_the_entry_point_takes_sigint_before_it_imports_the_cli():
    """Importing the console script's entry point installs rpmap's SIGINT handling and imports
    neither click nor rpmap.cli (those come after, inside the handling)."""
    module, function = console_entry_point()
    probe = (
        f"import signal, sys; from {module} import {function}; "
        "print(signal.getsignal(signal.SIGINT) is not signal.default_int_handler, "
        "'click' in sys.modules, 'rpmap.cli' in sys.modules)"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.stdout.split() == ["True", "False", "False"], out.stdout + out.stderr


def test_sigint_at_any_moment_of_the_console_script_is_one_line(tmp_path):
    """The console script (its entry point from pyproject.toml, as pip runs it) interrupted
    0, 5, 20, 50, 100 and 300 ms after the entry point is imported (CLI imports, the command's
    imports, the map): one line, exit 130, no traceback — or the finished map (exit 0)."""
    shutil.copy(PLANAR_3RR, tmp_path / "R.yaml")
    module, function = console_entry_point()
    script = CONSOLE.format(module=module, function=function)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for delay in (0.0, 0.005, 0.02, 0.05, 0.1, 0.3):
        out = f"m{delay}.h5"
        args = ["areas", "R.yaml", *SMALL_GRID, "-j", "1", "-q", "-o", out]
        proc = subprocess.Popen(
            [sys.executable, "-c", script, *args], cwd=tmp_path, env=env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        assert proc.stdout.readline() == "started\n"
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        _, stderr = proc.communicate(timeout=SUBPROCESS_SECONDS)
        if proc.returncode == 0:  # finished before the signal came
            assert (tmp_path / out).exists() and "Traceback" not in stderr, (delay, stderr)
        else:
            _assert_one_interrupted_line(proc, stderr)


# ---------------------------------------------------------------------------------------------
# class 9: the resume identity holds --numpy


def test_a_numpy_run_is_not_resumed_with_the_compiled_kernels(tmp_path, monkeypatch):
    robot_file = tmp_path / "R.yaml"
    shutil.copy(PLANAR_3RR, robot_file)
    out = tmp_path / "m.h5"
    args = ["areas", robot_file, *SMALL_GRID, "-j", "1", "-q", "-o", out]

    def interrupted(self, *a, **k):
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(io_areas.MapWriter, "finalize", interrupted)  # every chunk done
        assert run([*args, "--numpy"], [robot_file]).exit_code == 130
    assert partial_path(out).exists()
    result = run([*args, "--resume"], [robot_file])
    assert_one_line_error(result, "different code (numpy kernels, now compiled; --numpy)")
    assert run([*args, "--resume", "--numpy"], [robot_file]).exit_code == 0
    assert read_map(out).attrs["kernels"] == "numpy"


@pytest.mark.parametrize("command", ["capacity", "stiffness"])
def test_an_interrupt_before_the_work_file_says_nothing_was_written(
    command, tmp_path, monkeypatch
):
    """Ctrl-C before capacity's or stiffness control's work file exists: exit 130 and "nothing
    written" (as rpmap areas says), not "OUT.partial kept"."""
    import rpmap.jobs.capacity
    import rpmap.jobs.stiffness

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    out = tmp_path / "r.h5"
    if command == "capacity":
        monkeypatch.setattr(rpmap.jobs.capacity, "map_capacity", interrupted)
        args = ["capacity", PLANAR_3RR, *SMALL_GRID, "--load", "1,1", "-q", "-o", out]
    else:
        monkeypatch.setattr(rpmap.jobs.stiffness, "study_stiffness_file", interrupted)
        config = ROOT / "configs" / "stiffness_fig5_1.yaml"
        args = ["stiffness", "control", PLANAR_3RR, "--config", config, "-q", "-o", out]
    result = run(args)
    assert result.exit_code == 130, result.output
    assert "nothing written" in result.output and "kept" not in result.output
    assert not out.exists() and not (tmp_path / "r.h5.partial").exists()
