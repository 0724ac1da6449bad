"""The dask backend: the same chunks on a Dask distributed cluster give the same map file.

Needs the optional extra ``pip install "rpmap[dask]"`` (dask.distributed); skipped without it.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from rpmap.cli import main
from rpmap.io.areas import VOLATILE_ATTRS
from tests.conftest import resolve_references

distributed = pytest.importorskip(
    "dask.distributed", reason='the dask backend needs pip install "rpmap[dask]"'
)

ROBOTS = Path(__file__).resolve().parent.parent / "robots"
OCTAPOD = str(ROBOTS / "octapod.yaml")
# 5 x 5 x 5 x 3 x 3 x 1 = 1125 poses in chunks of 100: 12 chunks, several tasks per worker
GRID = [
    "--grid", "x=-0.1:0.1:5", "--grid", "y=-0.1:0.1:5", "--grid", "z=0.4:0.6:5",
    "--grid", "roll=-10:10:3", "--grid", "pitch=-10:10:3", "--grid", "yaw=0:0:1",
    "--chunk-size", "100", "-q",
]


def h5_contents(path: Path) -> dict:
    """Every dataset (values) and attribute of a file, minus the volatile attributes."""
    out = {}
    with h5py.File(path, "r") as f:
        for key, value in f.attrs.items():
            if key not in VOLATILE_ATTRS:
                out[f"@{key}"] = np.asarray(value).tolist()

        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                out[name] = (obj.dtype.str, obj.shape, obj[()].tobytes())
                for key, value in obj.attrs.items():
                    out[f"{name}@{key}"] = np.asarray(resolve_references(f, value)).tolist()

        f.visititems(visit)
    return out


@pytest.fixture(scope="module")
def cluster():
    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    yield cluster
    cluster.close()


def test_dask_backend_gives_the_same_file(cluster, tmp_path):
    runner = CliRunner()
    serial = tmp_path / "serial.areas.h5"
    result = runner.invoke(main, ["areas", OCTAPOD, *GRID, "-j", "1", "-o", str(serial)])
    assert result.exit_code == 0, result.output
    on_dask = tmp_path / "dask.areas.h5"
    result = runner.invoke(
        main,
        [
            "areas", OCTAPOD, *GRID, "--backend", "dask",
            "--scheduler", cluster.scheduler_address, "-o", str(on_dask),
        ],
    )
    assert result.exit_code == 0, result.output
    assert h5_contents(on_dask) == h5_contents(serial)
    assert runner.invoke(main, ["compare", str(serial), str(on_dask)]).exit_code == 0
    with h5py.File(on_dask, "r") as f:
        assert f["result/chunk_done"][()].all() and f["result/chunk_done"].shape == (12,)


def test_scheduler_needs_the_dask_backend(tmp_path):
    result = CliRunner().invoke(
        main, ["areas", OCTAPOD, *GRID, "--scheduler", "tcp://127.0.0.1:1", "-o",
               str(tmp_path / "x.h5")],
    )
    assert result.exit_code == 2
    assert "--backend dask" in result.output and "Traceback" not in result.output


def test_unreachable_scheduler_is_one_line_error(tmp_path):
    from dask import config

    with config.set({"distributed.comm.timeouts.connect": "1s"}):
        result = CliRunner().invoke(
            main,
            ["areas", OCTAPOD, *GRID, "--backend", "dask", "--scheduler", "tcp://127.0.0.1:9",
             "-o", str(tmp_path / "x.h5")],
        )
    assert result.exit_code == 2, result.output
    assert "Dask scheduler" in result.output and "Traceback" not in result.output
