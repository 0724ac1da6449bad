"""Map files: round trip, refusal of unusable files, resume and -j independence.

The robot, kinematics and engine here are small fakes (a 3-cable point robot whose exact answer is
known: for r = n - m = 1 a sign vector is good iff it is ±sign(N), N spanning null(J⁺ᵀ)), so these
tests exercise storage and batching alone.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rpmap.errors import ResultFileError
from rpmap.feasibility import pack_result
from rpmap.grid import make_axis
from rpmap.io.areas import VOLATILE_ATTRS, partial_path, read_map
from rpmap.io.workfile import work_progress
from rpmap.jobs.areas import evaluate_chunk, map_areas
from rpmap.signs import sign_index
from tests.conftest import resolve_references

ANCHORS = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.9]])
CABLE = 1.0  # m, longest cable


@dataclass(frozen=True)
class FakeRobot:
    name: str = "three-cables"
    source: str = "tests/three_cables.yaml"
    text: str = "name: three-cables\n"
    n: int = 3
    m: int = 2


@dataclass(frozen=True)
class FakeKinematics:
    reachable: np.ndarray
    jacobian: np.ndarray
    conditioning: np.ndarray


def fake_kinematics(robot, poses):
    d = poses[:, None, :] - ANCHORS[None]  # (P, n, m)
    length = np.linalg.norm(d, axis=-1)
    reachable = np.all(length < CABLE, axis=1) & np.all(length > 1e-9, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        J = d / length[..., None]
    J[~reachable] = np.nan
    cond = np.zeros(len(poses))
    if reachable.any():
        s = np.linalg.svd(J[reachable], compute_uv=False)
        cond[reachable] = s[:, -1] / s[:, 0]
    return FakeKinematics(reachable, J, cond)


def periodic_kinematics(robot, poses):
    """The fake robot with y = 0.4 + 0.55 sin(angle): periodic in the second coordinate."""
    mapped = poses.copy()
    mapped[:, 1] = 0.4 + 0.55 * np.sin(poses[:, 1])
    return fake_kinematics(robot, mapped)


class FailingKinematics:
    """Kinematics that 'crash' (interrupt the run) at poses with x >= x_fail."""

    def __init__(self, x_fail: float) -> None:
        self.x_fail = x_fail

    def __call__(self, robot, poses):
        if np.any(poses[:, 0] >= self.x_fail):
            raise KeyboardInterrupt("simulated interruption")
        return fake_kinematics(robot, poses)


@dataclass(frozen=True)
class Bounds:
    T_min: np.ndarray
    T_max: np.ndarray


@dataclass(frozen=True)
class Result:
    good: np.ndarray
    undecided: np.ndarray


@dataclass(frozen=True)
class FakeEngine:
    """r = 1 exact answer; 'undecided' where some |N_i| < UNDECIDED_BELOW."""

    name: str = "fake"
    solver: str = "none"
    max_force_ratio: float = 1e6
    undecided_below: float = 0.02

    def settings(self):
        return {"undecided_below": self.undecided_below}

    def runs_in_threads(self, n, m):
        return False

    def seconds_per_pose(self, n, m, compiled=True):
        return 1e-6

    def solves_per_pose(self, n):
        return 0

    def test_bits(self, jacobians, bounds, compiled=True, admissible=None):
        return pack_result(self.test(jacobians, bounds))

    def test(self, jacobians, bounds, admissible=None):
        P, n, m = jacobians.shape
        S = 2**n
        _, _, vt = np.linalg.svd(np.transpose(jacobians, (0, 2, 1)))
        N = vt[:, -1, :]  # (P, n) spans null(J⁺ᵀ)
        k = sign_index(N)
        good = np.zeros((P, S), dtype=bool)
        good[np.arange(P), k] = True
        good[np.arange(P), S - 1 - k] = True
        undecided = np.zeros((P, S), dtype=bool)
        undecided[np.abs(N).min(axis=1) < self.undecided_below] = True
        return Result(good & ~undecided, undecided)


AXES = (
    make_axis("x", np.linspace(-0.1, 1.1, 25), False),
    make_axis("y", np.linspace(-0.1, 1.0, 23), False),
)
BOUNDS = Bounds(np.full(3, 1e-6), np.full(3, np.inf))


def run(out, **kw):
    args = dict(
        robot=FakeRobot(),
        axes=AXES,
        engine=FakeEngine(),
        bounds=BOUNDS,
        chunk_size=37,
        n_jobs=1,
        singular_threshold=1e-3,
        out_path=out,
        evaluate=fake_kinematics,
        command="rpmap areas test",
    )
    args.update(kw)
    return map_areas(**args)


def h5_contents(path):
    """Every dataset (values, dtype, shape) and attribute of a file, minus the volatile ones."""
    out = {}
    with h5py.File(path, "r") as f:
        for k, v in f.attrs.items():
            if k not in VOLATILE_ATTRS:
                out[("attr", "/", k)] = np.asarray(v).tolist() if not isinstance(v, str) else v

        def visit(name, obj):
            for k, v in obj.attrs.items():
                v = resolve_references(f, v)
                out[("attr", name, k)] = np.asarray(v).tolist() if not isinstance(v, str) else v
            if isinstance(obj, h5py.Dataset):
                data = obj[()]
                out[("data", name)] = (str(obj.dtype), obj.shape, np.asarray(data).tobytes())

        f.visititems(visit)
    return out


def assert_same_file(a, b):
    ca, cb = h5_contents(a), h5_contents(b)
    assert ca.keys() == cb.keys()
    for key in ca:
        assert ca[key] == cb[key], key


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.areas.h5"
    run(out)
    return out


def test_round_trip(reference):
    mf = read_map(reference)
    assert mf.shape == (25, 23) and mf.n == 3 and mf.m == 2
    assert [a[0] for a in mf.axes] == ["x", "y"] and mf.axes[0][2] == "m"
    np.testing.assert_allclose(mf.axes[1][1], AXES[1].values)
    assert mf.attrs["complete"] and mf.attrs["format"] == "rpmap-areas"
    assert mf.attrs["engine"] == "fake" and mf.robot_yaml == FakeRobot.text
    assert mf.sign_strings[5] == "-+-"
    # per-pose oracle: recompute everything directly, pose by pose
    mesh = np.meshgrid(AXES[0].values, AXES[1].values, indexing="ij")
    poses = np.stack([g.reshape(-1) for g in mesh], axis=1)
    kin = fake_kinematics(None, poses)
    np.testing.assert_array_equal(mf.reachable.reshape(-1), kin.reachable)
    singular = kin.reachable & (kin.conditioning < 1e-3)
    np.testing.assert_array_equal(mf.singular.reshape(-1), singular)
    tested = kin.reachable & ~singular
    assert (mf.n_reachable, mf.n_singular, mf.n_tested) == (
        kin.reachable.sum(), singular.sum(), tested.sum()
    )
    res = FakeEngine().test(kin.jacobian[tested], BOUNDS)
    for k in range(8):
        expected = np.zeros(len(poses), bool)
        expected[tested] = res.good[:, k]
        np.testing.assert_array_equal(mf.good(k).reshape(-1), expected)
        undecided = np.zeros(len(poses), bool)
        undecided[tested] = res.undecided[:, k]
        np.testing.assert_array_equal(mf.undecided_at(k).reshape(-1), undecided)
        assert mf.coverage[k] == pytest.approx(expected.sum() / tested.sum())
        assert mf.undecided[k] == undecided.sum()
        labels = mf.labels(k)
        np.testing.assert_array_equal(labels > 0, mf.good(k))
        assert mf.n_areas[k] == labels.max()
    assert (mf.good(0) | mf.good(7)).any()
    np.testing.assert_array_equal(mf.good(2), mf.good(5))  # s and -s
    assert list(mf.rank) == sorted(range(8), key=lambda k: (-mf.coverage[k], k))
    table = mf.area_table()
    assert table["size"].sum() == sum(mf.good(k).sum() for k in range(8))


def test_maps_without_stored_pose_counts_are_counted(reference, tmp_path):
    """Maps written before n_reachable / n_singular were stored: counted from the pose arrays."""
    old = tmp_path / "old.areas.h5"
    shutil.copy(reference, old)
    with h5py.File(old, "a") as f:
        del f["summary"].attrs["n_reachable"]
        del f["summary"].attrs["n_singular"]
    a, b = read_map(reference), read_map(old)
    assert (b.n_reachable, b.n_singular) == (a.n_reachable, a.n_singular)
    assert b.n_reachable == a.reachable.sum() and b.n_singular == a.singular.sum()


def test_incomplete_file_refused_and_resume_matches(reference, tmp_path):
    out = tmp_path / "cut.areas.h5"
    with pytest.raises(KeyboardInterrupt):
        run(out, evaluate=FailingKinematics(x_fail=0.6))
    assert not out.exists() and partial_path(out).exists()
    with pytest.raises(ResultFileError, match="not completed"):
        read_map(out)
    with pytest.raises(ResultFileError, match="not completed"):
        read_map(partial_path(out))
    with pytest.raises(ResultFileError, match="different engine"):
        run(out, resume=True, engine=FakeEngine(name="other"))
    with pytest.raises(ResultFileError, match="different grid"):
        run(out, resume=True, axes=(AXES[0], make_axis("y", np.linspace(-0.1, 1.0, 24), False)))
    with pytest.raises(ResultFileError, match="different chunk_size"):
        run(out, resume=True, chunk_size=40)
    done = work_progress(partial_path(out))
    assert 0 < done.sum() < done.size
    run(out, resume=True, chunk_size=None)
    assert out.exists() and not partial_path(out).exists()
    assert_same_file(out, reference)


def test_resume_without_work_file_refused(tmp_path):
    with pytest.raises(ResultFileError, match="nothing to resume"):
        run(tmp_path / "none.areas.h5", resume=True)


def test_two_jobs_identical(reference, tmp_path):
    out = tmp_path / "j2.areas.h5"
    run(out, n_jobs=2)
    assert_same_file(out, reference)


def test_chunk_size_does_not_change_results(reference, tmp_path):
    out = tmp_path / "c.areas.h5"
    mf = run(out, chunk_size=1000)
    ref = read_map(reference)
    np.testing.assert_array_equal(mf.good_bits, ref.good_bits)
    np.testing.assert_array_equal(mf.coverage, ref.coverage)


def test_truncated_file_refused(reference, tmp_path):
    out = tmp_path / "trunc.areas.h5"
    data = reference.read_bytes()
    out.write_bytes(data[: len(data) // 2])
    with pytest.raises(ResultFileError):
        read_map(out)


def test_foreign_and_missing_files_refused(tmp_path):
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(ResultFileError, match="not an rpmap areas map"):
        read_map(foreign)
    text = tmp_path / "text.h5"
    text.write_text("hello")
    with pytest.raises(ResultFileError):
        read_map(text)
    with pytest.raises(ResultFileError, match="no such file"):
        read_map(tmp_path / "missing.h5")


def test_damaged_layout_refused(reference, tmp_path):
    out = tmp_path / "damaged.areas.h5"
    shutil.copy(reference, out)
    with h5py.File(out, "r+") as f:
        del f["result/undecided"]
    with pytest.raises(ResultFileError, match="damaged"):
        read_map(out)
    shutil.copy(reference, out)
    with h5py.File(out, "r+") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(ResultFileError, match="format_version"):
        read_map(out)


def test_masked_poses_never_tested():
    chunk = evaluate_chunk(FakeRobot(), AXES, 600, 0, FakeEngine(), BOUNDS, 0.7, fake_kinematics)
    masked = ~chunk.reachable | chunk.singular
    assert masked.any() and chunk.singular.any()
    assert not chunk.good[masked].any() and not chunk.undecided[masked].any()


def test_wrapping_axis_stored_and_used_for_areas(tmp_path):
    # the fake kinematics reads y as a number; declaring it a full-turn angle (-180..180 deg,
    # duplicate end point dropped) must store wraps=True and label areas across the seam
    x = make_axis("x", np.linspace(0.0, 1.0, 15), False)
    turn = make_axis("y", np.radians(np.linspace(-180, 180, 37)), True)
    assert turn.wraps and turn.values.size == 36
    mf = run(tmp_path / "wrap.areas.h5", axes=(x, turn), evaluate=periodic_kinematics)
    assert mf.wraps == (False, True) and mf.axes[1][2] == "deg"
    np.testing.assert_allclose(mf.axes[1][1], np.arange(-180, 180, 10), atol=1e-9)
    from rpmap.areas import label_areas

    merged = 0
    for k in range(8):
        labels, count = label_areas(mf.good(k), (False, True))
        np.testing.assert_array_equal(mf.labels(k), labels)
        assert mf.n_areas[k] == count
        merged += label_areas(mf.good(k), (False, False))[1] - count
    assert merged > 0  # some area does cross the seam


# --------------------------------------------------------------------- finalize in slabs


@pytest.mark.parametrize(
    ("slab_poses", "bits_chunk_rows"),
    [(23, 65536), (3 * 23, 50), (7 * 23, 64), (24 * 23, 1000)],  # 1, 3 (+ partial), 7, 24 rows
)
def test_finalize_in_slabs_gives_the_same_file(
    reference, tmp_path, monkeypatch, slab_poses, bits_chunk_rows
):
    # slabs of whole x-rows (23 poses each), bit-table chunks straddling slab boundaries
    import rpmap.io.areas

    monkeypatch.setattr(rpmap.io.areas, "SLAB_POSES", slab_poses)
    monkeypatch.setattr(rpmap.io.areas, "BITS_CHUNK_ROWS", bits_chunk_rows)
    out = tmp_path / "slabs.areas.h5"
    run(out)
    assert_same_file(out, reference)


def test_finalize_reads_the_work_file_in_bounded_slabs(tmp_path, monkeypatch):
    import rpmap.io.areas

    monkeypatch.setattr(rpmap.io.areas, "SLAB_POSES", 2 * 23)
    from rpmap.io.workfile import WorkFile

    reads = []
    read = WorkFile.read

    def recording(self, name, start, stop):
        reads.append(stop - start)
        return read(self, name, start, stop)

    monkeypatch.setattr(WorkFile, "read", recording)
    run(tmp_path / "bounded.areas.h5")
    assert reads and max(reads) <= 2 * 23


def rebuild_work_file(final_path, out_path):
    """A work file OUT.partial holding the per-pose results of a finished map (all chunks done)."""
    from rpmap.io.areas import ChunkResult, _header_from_attrs, create_map

    with h5py.File(final_path, "r") as f:
        header = _header_from_attrs(f, str(final_path))
        flat = {
            k: f[f"poses/{k}"][()].reshape(-1) for k in ("reachable", "singular", "conditioning")
        }
        good, undecided = f["result/good"][()], f["result/undecided"][()]
    writer = create_map(out_path, header)
    c = header.chunk_size
    writer.write_chunks(
        [
            ChunkResult(
                index=i,
                reachable=flat["reachable"][i * c : (i + 1) * c],
                conditioning=flat["conditioning"][i * c : (i + 1) * c],
                singular=flat["singular"][i * c : (i + 1) * c],
                good=good[i * c : (i + 1) * c],
                undecided=undecided[i * c : (i + 1) * c],
            )
            for i in range(header.n_chunks)
        ]
    )
    return writer


@pytest.mark.parametrize("n_threads", [1, 2, 5])
def test_finalize_threads_do_not_change_the_file(reference, tmp_path, monkeypatch, n_threads):
    import rpmap.io.areas

    monkeypatch.setattr(rpmap.io.areas, "SLAB_POSES", 4 * 23)
    out = tmp_path / "threads.areas.h5"
    rebuild_work_file(reference, out).finalize(n_threads=n_threads)
    assert not partial_path(out).exists()
    assert_same_file(out, reference)


@pytest.mark.parametrize("slab_poses", [15, 2 * 15, 5 * 15, 10**6])
def test_first_axis_wrapping_in_slabs_equals_whole_grid_labels(tmp_path, monkeypatch, slab_poses):
    # the wrapping axis first: areas join across slab boundaries and across the seam of axis 0
    import rpmap.io.areas
    from rpmap.areas import area_sizes, label_areas

    monkeypatch.setattr(rpmap.io.areas, "SLAB_POSES", slab_poses)
    turn = make_axis("y", np.radians(np.linspace(-180, 180, 37)), True)
    x = make_axis("x", np.linspace(0.0, 1.0, 15), False)

    def swapped(robot, poses):
        return periodic_kinematics(robot, poses[:, ::-1])

    mf = run(tmp_path / "wrap-first.areas.h5", axes=(turn, x), evaluate=swapped, n_jobs=2)
    assert mf.wraps == (True, False)
    merged = 0
    table = mf.area_table()
    for k in range(8):
        labels, count = label_areas(mf.good(k), (True, False))
        np.testing.assert_array_equal(mf.labels(k), labels)
        assert mf.n_areas[k] == count
        np.testing.assert_array_equal(
            table["size"][table["sign_index"] == k], area_sizes(labels, count)
        )
        merged += label_areas(mf.good(k), (False, False))[1] - count
    assert merged > 0  # some area does cross the seam of the first axis


@settings(max_examples=80, deadline=None)
@given(st.integers(1, 9), st.integers(0, 300), st.integers(0, 2**31 - 1), st.booleans())
def test_bit_counts_and_mirror_differences(n, P, seed, symmetric):
    # oracle: the unpacked bit table (P, S), counted and compared column by column
    from rpmap.io.areas import _bit_counts, _mirror_differences

    S = 2**n
    rng = np.random.default_rng(seed)
    bits = rng.random((P, S)) < rng.random()
    if symmetric:  # s and -s equal except in a few columns
        bits[:, S // 2 :] = bits[:, : S // 2][:, ::-1]
        if P:
            bits[rng.integers(0, P, 2), rng.integers(0, S, 2)] ^= True
    packed = np.packbits(bits, axis=1, bitorder="little")
    np.testing.assert_array_equal(_bit_counts(packed, S), bits.sum(axis=0))
    expected = (bits != bits[:, ::-1]).any(axis=0)
    np.testing.assert_array_equal(_mirror_differences(packed, S), expected)
