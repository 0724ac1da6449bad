"""Closed-loop simulation with gear backlash (rpmap.control.simulation)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from rpmap.control.simulation import (
    DriveParameters,
    Plant,
    SimulationOptions,
    cycle_sign_vector,
    dead_zone,
    drive_parameters,
    gear_torque,
    make_distributor,
    mechanism_model,
    run_plant,
    simulate,
)
from rpmap.forces.cycle import read_cycle, sample_cycle
from rpmap.robot import load_robot

ROOT = Path(__file__).resolve().parents[1]
#: Energy drift allowed in (a), relative. The mechanism's model is frozen over each model period
#: (error O(‖ΔX‖) in M): measured 2.7e-5 at 2 ms, 1.3e-5 at 1 ms, 6.6e-6 at 0.5 ms (first order).
ENERGY_TOL = 1e-4
#: Part of the crosshead cycle used in (d): the end of line AB and the start of the circle, where
#: the minimum-norm torques of three drives change sign and the acceleration jumps (t = 1 s).
WINDOW = {"start": 0.95, "duration": 0.1}
#: Reserve of the anti-backlash QP in (d), N m.
T_MIN = 0.2


@pytest.fixture(scope="module")
def crosshead():
    return load_robot(ROOT / "robots" / "crosshead.yaml")


@pytest.fixture(scope="module")
def crosshead_cycle(crosshead):
    return read_cycle(ROOT / "configs" / "crosshead_cycle.yaml", crosshead.coordinates)


def test_dead_zone_and_unilateral_flanks():
    b = np.full(5, 0.2)
    delta = np.array([-0.3, -0.1, 0.0, 0.1, 0.25])
    assert np.allclose(dead_zone(delta, b), [-0.2, 0.0, 0.0, 0.0, 0.15])
    drives = DriveParameters(np.ones(5), np.ones(5), b, np.full(5, 10.0), np.full(5, 100.0))
    # the flank at δ = 0.25 separates fast: damping would pull, a flank only pushes
    tau, contact = gear_torque(delta, np.array([0.0, 1.0, 0.0, 0.0, -1.0]), drives)
    assert np.allclose(tau, [-2.0, 0.0, 0.0, 0.0, 0.0])
    assert contact.tolist() == [True, False, False, False, True]


def test_energy_is_conserved_without_control_damping_and_backlash(crosshead):
    """(a) stiff gears (k = 10³ N m/rad), c = 0, b = 0, u = 0: mechanism + motors + springs."""
    base = drive_parameters(crosshead)
    zero = np.zeros(crosshead.n)
    drives = DriveParameters(base.gear_ratio, base.motor_inertia, zero, base.stiffness, zero)
    plant = Plant(crosshead, drives)
    X0, Xd0 = np.array([0.3, 0.3, 0.0]), np.array([0.1, -0.05, 0.3])
    model = mechanism_model(crosshead, X0, Xd0)
    theta0 = model.phi + np.array([1e-2, -5e-3, 2e-3, 0.0])
    y0 = np.concatenate([X0, Xd0, theta0, model.J @ Xd0])
    times = np.arange(51) * 2e-3
    run = run_plant(
        plant,
        y0,
        times,
        lambda k, t, y, m: (zero, {}),
        np.zeros((50, crosshead.m)),
        max_step=2.5e-4,
    )
    E = np.array([plant.energy(y) for y in run.y])
    spring = np.array([0.5 * np.sum(drives.stiffness * d**2) for d in run.delta])
    # not trivial: the springs take and give back a large part of the energy, the robot moves
    assert np.ptp(spring) > 0.3 * E[0]
    assert np.linalg.norm(run.y[-1][:2] - X0[:2]) > 5e-3
    assert np.max(np.abs(E - E[0])) <= ENERGY_TOL * E[0]


def test_motor_crosses_the_gap_in_the_analytic_time(crosshead):
    """(b) the robot at rest, gears in their gaps; motor 1 pushed by a constant torque u from
    the lower flank crosses the play b in t = sqrt(2 b i J_m / u) (δ̈ = u / (i J_m))."""
    n = crosshead.n
    b = math.radians(0.1)
    gear = np.array([5.0, 1.0, 1.0, 1.0])
    drives = DriveParameters(gear, np.full(n, 1e-3), np.full(n, b), np.full(n, 1e3), np.zeros(n))
    plant = Plant(crosshead, drives)
    X0 = np.array([0.3, 0.3, 0.0])
    model = mechanism_model(crosshead, X0, np.zeros(3))
    theta0 = gear * model.phi
    theta0[0] -= gear[0] * b / 2 * (1 - 1e-12)  # δ = −b/2 (just inside): no torque
    y0 = np.concatenate([X0, np.zeros(3), theta0, np.zeros(n)])
    u = np.array([0.01, 0.0, 0.0, 0.0])
    t_cross = math.sqrt(2 * b * gear[0] * drives.motor_inertia[0] / u[0])
    times = np.arange(int(t_cross / 1e-3) + 3) * 1e-3
    run = run_plant(
        plant, y0, times, lambda k, t, y, m: (u, {}), np.zeros((len(times) - 1, 3)), max_step=2.5e-4
    )
    first = [e for e in run.no_contact if e.drive == 0]
    assert first[0].start == 0.0
    assert first[0].stop == pytest.approx(t_cross, rel=1e-6)
    # until then nothing acted on the platform: it has not moved
    before = run.t <= t_cross
    assert np.array_equal(run.y[: before.sum(), :3], np.broadcast_to(X0, (before.sum(), 3)))
    # the other drives never touched a flank
    assert all(e.stop == times[-1] for e in run.no_contact if e.drive > 0)


def test_simulation_is_deterministic(crosshead, crosshead_cycle):
    """(c) the same inputs twice give identical arrays."""
    options = SimulationOptions(start=0.9, duration=0.03)
    distribute = make_distributor(crosshead, "min-norm")
    a = simulate(crosshead, crosshead_cycle, distribute, options=options)
    b = simulate(crosshead, crosshead_cycle, distribute, options=options)
    for name in ("t", "X", "error", "theta", "delta", "contact", "tau", "tau_cmd", "u"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.no_contact == b.no_contact


def test_anti_backlash_keeps_contact_and_tracks_better(crosshead, crosshead_cycle):
    """(d) crosshead cycle, 0.1° backlash: the QP with the cycle's sign vector keeps every gear
    on its flank; the minimum-norm forces change sign, the gears lose contact and the platform
    tracks worse."""
    sign = cycle_sign_vector(crosshead, sample_cycle(crosshead_cycle), T_min=T_MIN)
    options = SimulationOptions(**WINDOW)
    anti = simulate(
        crosshead,
        crosshead_cycle,
        make_distributor(crosshead, "anti-backlash", sign, T_MIN, crosshead.T_max),
        options=options,
    )
    plain = simulate(
        crosshead, crosshead_cycle, make_distributor(crosshead, "min-norm"), options=options
    )
    assert anti.summary.distribution_failures == 0
    assert anti.summary.lost_contacts.sum() == 0
    assert np.all(anti.contact)
    # the commanded torques keep the signs −s (T_a = −τ) with the reserve
    assert np.all(-sign * anti.tau_cmd >= T_MIN - 1e-9)
    assert plain.summary.lost_contacts.sum() >= 3
    assert not np.all(plain.contact)
    assert anti.summary.rms_error_m < plain.summary.rms_error_m
    assert anti.summary.rms_error_rad < plain.summary.rms_error_rad
    assert anti.summary.max_error_m < plain.summary.max_error_m


def invoke(args):
    from click.testing import CliRunner

    from rpmap.cli import main

    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def test_cli_file_csv_and_plot_agree_with_the_library(tmp_path, crosshead, crosshead_cycle):
    import csv

    import h5py

    from rpmap.io.simulation import ARRAYS, read_simulation_file

    out, table, fig = tmp_path / "s.h5", tmp_path / "s.csv", tmp_path / "s.png"
    robot_file = ROOT / "robots" / "crosshead.yaml"
    cycle_file = ROOT / "configs" / "crosshead_cycle.yaml"
    args = ["simulate", robot_file, cycle_file, "--sign", "-+-+", "--backlash-deg", 0.2]
    result = invoke([*args, "--start", 0.9, "--duration", 0.02, "-o", out, "--csv", table])
    assert result.exit_code == 0, result.output
    assert "lost contacts per drive: 0, 0, 0, 0" in result.output
    # the library with the same settings (deterministic: identical arrays)
    drives = drive_parameters(crosshead, backlash=math.radians(0.2))
    sign = np.array([-1, 1, -1, 1])
    lib = simulate(
        crosshead,
        crosshead_cycle,
        make_distributor(crosshead, "anti-backlash", sign, 0.2, crosshead.T_max),
        drives=drives,
        options=SimulationOptions(start=0.9, duration=0.02),
    )
    with h5py.File(out, "r") as f:
        assert f.attrs["format"] == "rpmap-simulation" and bool(f.attrs["complete"])
        assert all("unit" in f[name].attrs for name in ARRAYS)
        assert np.array_equal(f["tau"][()], lib.tau)
        assert np.array_equal(f["X"][:, :2], lib.X[:, :2])
        assert np.allclose(f["X"][:, 2], np.degrees(lib.X[:, 2]), rtol=1e-15, atol=0)
        assert f["delta"].attrs["unit"] == "deg, deg, deg, deg"
    sf = read_simulation_file(out)
    assert sf.attrs["sign"] == "-+-+" and sf.attrs["distribution"] == "anti-backlash"
    assert sf.summary["rms_error_m"] == lib.summary.rms_error_m
    assert sf.attrs["backlash"] == pytest.approx([math.radians(0.2)] * 4, rel=1e-15)
    with open(table, newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == len(lib.t) + 1 and rows[0][0] == "t"
    assert float(rows[5][1]) == lib.X[4, 0]
    result = invoke(["plot", "simulation", out, "-o", fig])
    assert result.exit_code == 0, result.output
    assert fig.stat().st_size > 10_000


def test_plot_draws_the_motors_work_that_the_run_summed(tmp_path, monkeypatch):
    """The energy panel: each motor's work from the file's u and θ; its end is the summary's
    motor energy of the run one period shorter (the file has θ at the control instants only)."""
    from rpmap.io.simulation import read_simulation_file
    from rpmap.plotting import simulation as plotting

    robot_file = ROOT / "robots" / "crosshead.yaml"
    cycle_file = ROOT / "configs" / "crosshead_cycle.yaml"
    args = ["simulate", robot_file, cycle_file, "--distribution", "min-norm", "--start", 0.9]
    for name, duration in (("long", 0.02), ("short", 0.019)):
        result = invoke([*args, "--duration", duration, "-o", tmp_path / f"{name}.h5"])
        assert result.exit_code == 0, result.output
    long, short = (read_simulation_file(tmp_path / f"{n}.h5") for n in ("long", "short"))
    assert len(long.arrays["t"]) == len(short.arrays["t"]) + 1
    work = long.motor_work()
    assert work.shape == long.arrays["u"].shape and np.all(work[0] == 0)
    assert np.all(np.abs(work[-1]) > 0)  # every motor works
    scale = short.summary["motor_energy_abs"]
    assert work[-1].sum() == pytest.approx(short.summary["motor_energy"], rel=0, abs=1e-9 * scale)
    figures = []
    monkeypatch.setattr(plotting, "save_figure", lambda fig, path: figures.append(fig) or path)
    plotting.plot_simulation(long, tmp_path / "s.png")
    (panel,) = [a for a in figures[0].axes if a.get_ylabel() == "motor work [J]"]
    lines = {line.get_label(): line.get_ydata() for line in panel.get_lines()}
    for k in range(work.shape[1]):
        assert np.array_equal(lines[f"motor {k + 1}"], work[:, k])
    assert np.allclose(lines["sum"], work.sum(axis=1), rtol=0, atol=1e-15 * scale)


def test_reader_refuses_foreign_and_incomplete_files(tmp_path):
    import h5py

    from rpmap.errors import ResultFileError
    from rpmap.io.simulation import read_simulation_file

    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "rpmap-trajectory"
    with pytest.raises(ResultFileError, match="not an rpmap simulation file"):
        read_simulation_file(foreign)
    partial = tmp_path / "partial.h5"
    with h5py.File(partial, "w") as f:
        f.attrs["format"] = "rpmap-simulation"
        f.attrs["format_version"] = 1
        f.attrs["complete"] = False
    with pytest.raises(ResultFileError, match="not completed"):
        read_simulation_file(partial)
    with pytest.raises(ResultFileError, match="no such file"):
        read_simulation_file(tmp_path / "missing.h5")


def test_a_quasi_static_cycle_is_one_line_error():
    result = invoke(
        ["simulate", ROOT / "robots" / "planar_3rr.yaml", ROOT / "configs" / "circle_3rr.yaml"]
    )
    assert result.exit_code == 2
    assert result.output.count("\n") == 1 and "timed cycle" in result.output


def test_distributors_meet_the_load_and_the_signs(crosshead):
    from rpmap.kinematics import evaluate_kinematics

    J = evaluate_kinematics(crosshead, np.array([[0.3, 0.28, 0.1]])).jacobian[0]
    F_X = np.array([3.0, -2.0, 0.4])
    T, ok = make_distributor(crosshead, "min-norm")(J, F_X)
    assert ok and np.allclose(T, np.linalg.pinv(J.T) @ F_X, rtol=1e-12, atol=1e-12)
    sign = np.array([-1, 1, -1, 1])
    T, ok = make_distributor(crosshead, "anti-backlash", sign, T_MIN, crosshead.T_max)(J, F_X)
    assert ok and np.allclose(J.T @ T, F_X, rtol=0, atol=1e-9)
    assert np.all(sign * T >= T_MIN - 1e-9)
    # an unreachable request: the QP has no solution, the least-violating forces stand in
    T, ok = make_distributor(crosshead, "anti-backlash", sign, 1e3, 1e3 + 1e-3)(J, F_X)
    assert not ok and np.allclose(J.T @ T, F_X, rtol=0, atol=1e-9)
