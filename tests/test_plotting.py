"""Area figures (``rpmap plot areas|slices|volume|coverage``) checked against the map files.

Oracles: the good bits unpacked here straight from /result/good with h5py (not through the
reader), plain NumPy indexing of the grid for slices, and the rendered pixels themselves (the colour
at each cell centre says good / not good / unreachable).
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.colors import to_rgba
from matplotlib.image import imread

from rpmap.cli import main
from rpmap.errors import PoseError
from rpmap.grid import make_axis
from rpmap.io.areas import ChunkResult, MapHeader, create_map, read_map
from rpmap.plotting import save_figure
from rpmap.plotting.areas import (
    AREA_COLOURS,
    UNREACHABLE_COLOUR,
    plot_areas,
    plot_coverage,
    plot_slices,
    plot_volume,
    slice_indices,
)
from rpmap.plotting.map_slice import MAX_PANELS, nearest_index, parse_slice_options, select_slice

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
DPI = 60


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def raw_good(path: Path, shape: tuple[int, ...], S: int) -> np.ndarray:
    """Shape (S, *shape) bool: the good bits, unpacked independently of rpmap.io.areas."""
    with h5py.File(path, "r") as f:
        packed = f["result/good"][()]
    bits = np.unpackbits(packed, axis=1, bitorder="little")[:, :S]
    return np.moveaxis(bits.astype(bool), 1, 0).reshape(S, *shape)


def compute_map(tmp_path_factory, robot: str, grids: list[str], name: str) -> Path:
    out = tmp_path_factory.mktemp(name) / f"{name}.areas.h5"
    args = ["areas", ROBOTS / f"{robot}.yaml", "-o", out, "-q", "-j", "1"]
    for g in grids:
        args += ["--grid", g]
    result = invoke(args)
    assert result.exit_code == 0, result.output
    return out


@pytest.fixture(scope="module")
def planar_map(tmp_path_factory) -> Path:
    return compute_map(tmp_path_factory, "planar_4rr", ["x=-0.1:0.6:15", "y=-0.1:0.6:13"], "p4")


@pytest.fixture(scope="module")
def crosshead_map(tmp_path_factory) -> Path:
    return compute_map(
        tmp_path_factory, "crosshead", ["x=0.1:0.5:9", "y=0.1:0.5:8", "psi=-180:180:13"], "ch"
    )


@pytest.fixture(scope="module")
def octapod_map(tmp_path_factory) -> Path:
    grids = [
        "x=-0.1:0.1:4",
        "y=-0.1:0.1:3",
        "z=0.4:0.6:3",
        "roll=-10:10:3",
        "pitch=-10:10:2",
        "yaw=-10:10:2",
    ]
    return compute_map(tmp_path_factory, "octapod", grids, "octa")


def write_synthetic_map(
    path: Path,
    robot: str,
    axes,
    good: np.ndarray,
    reachable: np.ndarray,
    singular: np.ndarray,
    undecided: np.ndarray,
) -> Path:
    """A map file through the storage writer, from given per-pose bits ((P, S) bool)."""
    text = (ROBOTS / f"{robot}.yaml").read_text()
    P, S = good.shape
    n = int(np.log2(S))
    header = MapHeader(
        robot_name=f"synthetic {robot}",
        robot_path=str(ROBOTS / f"{robot}.yaml"),
        robot_yaml=text,
        engine="synthetic",
        solver="",
        tolerances={},
        T_min=np.full(n, 1e-6),
        T_max=np.full(n, np.inf),
        max_force_ratio=1e6,
        singular_threshold=1e-3,
        n=n,
        m=len(axes),
        chunk_size=P,
        axes=tuple(axes),
    )
    tested = reachable & ~singular
    with create_map(path, header) as writer:
        writer.write_chunk(
            ChunkResult(
                index=0,
                reachable=reachable,
                conditioning=np.where(reachable, 0.5, 0.0),
                singular=singular,
                good=np.packbits(good & tested[:, None], axis=-1, bitorder="little"),
                undecided=np.packbits(undecided & tested[:, None], axis=-1, bitorder="little"),
            )
        )
        writer.finalize()
    return path


@pytest.fixture(scope="module")
def synthetic_map(tmp_path_factory) -> Path:
    """Planar 4-drive map with random good bits, unreachable, singular and undecided poses."""
    rng = np.random.default_rng(0)
    axes = (
        make_axis("x", np.linspace(-0.1, 0.6, 11), False),
        make_axis("y", np.linspace(-0.1, 0.6, 9), False),
    )
    P, S = 11 * 9, 16
    reachable = rng.random(P) > 0.15
    singular = reachable & (rng.random(P) < 0.08)
    good = rng.random((P, S)) < 0.4
    good[:, 3] = False  # one sign vector never good
    undecided = (rng.random((P, S)) < 0.03) & ~good
    path = tmp_path_factory.mktemp("syn") / "syn.areas.h5"
    return write_synthetic_map(path, "planar_4rr", axes, good, reachable, singular, undecided)


# ---------------------------------------------------------------------------------------------
# slice selection


def test_nearest_index_and_off_grid():
    values = np.array([0.4, 0.45, 0.5, 0.55, 0.6])
    assert nearest_index(values, 0.52, "m", False, "z") == 2
    assert nearest_index(values, 0.62, "m", False, "z") == 4  # within half a step of the end
    with pytest.raises(PoseError, match="off the grid"):
        nearest_index(values, 0.9, "m", False, "--slice z=0.9")
    turn = np.arange(-180.0, 180.0, 10.0)  # a wrapping axis, 36 values
    assert turn[nearest_index(turn, 176.0, "deg", True, "psi")] == -180.0
    assert turn[nearest_index(turn, 540.0, "deg", True, "psi")] == -180.0
    assert turn[nearest_index(turn, -6.0, "deg", True, "psi")] == -10.0


def test_select_slice_defaults_and_titles():
    axes = (
        ("x", np.linspace(0, 1, 5), "m"),
        ("y", np.linspace(0, 1, 4), "m"),
        ("psi", np.arange(-180.0, 180.0, 10.0), "deg"),
    )
    wraps = (False, False, True)
    s = select_slice(axes, wraps, None, {"psi_deg": 44.0})
    assert s.free == (0, 1)
    assert s.fixed[0].value == 40.0 and "nearest grid value to 44°" in s.describe()
    s = select_slice(axes, wraps, ["y", "psi"], {})
    assert s.free == (1, 2) and s.fixed[0].name == "x" and s.fixed[0].value == 0.5
    assert "grid middle" in s.describe()
    s = select_slice(axes, wraps, None, {})
    assert s.fixed[0].value == 0.0  # the middle of a full turn -180…170° is 0°, not -5°
    with pytest.raises(PoseError, match="unknown coordinate 'q'"):
        select_slice(axes, wraps, None, {"q": 1.0})
    with pytest.raises(PoseError, match="plotted coordinate"):
        select_slice(axes, wraps, ["x", "psi"], {"psi": 0.0})
    with pytest.raises(PoseError, match="off the grid"):
        select_slice(axes, wraps, ["y", "psi"], {"x": 2.0})
    with pytest.raises(PoseError, match="NAME=VALUE"):
        parse_slice_options(["psi:45"])


@pytest.mark.parametrize("free", [(0, 1), (2, 0), (3, 1), (1, 3)])
def test_slice_take_matches_indexing(free, rng):
    shape = (4, 3, 5, 2)
    axes = tuple(
        (name, np.arange(num, dtype=float), "m") for name, num in zip("abcd", shape, strict=True)
    )
    array = rng.random(shape)
    names = [axes[k][0] for k in free]
    others = [k for k in range(4) if k not in free]
    values = {axes[k][0]: float(rng.integers(shape[k])) for k in others}
    s = select_slice(axes, (False,) * 4, names, values)
    index = [slice(None)] * 4
    for k in others:
        index[k] = int(values[axes[k][0]])
    expected = array[tuple(index)]
    if free[0] > free[1]:
        expected = expected.T
    np.testing.assert_array_equal(s.take(array), expected)


def test_slice_indices_spread():
    assert slice_indices(np.arange(36), True, 6) == [0, 6, 12, 18, 24, 30]
    assert slice_indices(np.arange(13), False, 3) == [0, 6, 12]
    assert slice_indices(np.arange(3), False, 6) == [0, 1, 2]


# ---------------------------------------------------------------------------------------------
# plot areas


def test_areas_of_computed_map_counts_and_image(planar_map, tmp_path):
    mf = read_map(planar_map)
    good = raw_good(planar_map, mf.shape, mf.n_signs)
    result = plot_areas(mf)
    with_good = [k for k in range(mf.n_signs) if good[k].any()]
    assert sorted(p.sign_index for p in result.panels) == sorted(with_good)
    assert [p.sign_index for p in result.panels] == [k for k in mf.rank if k in with_good]
    assert len(result.figure.axes) == len(result.panels)
    assert result.drives_shown
    for panel in result.panels:
        np.testing.assert_array_equal(panel.good, good[panel.sign_index])
        assert panel.n_good == mf.good_count[panel.sign_index] == good[panel.sign_index].sum()
        assert panel.sign in panel.title and f"{100 * mf.coverage[panel.sign_index]:.1f} %" in (
            panel.title
        )
    png = save_figure(result.figure, tmp_path / "areas.png", dpi=DPI)
    image = imread(png)
    width, height = result.figure.get_size_inches() * DPI
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    # bbox_inches="tight" trims or pads the margins only a little
    assert 0.8 * height < image.shape[0] < 1.2 * height
    assert 0.8 * width < image.shape[1] < 1.2 * width
    # the figure's pixels are not all one colour
    assert image[..., :3].std() > 0.05


def _cell_colours(buffer, ax, h_values, v_values) -> np.ndarray:
    """Shape (n_h, n_v, 3): the rendered RGB (``buffer`` of the drawn canvas) at cell centres."""
    H, V = np.meshgrid(h_values, v_values, indexing="ij")
    pixels = ax.transData.transform(np.column_stack([H.ravel(), V.ravel()]))
    cols = np.round(pixels[:, 0]).astype(int)
    rows = np.round(buffer.shape[0] - pixels[:, 1]).astype(int)
    return buffer[rows, cols].reshape(*H.shape, 3)


def test_rendered_cells_show_good_unreachable_and_blank(synthetic_map):
    mf = read_map(synthetic_map)
    good = raw_good(synthetic_map, mf.shape, mf.n_signs)
    result = plot_areas(mf, show_drives=False)
    assert 3 not in [p.sign_index for p in result.panels]  # never good: no panel
    area_rgb = np.array([to_rgba(c)[:3] for c in AREA_COLOURS])
    grey = np.array(to_rgba(UNREACHABLE_COLOUR)[:3])
    x, y = mf.axes[0][1], mf.axes[1][1]
    result.figure.canvas.draw()
    buffer = np.asarray(result.figure.canvas.buffer_rgba())[..., :3] / 255.0
    for ax, panel in zip(result.figure.axes, result.panels, strict=True):
        k = panel.sign_index
        rgb = _cell_colours(buffer, ax, x, y)
        marked = mf.singular | mf.undecided_at(k)  # a marker sits on the cell centre
        is_area = (np.abs(rgb[..., None, :] - area_rgb).max(axis=-1) < 0.02).any(axis=-1)
        is_grey = np.abs(rgb - grey).max(axis=-1) < 0.02
        is_white = rgb.min(axis=-1) > 0.98
        np.testing.assert_array_equal(is_area[~marked], good[k][~marked])
        np.testing.assert_array_equal(is_grey[~marked], ~mf.reachable[~marked])
        blank = mf.reachable & ~good[k]
        np.testing.assert_array_equal(is_white[~marked], blank[~marked])
        assert int(is_area[~marked].sum()) + int(good[k][marked].sum()) == mf.good_count[k]
    labels = [h.get_label() for h in result.figure.legends[0].legend_handles]
    assert {"not good", "unreachable", "singular", "undecided"} <= set(labels)


def test_areas_chosen_signs_and_top(synthetic_map):
    mf = read_map(synthetic_map)
    result = plot_areas(mf, signs=["+-+-", "[+1 +1 -1 -1]", "++--"])
    assert [p.sign_index for p in result.panels] == [5, 3]
    assert result.panels[1].title.endswith("never good") and result.panels[1].n_good == 0
    result = plot_areas(mf, top=3)
    assert [p.sign_index for p in result.panels] == list(mf.rank[:3])
    with pytest.raises(PoseError, match="either --sign or --top"):
        plot_areas(mf, signs=["+-+-"], top=2)


def test_octapod_two_free_coordinates(octapod_map, tmp_path):
    mf = read_map(octapod_map)
    good = raw_good(octapod_map, mf.shape, mf.n_signs)
    fixed = {"y": 0.0, "roll": 10.0, "yaw_deg": -10.0}
    result = plot_areas(mf, axes=["x", "z"], fixed=fixed, limit=256)
    # fixed: y -> index 1 (0.0), roll -> index 2, pitch (default: nearest the middle, 0°, of
    # -10, 10 -> index 0), yaw -> index 0
    assert "pitch = -10° (grid middle)" in result.title
    assert "roll = 10°" in result.title and "y = 0 m" in result.title
    assert result.drives_shown  # x and z are positions: bases projected on the x-z plane
    expected = good[:, :, 1, :, 2, 0, 0]  # (S, x, z)
    assert sorted(p.sign_index for p in result.panels) == [
        k for k in range(mf.n_signs) if expected[k].any()
    ]
    for panel in result.panels:
        np.testing.assert_array_equal(panel.good, expected[panel.sign_index])
    # two angles: no drive bases, no equal aspect needed
    result = plot_areas(mf, axes=["roll", "pitch"], top=2)
    assert not result.drives_shown and len(result.figure.axes) == 2
    assert result.figure.axes[0].get_xlabel() == "roll [deg]"


# ---------------------------------------------------------------------------------------------
# slices, volume, coverage


def test_slices_over_psi(crosshead_map):
    mf = read_map(crosshead_map)
    k = 5  # '+-+-'
    good = raw_good(crosshead_map, mf.shape, mf.n_signs)[k]
    psi = mf.axes[2][1]
    result = plot_slices(mf, sign="+-+-", over="psi", count=4)
    assert len(result.figure.axes) == len(result.panels) == 4
    for panel, index in zip(result.panels, slice_indices(psi, True, 4), strict=True):
        np.testing.assert_array_equal(panel.good, good[:, :, index])
        assert f"psi = {psi[index]:.4g}°" in panel.title
    result = plot_slices(mf, sign="+-+-", over="psi_deg", at=[55.0, 65.0])
    assert len(result.panels) == 1  # both nearest 60° on a 30° grid
    assert "nearest grid value to 55°" in result.panels[0].title
    with pytest.raises(PoseError, match="robot has 4 drives"):
        plot_slices(mf, sign="+-+", over="psi")


def test_volume_voxels(crosshead_map, tmp_path):
    mf = read_map(crosshead_map)
    good = raw_good(crosshead_map, mf.shape, mf.n_signs)
    result = plot_volume(mf, signs=["+-+-", "++++"], max_per_axis=5)
    assert result.stride == (2, 2, 3)  # 9, 8, 12 values -> at most 5 each
    assert len(result.figure.axes) == 2
    for panel in result.panels:
        expected = good[panel.sign_index][::2, ::2, ::3]
        np.testing.assert_array_equal(panel.filled, expected)
        assert panel.n_good == good[panel.sign_index].sum()
    assert result.figure.axes[0].get_zlabel() == "psi [deg]"
    png = save_figure(result.figure, tmp_path / "volume.png", dpi=DPI)
    assert imread(png).shape[0] > 100


def test_coverage_bars(planar_map, octapod_map):
    mf = read_map(planar_map)
    result = plot_coverage(mf)
    np.testing.assert_array_equal(result.sign_indices, mf.rank)
    ax_cov, ax_areas = result.figure.axes
    drawn = np.array([bar.get_width() for bar in ax_cov.patches])
    np.testing.assert_allclose(drawn, 100 * mf.coverage[mf.rank])
    drawn_areas = np.array([bar.get_width() for bar in ax_areas.patches])
    np.testing.assert_array_equal(drawn_areas, mf.n_areas[mf.rank])
    labels = [t.get_text() for t in ax_cov.get_yticklabels()]
    assert labels == [mf.sign_strings[k] for k in mf.rank]
    # 256 sign vectors: by default only those with a good pose
    mf8 = read_map(octapod_map)
    result = plot_coverage(mf8)
    assert set(result.sign_indices) == set(np.flatnonzero(mf8.good_count > 0))
    assert len(plot_coverage(mf8, top=200).sign_indices) == 200


# ---------------------------------------------------------------------------------------------
# the commands


def test_cli_writes_all_four_figures(crosshead_map, tmp_path):
    runs = {
        "areas.png": ["areas", crosshead_map, "--slice", "psi=45"],
        "slices.png": [
            "slices",
            crosshead_map,
            "--sign",
            "+-+-",
            "--over",
            "psi",
            "--at",
            "-90",
            "--at",
            "0",
        ],
        "volume.png": ["volume", crosshead_map, "--top", "1", "--max-voxels", "6"],
        "coverage.svg": ["coverage", crosshead_map],
    }
    for name, args in runs.items():
        out = tmp_path / name
        result = invoke(["plot", *args, "-o", out, "--dpi", DPI])
        assert result.exit_code == 0, result.output
        assert out.stat().st_size > 1000 and f"wrote {out}" in result.output
        if name.endswith(".png"):
            assert imread(out).ndim == 3


@pytest.mark.parametrize(
    "args, message",
    [
        (["areas", "{map}", "--sign", "+-+"], "has 3 entries"),
        (["areas", "{map}", "--sign", "+-x-"], "sign vector"),
        (["areas", "{map}", "--axes", "x,psi", "--slice", "y=0.9"], "off the grid"),
        (["areas", "{map}", "--slice", "psi=45", "--slice", "x=0.3"], "must stay free"),
        (["areas", "{map}", "--slice", "phi=1"], "unknown coordinate"),
        (["areas", "{map}", "--axes", "x"], "give 2 coordinate names"),
        (["slices", "{map}", "--sign", "+-+-", "--over", "psi", "--slice", "psi=3"], "--over"),
        (["areas", "{map}", "-o", "{tmp}/figure.jpg"], "must end in"),
        (["volume", "{map}", "--axes", "x,y", "--sign", "+-+-"], "give 3 coordinate names"),
    ],
)
def test_cli_errors_are_one_line(crosshead_map, tmp_path, args, message):
    args = [a.format(map=crosshead_map, tmp=tmp_path) for a in args]
    result = CliRunner().invoke(main, ["plot", *args])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rpmap: error:") and message in lines[0]


def test_cli_too_many_panels_suggests_top(tmp_path):
    axes = (
        make_axis("x", np.array([0.0, 0.1]), False),
        make_axis("y", np.array([0.0]), False),
        make_axis("z", np.array([0.5]), False),
        make_axis("roll", np.zeros(1), True),
        make_axis("pitch", np.zeros(1), True),
        make_axis("yaw", np.zeros(1), True),
    )
    P, S = 2, 256
    path = write_synthetic_map(
        tmp_path / "many.areas.h5",
        "octapod",
        axes,
        np.ones((P, S), dtype=bool),
        np.ones(P, dtype=bool),
        np.zeros(P, dtype=bool),
        np.zeros((P, S), dtype=bool),
    )
    result = CliRunner().invoke(main, ["plot", "areas", str(path), "-o", str(tmp_path / "a.png")])
    assert result.exit_code == 2
    assert f"more than {MAX_PANELS} panels" in result.output and "--top" in result.output
    result = invoke(["plot", "areas", path, "--top", 3, "-o", tmp_path / "a.png", "--dpi", DPI])
    assert result.exit_code == 0, result.output


def test_cli_refuses_incomplete_map(tmp_path):
    path = tmp_path / "x.areas.h5"
    Path(str(path) + ".partial").write_bytes(b"")
    result = CliRunner().invoke(main, ["plot", "coverage", str(path)])
    assert result.exit_code == 2 and "--resume" in result.output
