"""Tracking error and lost gear contacts over the backlash width, for both force distributions.

    python benchmarks/sweep_backlash.py [-o sweep.png] [--start 0.8] [--duration 1.0]
        [--backlash-deg 0.01 0.03 0.1 0.3 1] [--robot robots/crosshead.yaml]
        [--cycle configs/crosshead_cycle.yaml] [--t-min 0.2]

Runs :func:`rpmap.control.simulation.simulate` (the defaults of ``rpmap simulate``) for every
width with the anti-backlash QP (the cycle's sign vector) and with the minimum-norm forces,
prints a Markdown table and draws RMS position error and lost contacts over the width.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from rpmap.control.simulation import (
    SimulationOptions,
    cycle_sign_vector,
    drive_parameters,
    make_distributor,
    simulate,
)
from rpmap.forces.cycle import read_cycle, sample_cycle
from rpmap.plotting.simulation import plot_backlash_sweep
from rpmap.robot import load_robot

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default=str(ROOT / "robots" / "crosshead.yaml"))
    parser.add_argument("--cycle", default=str(ROOT / "configs" / "crosshead_cycle.yaml"))
    parser.add_argument("--start", type=float, default=0.8, help="s")
    parser.add_argument("--duration", type=float, default=1.0, help="s")
    parser.add_argument(
        "--backlash-deg", type=float, nargs="+", default=[0.01, 0.03, 0.1, 0.3, 1.0]
    )
    parser.add_argument("--t-min", type=float, default=0.2, help="reserve of the QP, N m")
    parser.add_argument("-o", "--output", default="sweep_backlash.png")
    args = parser.parse_args()

    robot = load_robot(args.robot)
    cycle = read_cycle(args.cycle, robot.coordinates, robot.angular)
    sign = cycle_sign_vector(robot, sample_cycle(cycle), T_min=args.t_min, T_max=robot.T_max)
    options = SimulationOptions(start=args.start, duration=args.duration)
    names = ("anti-backlash", "min-norm")
    errors: dict[str, list[float]] = {name: [] for name in names}
    lost: dict[str, list[int]] = {name: [] for name in names}
    print(f"{robot.name}, {Path(args.cycle).name}, t = {args.start:g} s + {args.duration:g} s\n")
    print(
        "| backlash [deg] | distribution | rms error [µm] | max error [µm] | "
        "rms error [mdeg] | lost contacts | time without contact [s] | run [s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for width in args.backlash_deg:
        drives = drive_parameters(robot, backlash=math.radians(width))
        for name in names:
            distribute = make_distributor(robot, name, sign, args.t_min, robot.T_max)
            t0 = time.perf_counter()
            result = simulate(robot, cycle, distribute, drives=drives, options=options)
            s = result.summary
            errors[name].append(s.rms_error_m)
            lost[name].append(int(s.lost_contacts.sum()))
            print(
                f"| {width:g} | {name} | {1e6 * s.rms_error_m:.3g} | {1e6 * s.max_error_m:.3g} | "
                f"{1e3 * math.degrees(s.rms_error_rad):.3g} | {int(s.lost_contacts.sum())} | "
                f"{s.time_without_contact.sum():.3g} | {time.perf_counter() - t0:.1f} |",
                flush=True,
            )
    title = f"{robot.name}: {Path(args.cycle).name}, t = {args.start:g} + {args.duration:g} s"
    print(f"\nwritten: {plot_backlash_sweep(args.backlash_deg, errors, lost, args.output, title)}")


if __name__ == "__main__":
    main()
