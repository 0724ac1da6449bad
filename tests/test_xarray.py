"""Result files in the netCDF-4 / CF model: xarray opens every kind with named dimensions.

Files of every kind come from small real runs through the CLI (with the optional groups: an
areas map with /capacity, a trajectory with perturbations, mixed units and one on an areas map,
a stiffness study with directions). Each is opened with ``xarray.open_datatree(path,
engine="h5netcdf")`` without ``phony_dims`` and checked against the raw h5py datasets: the
dimension names, the coordinate values (grid axes, sign strings, drive numbers, coordinate
names, time) and the ``units``. ``.to_xarray()`` of each reader is checked against the raw
arrays, the packed bits unpacked independently (plain bit arithmetic, not np.unpackbits).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.errors import ResultFileError, RpmapError
from rpmap.io.areas import read_map
from rpmap.io.base import CONVENTIONS, udunits
from rpmap.io.capacity import read_capacity
from rpmap.io.simulation import read_simulation_file
from rpmap.io.stiffness import read_stiffness_file
from rpmap.io.trajectory import read_trajectory_file

ROOT = Path(__file__).resolve().parent.parent
ROBOTS = ROOT / "robots"
CONFIGS = ROOT / "configs"
PLANAR_3RR = ROBOTS / "planar_3rr.yaml"
GRID_3RR = ["--grid", "x=-0.2:0.2:9", "--grid", "y=-0.2:0.25:7"]
RUNS = {
    "areas": ["areas", PLANAR_3RR, *GRID_3RR, "-q", "-j", "1", "--capacity"],
    "capacity": ["capacity", PLANAR_3RR, *GRID_3RR],
    "stiffness": [
        "stiffness",
        "control",
        ROBOTS / "planar_4rr.yaml",
        "--task",
        "max-k11",
        "--load",
        "4,4",
        "--grid",
        "x=0.0:0.5:6",
        "--grid",
        "y=0.0:0.5:5",
        "--directions",
        "5",
    ],
    "trajectory": ["trajectory", PLANAR_3RR, CONFIGS / "circle_3rr.yaml", "--t-min", "0.02", "-q"],
    "trajectory_mixed": [
        "trajectory",
        ROBOTS / "crosshead.yaml",
        CONFIGS / "crosshead_cycle.yaml",
        "--t-min",
        "0.02",
        "--samples",
        "2",
        "-q",
    ],
    "simulation": [
        "simulate",
        ROBOTS / "crosshead.yaml",
        CONFIGS / "crosshead_cycle.yaml",
        "--distribution",
        "min-norm",
        "--start",
        "0.9",
        "--duration",
        "0.005",
    ],
    "design": ["design", ROOT / "designs" / "planar_4rr.yaml", "--maxiter", "1", "--popsize", "2"],
}
KIND = {"trajectory_mixed": "trajectory", "trajectory_on_map": "trajectory"}
STORED_MAPS = sorted((ROOT / "tests" / "maps").glob("*.areas.h5"))
#: The stored maps written before the netCDF-4 / CF model (no ``Conventions``): an older rpmap's
#: files, which must still read and convert. The maps stored since (the robots of cables and of
#: spatial rotary drives) were written with it.
PRE_CF_MAPS = {
    "crosshead", "octapod", "planar_3rr", "planar_3rr.lp", "planar_3rr.qp", "planar_3rr_of_4rr",
    "planar_4rr", "sliding_delta", "sliding_star",
}  # fmt: skip


def invoke(args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("cf")
    out = {}
    for name, args in RUNS.items():
        out[name] = d / f"{name}.h5"
        result = invoke([*args, "-o", out[name]])
        assert result.exit_code == 0, result.output
    out["trajectory_on_map"] = d / "trajectory_on_map.h5"
    result = invoke([*RUNS["trajectory"], "--areas", out["areas"], "-o", out["trajectory_on_map"]])
    assert result.exit_code == 0, result.output
    return out


def open_tree(path: Path) -> xr.DataTree:
    # decode_timedelta=False: /t in s is a time coordinate, not a timedelta, in every xarray
    return xr.open_datatree(path, engine="h5netcdf", decode_timedelta=False)


def unpack_bits(packed: np.ndarray, n_signs: int) -> np.ndarray:
    """(P, B) uint8 → (P, S) bool: bit k % 8 of byte k // 8 (bit order little), by arithmetic."""
    k = np.arange(n_signs)
    return (packed[:, k // 8].astype(np.int64) >> (k % 8)) & 1 == 1


def raw_datasets(path: Path) -> dict[str, h5py.Dataset]:
    """Every dataset of a file that is a netCDF variable (not a dimension without a variable)."""
    out = {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                dims = tuple(d[0].name.rsplit("/", 1)[-1] if len(d) else None for d in obj.dims)
                label = obj.attrs.get("NAME", b"")
                label = label.decode() if isinstance(label, bytes) else str(label)
                if obj.is_scale and label.startswith("This is a netCDF dimension"):
                    return
                out[name] = {
                    "dims": (name.rsplit("/", 1)[-1],) if obj.is_scale else dims,
                    "unit": str(obj.attrs["unit"]),
                    "units": obj.attrs.get("units"),
                    "long_name": obj.attrs.get("long_name"),
                    "values": obj[()],
                }

        f.visititems(visit)
    return out


def variable(tree: xr.DataTree, path: str) -> xr.DataArray:
    """The variable at ``path``: the group's own (/no_contact/drive, not the inherited /drive),
    else the inherited coordinate it duplicates (xarray drops /grid/x, equal to /x)."""
    group, _, name = path.rpartition("/")
    node = tree[group] if group else tree
    own = node.to_dataset(inherit=False)
    return own[name] if name in own.variables else node[name]


@pytest.mark.parametrize("name", [*RUNS, "trajectory_on_map"])
def test_xarray_opens_every_kind_with_named_dimensions(files, name):
    path = files[name]
    tree = open_tree(path)
    assert tree.attrs["Conventions"] == CONVENTIONS == "CF-1.10"
    raw = raw_datasets(path)
    assert raw
    for ds_path, info in raw.items():
        assert None not in info["dims"], (ds_path, info["dims"])
        v = variable(tree, ds_path)
        assert v.dims == info["dims"], (ds_path, v.dims, info["dims"])
        assert not any(d.startswith("phony_dim") for d in v.dims)
        values = np.asarray(v.values)
        expected = info["values"]
        if expected.dtype.kind == "S":
            expected = np.array([x.decode() for x in expected.reshape(-1)]).reshape(expected.shape)
            values = values.astype(str)
        elif expected.dtype.kind == "O":
            expected = np.array([x.decode() if isinstance(x, bytes) else x for x in expected])
        assert values.shape == expected.shape, ds_path
        if expected.dtype.kind == "f":
            np.testing.assert_array_equal(values, expected, err_msg=ds_path)
        else:
            assert np.array_equal(values.astype(expected.dtype), expected), ds_path
        assert isinstance(info["long_name"], str) and info["long_name"] != ds_path, ds_path
        assert v.attrs["long_name"] == info["long_name"], ds_path


@pytest.mark.parametrize("name", [*RUNS, "trajectory_on_map"])
def test_units_are_udunits_of_the_rpmap_unit_on_every_dataset(files, name):
    raw = raw_datasets(files[name])
    tree = open_tree(files[name])
    for ds_path, info in raw.items():
        expected = udunits(info["unit"])
        shape = np.shape(info["values"])
        if isinstance(expected, np.ndarray) and shape[len(shape) - expected.ndim :] != (
            expected.shape
        ):
            expected = None  # per-column units of a quantity without columns
        units = variable(tree, ds_path).attrs.get("units")
        if expected is None:  # a quantity without a unit (a norm mixing N and N m)
            assert units is None, ds_path
            assert info["unit"].startswith(("SI, mixed", "weighted")) or "," in info["unit"]
            continue
        assert units is not None, ds_path
        assert np.array_equal(np.asarray(units, dtype=str), np.asarray(expected, dtype=str)), (
            ds_path
        )
        for u in np.asarray(units, dtype=str).reshape(-1):
            assert "deg" not in u.replace("degree", "") and "," not in u and "poses" not in u


def test_coordinate_values_are_the_grid_signs_and_drives(files):
    mf = read_map(files["areas"])
    tree = open_tree(files["areas"])
    for axis, values, unit in mf.axes:
        np.testing.assert_array_equal(tree[axis].values, values)
        assert tree[axis].attrs["units"] == {"m": "m", "deg": "degree"}[unit]
    assert list(tree["sign"].values) == list(mf.sign_strings)
    assert tree["drive"].values.tolist() == list(range(1, mf.n + 1))
    poses = tree["poses"].to_dataset()
    assert poses["reachable"].dims == ("x", "y")
    np.testing.assert_array_equal(poses["reachable"].x.values, mf.axes[0][1])  # inherited
    assert tree["result"]["good"].dims == ("pose", "sign_byte")
    assert tree["result"].sizes["pose"] == math.prod(mf.shape)
    assert tree["result"].sizes["sign_byte"] == -(-mf.n_signs // 8)
    assert tree["capacity"]["margin"].dims == ("pose", "sign")
    assert tree["capacity"]["margin"].attrs["units"] == "N"
    assert tree["summary"]["good_count"].attrs["units"] == "1"  # a count of poses
    # the stored bits, unpacked independently, are the map's bits
    good = unpack_bits(tree["result"]["good"].values, mf.n_signs)
    for k in range(mf.n_signs):
        np.testing.assert_array_equal(good[:, k].reshape(mf.shape), mf.good(k))


def test_trajectory_coordinates_are_time_coordinates_and_drives(files):
    tf = read_trajectory_file(files["trajectory_mixed"])
    tree = open_tree(files["trajectory_mixed"])
    np.testing.assert_array_equal(tree["t"].values, tf.arrays["t"])
    assert tree["t"].attrs["units"] == "s"
    assert list(tree["coordinate"].values) == list(tf.coordinates) == ["x", "y", "psi"]
    assert list(tree["load"].values) == list(tf.coordinates)
    assert tree["drive"].values.tolist() == [1, 2, 3, 4]
    assert tree["X"].dims == ("t", "coordinate")
    assert tree["X"].attrs["units"] == ["m", "m", "degree"]
    assert tree["Xdd"].attrs["units"] == ["m/s^2", "m/s^2", "degree/s^2"]
    assert tree["F_X"].attrs["units"] == ["N", "N", "N m"]
    assert tree["T_a"].attrs["units"] == "N m" and tree["T_a"].dims == ("t", "drive")
    assert "units" not in tree["rho"].attrs  # the radius of a load mixing N and N m
    assert tree["perturbation"]["T_a"].dims == ("sample", "t", "drive")
    assert tree["perturbation"].sizes["sample"] == 2


def test_stiffness_dimensions_and_units(files):
    sf = read_stiffness_file(files["stiffness"])
    tree = open_tree(files["stiffness"])
    assert tree["result"]["K_X"].dims == ("pose", "load", "coordinate")
    assert tree["result"]["K_X"].attrs["units"] == "N/m"
    assert tree["result"]["T"].dims == ("pose", "drive")
    assert list(tree["coordinate"].values) == ["x", "y"]
    assert tree["directional"]["K_S"].dims == ("pose", "direction")
    assert tree["directional"].sizes["direction"] == 5
    for axis in ("x", "y"):
        np.testing.assert_array_equal(tree[axis].values, sf.data[f"grid/{axis}"])


def test_map_to_xarray_matches_the_raw_datasets(files):
    path = files["areas"]
    ds = read_map(path).to_xarray()
    with h5py.File(path, "r") as f:
        axes = [a.decode() if isinstance(a, bytes) else str(a) for a in f.attrs["axes"]]
        shape = tuple(f["grid"][a].shape[0] for a in axes)
        S = 2 ** int(f.attrs["n"])
        assert ds["good"].dims == (*axes, "sign")
        for a in axes:
            np.testing.assert_array_equal(ds[a].values, f["grid"][a][()])
        strings = [s.decode() for s in f["signs/strings"][()]]
        assert list(ds["sign"].values) == strings
        for name in ("good", "undecided"):
            bits = unpack_bits(f["result"][name][()], S).reshape(*shape, S)
            assert ds[name].dtype == bool
            np.testing.assert_array_equal(ds[name].values, bits)
        for name in ("reachable", "singular", "conditioning"):
            np.testing.assert_array_equal(ds[name].values, f["poses"][name][()])
        np.testing.assert_array_equal(ds["sign_matrix"].values, f["signs/matrix"][()])
        np.testing.assert_array_equal(ds["labels"].values, f["areas/labels"][()])
        assert list(ds["labelled_sign"].values) == [strings[k] for k in f["areas/sign_index"][()]]
        np.testing.assert_array_equal(ds["coverage"].values, f["summary/coverage"][()])
        np.testing.assert_array_equal(ds["undecided_count"].values, f["summary/undecided"][()])
        np.testing.assert_array_equal(ds["area_size"].values, f["areas/table/size"][()])
    assert ds["x"].attrs["units"] == "m" and ds["coverage"].attrs["units"] == "1"
    ds.sel(sign="+-+")  # labels select


def test_capacity_to_xarray_matches_the_raw_datasets(files):
    for name in ("capacity", "areas"):
        path = files[name]
        ds = read_capacity(path).to_xarray()
        with h5py.File(path, "r") as f:
            shape = f["poses/reachable"].shape
            margin = f["capacity/margin"][()]
            np.testing.assert_array_equal(
                ds["margin"].values, margin.reshape(*shape, margin.shape[1])
            )
            np.testing.assert_array_equal(
                ds["best_sign"].values, f["capacity/best_sign"][()].reshape(shape)
            )
            assert ds["margin"].attrs["units"] == str(f["capacity/margin"].attrs["unit"]) == "N"
        assert ds["margin"].dims == ("x", "y", "sign")


def test_stiffness_to_xarray_matches_the_raw_datasets(files):
    path = files["stiffness"]
    ds = read_stiffness_file(path).to_xarray()
    with h5py.File(path, "r") as f:
        shape = tuple(int(s) for s in f.attrs["shape"])
        np.testing.assert_array_equal(ds["K_X"].values, f["result/K_X"][()].reshape(*shape, 2, 2))
        np.testing.assert_array_equal(ds["X"].values, f["poses/values"][()].reshape(*shape, 2))
        np.testing.assert_array_equal(ds["K_S"].values, f["directional/K_S"][()].reshape(*shape, 5))
        np.testing.assert_array_equal(ds["x"].values, f["grid/x"][()])
    assert ds["K_X"].dims == ("x", "y", "load", "coordinate")
    assert ds["K_X"].attrs["units"] == "N/m" and ds["T"].attrs["units"] == "N m"
    assert ds["directions"].dims == ("direction", "coordinate")


@pytest.mark.parametrize("name", ["trajectory_mixed", "trajectory_on_map"])
def test_trajectory_to_xarray_matches_the_raw_datasets(files, name):
    path = files[name]
    ds = read_trajectory_file(path).to_xarray()
    with h5py.File(path, "r") as f:
        np.testing.assert_array_equal(ds["t"].values, f["t"][()])
        for key in ("X", "F_X", "T_a", "status", "rho"):
            np.testing.assert_array_equal(ds[key].values, f[key][()])
        assert list(ds["feasible_sign"].values) == [
            s.decode() if isinstance(s, bytes) else s for s in f["signs/feasible"][()]
        ]
        np.testing.assert_array_equal(ds["objective"].values, f["signs/objective"][()])
        for group in ("perturbation", "areas"):
            for key, d in f.get(group, {}).items():
                if not d.is_scale:  # /perturbation/sample is a dimension
                    np.testing.assert_array_equal(ds[f"{group}_{key}"].values, d[()])
    assert ds["X"].dims == ("t", "coordinate") and ds["T_a"].dims == ("t", "drive")
    if name == "trajectory_on_map":
        assert ds["areas_inside"].dims == ("t",)
    else:
        assert ds["perturbation_F_X"].dims == ("sample", "t", "load")
        assert ds["X"].attrs["units"] == ["m", "m", "degree"]


def test_simulation_coordinates_and_to_xarray(files):
    path = files["simulation"]
    sim = read_simulation_file(path)
    tree = open_tree(path)
    np.testing.assert_array_equal(tree["t"].values, sim.arrays["t"])
    assert tree["t"].attrs["units"] == "s"
    assert list(tree["coordinate"].values) == ["x", "y", "psi"]
    assert tree["drive"].values.tolist() == [1, 2, 3, 4]
    assert tree["theta"].dims == ("t", "drive") and tree["theta"].attrs["units"] == "degree"
    ds = sim.to_xarray()
    with h5py.File(path, "r") as f:
        for key in ("X", "phi", "theta", "tau", "contact"):
            np.testing.assert_array_equal(ds[key].values, f[key][()])
        np.testing.assert_array_equal(ds["no_contact_start"].values, f["no_contact/start"][()])
    assert ds["X"].attrs["units"] == ["m", "m", "degree"]


def test_netcdf_export_equals_the_map_bits(files, tmp_path):
    out = tmp_path / "map.nc"
    result = invoke(["export", files["areas"], "--format", "netcdf", "-o", out])
    assert result.exit_code == 0, result.output
    mf = read_map(files["areas"])
    ds = xr.open_dataset(out, engine="h5netcdf")
    assert ds["good"].dims == ("x", "y", "sign") and ds["good"].dtype == bool
    for k in range(mf.n_signs):
        np.testing.assert_array_equal(ds["good"].isel(sign=k).values, mf.good(k))
        np.testing.assert_array_equal(ds["undecided"].isel(sign=k).values, mf.undecided_at(k))
    assert list(ds["sign"].values) == list(mf.sign_strings)
    np.testing.assert_array_equal(ds["x"].values, mf.axes[0][1])
    assert ds["x"].attrs["units"] == "m"
    assert not Path(str(out) + ".partial").exists()


def test_netcdf_export_needs_an_output_file(files):
    result = invoke(["export", files["areas"], "--format", "netcdf"])
    assert result.exit_code == 2 and "-o" in result.output


@pytest.mark.parametrize("path", STORED_MAPS, ids=[p.name for p in STORED_MAPS])
def test_version_1_maps_read_and_convert(path):
    with h5py.File(path, "r") as f:
        assert int(f.attrs["format_version"]) == 1
        pre_cf = path.name.removesuffix(".areas.h5") in PRE_CF_MAPS
        assert ("Conventions" in f.attrs) == (not pre_cf)
        good_raw = f["result/good"][()]
        S = 2 ** int(f.attrs["n"])
    mf = read_map(path)
    ds = mf.to_xarray()
    bits = unpack_bits(good_raw, S).reshape(*mf.shape, S)
    np.testing.assert_array_equal(ds["good"].values, bits)
    assert ds["good"].dims == (*(a for a, _, _ in mf.axes), "sign")
    for axis, values, unit in mf.axes:
        np.testing.assert_array_equal(ds[axis].values, values)
        assert ds[axis].attrs["units"] == {"m": "m", "deg": "degree"}[unit]


def test_to_xarray_refuses_a_map_above_the_size_limit_in_one_line(files):
    mf = read_map(files["areas"])
    with pytest.raises(ResultFileError) as info:
        mf.to_xarray(max_bytes=mf.xarray_bytes() - 1)
    message = str(info.value)
    assert "\n" not in message and str(files["areas"]) in message and "GB" in message
    mf.to_xarray(max_bytes=mf.xarray_bytes())


def test_missing_xarray_names_the_pip_extra(files, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)  # import xarray raises ImportError
    readers = [
        read_map(files["areas"]),
        read_capacity(files["capacity"]),
        read_stiffness_file(files["stiffness"]),
        read_trajectory_file(files["trajectory"]),
        read_simulation_file(files["simulation"]),
    ]
    for reader in readers:
        with pytest.raises(RpmapError, match=r'pip install "rpmap\[xarray\]"'):
            reader.to_xarray()
    result = invoke(["export", files["areas"], "--format", "netcdf", "-o", "never.nc"])
    assert result.exit_code == 2 and 'pip install "rpmap[xarray]"' in result.stderr


def test_design_to_xarray_matches_the_raw_datasets(files):
    from rpmap.io.design import read_design_file

    ds = read_design_file(files["design"]).to_xarray()
    with h5py.File(files["design"], "r") as f:
        assert ds["parameters"].dims == ("design", "variable")
        assert list(ds["variable"].values) == [v.decode() for v in f["variable"][()]]
        assert np.array_equal(ds["parameters"].values, f["parameters"][()])
        for name in f["objectives"]:
            raw = f["objectives"][name]
            assert np.array_equal(ds[f"objective_{name}"].values, raw[()])
            assert ds[f"objective_{name}"].attrs["unit"] == raw.attrs["unit"]
        for name in f["constraints"]:
            assert np.array_equal(ds[f"constraint_{name}"].values, f["constraints"][name][()])
        for name in ("feasible", "generation", "level", "pareto"):
            assert np.array_equal(ds[name].values, f[name][()]), name
            assert ds[name].dims == ("design",)
        assert ds.attrs["best"] == f.attrs["best"]
    assert "units" not in ds["parameters"].attrs  # mixed: each variable its robot-file unit
