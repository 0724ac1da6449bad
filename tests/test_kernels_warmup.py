"""``rpmap warmup`` and the first-run compile notice (rpmap.kernels)."""

from __future__ import annotations

import re
from pathlib import Path

from click.testing import CliRunner

from rpmap import kernels
from rpmap.cli import main
from rpmap.jobs.cost import STARTUP_SECONDS

ROOT = Path(__file__).resolve().parent.parent
PLANAR_4RR = ROOT / "robots" / "planar_4rr.yaml"
SMALL = ["--grid", "x=0.1:0.4:4", "--grid", "y=0.1:0.4:4", "-j", "1"]


def test_every_njit_entry_point_is_in_a_group():
    """Every @njit function of rpmap is an entry point of KERNEL_GROUPS or is called from another
    compiled function (found by reading the sources)."""
    listed = {name for _, names in kernels.KERNEL_GROUPS.values() for name in names}
    sources = {p: p.read_text() for p in (ROOT / "rpmap").rglob("*.py") if "njit(" in p.read_text()}
    text = "\n".join(sources.values())
    decorated = re.findall(r"njit\([^)]*\)\s*\ndef (\w+)", text)
    assert len(decorated) > 30
    for name in decorated:
        called_inside = len(re.findall(rf"\b{name}\(", text)) > 1  # its def and a call
        assert name in listed or called_inside, name
    assert listed <= set(decorated)
    assert set(kernels.COMPILE_SECONDS) == set(kernels.KERNEL_GROUPS)


def test_warmup_leaves_no_cold_kernel():
    result = CliRunner().invoke(main, ["warmup"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert kernels.cold_kernels(kernels.KERNEL_GROUPS) == []
    assert result.stdout == ""  # one line per kernel, on stderr
    assert len(result.stderr.splitlines()) == 1 + sum(
        len(names) for _, names in kernels.KERNEL_GROUPS.values()
    )


def test_no_notice_when_warm_and_notice_counted_in_the_estimate_when_cold(tmp_path, monkeypatch):
    CliRunner().invoke(main, ["warmup"], catch_exceptions=False)
    args = ["areas", str(PLANAR_4RR), *SMALL, "-o", str(tmp_path / "a.h5")]
    warm = CliRunner().invoke(main, args, catch_exceptions=False)
    assert warm.exit_code == 0 and "compiling kernels" not in warm.stderr
    assert "estimated time 2 s" in warm.stderr  # STARTUP_SECONDS and 16 poses
    # a cold cache: no index file for any kernel (nothing is deleted; the run loads the cache)
    monkeypatch.setattr(kernels, "index_path", lambda d: tmp_path / "missing.nbi")
    cold = CliRunner().invoke(main, args, catch_exceptions=False)
    expected = kernels.compile_seconds(["labelling", "map file", "kinematics", "nullspace engine"])
    assert f"first run only, about {expected:.0f} s" in cold.stderr
    assert f"estimated time {expected + STARTUP_SECONDS:.0f} s" in cold.stderr
    assert "compiling" not in cold.stdout
