"""Figures of ``rpmap simulate`` results: tracking error, drive torques commanded and
transmitted, intervals without gear contact (shaded), one panel per drive, the motors' work; and
the tracking error over the backlash width for several distributions
(``benchmarks/sweep_backlash.py``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from rpmap.plotting import fixed_signs_note, new_figure, save_figure

#: Shading of the intervals without contact.
NO_CONTACT_COLOUR = "tab:red"


def plot_simulation(sf, path: str | Path) -> Path:
    """Tracking error (top), then per drive τ_cmd (dashed) and τ with lost-contact intervals,
    then the energy: each motor's work and their sum over time
    (:meth:`rpmap.io.simulation.SimulationFile.motor_work`).

    Parameters
    ----------
    sf
        A :class:`rpmap.io.simulation.SimulationFile`.
    path
        Figure file (.png, .svg, .pdf).
    """
    a = sf.arrays
    t = a["t"]
    n = a["tau"].shape[1]
    units = [u.strip() for u in sf.units["error"].split(",")]
    force_units = [u.strip() for u in sf.units["tau"].split(",")]
    error = np.asarray(a["error"], dtype=float)
    linear = np.array([u == "m" for u in units])
    fig = new_figure(figsize=(8, 1.7 * n + 4.0))
    grid = fig.add_gridspec(n + 2, 1, height_ratios=[1.3] + [1.0] * n + [1.2], hspace=0.35)
    ax = fig.add_subplot(grid[0])
    ax.plot(
        t, 1e6 * np.linalg.norm(error[:, linear], axis=1), color="k", lw=1.2, label="|e| position"
    )
    ax.set_ylabel("|e| [µm]")
    if (~linear).any():
        ax2 = ax.twinx()
        ax2.plot(t, 1e3 * np.linalg.norm(error[:, ~linear], axis=1), color="C1", lw=1.0)
        ax2.set_ylabel("|e| angle [mdeg]", color="C1")
    s = sf.summary
    lost = np.asarray(s["lost_contacts"], dtype=int)
    sign = sf.attrs.get("sign", "")
    ax.set_title(
        f"{sf.attrs.get('robot_name', '')}{fixed_signs_note(sf.attrs)}: "
        f"{sf.attrs.get('distribution', '')}"
        + (f" s = {sign}" if sign else "")
        + f", backlash {_play(sf)}: "
        f"rms error {1e6 * s['rms_error_m']:.3g} µm, lost contacts {int(lost.sum())}",
        fontsize="medium",
    )
    ax.grid(alpha=0.3)
    drive = a["no_contact/drive"]
    starts, stops = a["no_contact/start"], a["no_contact/stop"]
    for k in range(n):
        axk = fig.add_subplot(grid[k + 1], sharex=ax)
        for t0, t1 in zip(starts[drive == k], stops[drive == k], strict=True):
            axk.axvspan(t0, max(t1, t0 + 1e-4), color=NO_CONTACT_COLOUR, alpha=0.25, lw=0)
        axk.plot(t, a["tau_cmd"][:, k], color="0.4", ls="--", lw=1.0, label="commanded")
        axk.plot(t, a["tau"][:, k], color=f"C{k % 10}", lw=1.2, label="transmitted")
        axk.axhline(0, color="k", lw=0.5)
        axk.set_ylabel(f"τ{k + 1} [{force_units[k]}]")
        axk.grid(alpha=0.3)
        if k == 0:
            axk.legend(loc="upper right", fontsize="small", ncol=2)
    ax_energy = fig.add_subplot(grid[n + 1], sharex=ax)
    work = sf.motor_work()
    for k in range(n):
        ax_energy.plot(t, work[:, k], color=f"C{k % 10}", lw=1.0, label=f"motor {k + 1}")
    ax_energy.plot(t, work.sum(axis=1), color="k", lw=1.4, label="sum")
    ax_energy.axhline(0, color="k", lw=0.5)
    ax_energy.set_ylabel("motor work [J]")
    ax_energy.set_title(
        f"motors' work over the run: net {s['motor_energy']:.4g} J, "
        f"sum of |work| per period {s['motor_energy_abs']:.4g} J",
        fontsize="small",
    )
    ax_energy.legend(loc="upper left", fontsize="small", ncol=n + 1)
    ax_energy.grid(alpha=0.3)
    ax_energy.set_xlabel("t [s]  (torque panels shaded: gear without contact)")
    return save_figure(fig, path)


def plot_backlash_sweep(
    backlash_deg: Sequence[float],
    rms_error_m: Mapping[str, Sequence[float]],
    lost_contacts: Mapping[str, Sequence[int]],
    path: str | Path,
    title: str = "",
) -> Path:
    """RMS position error (log-log) and lost contacts over the backlash width, per distribution."""
    fig = new_figure(figsize=(7, 4.5))
    ax = fig.add_subplot(2, 1, 1)
    ax_lost = fig.add_subplot(2, 1, 2, sharex=ax)
    for k, (name, errors) in enumerate(rms_error_m.items()):
        ax.loglog(backlash_deg, 1e6 * np.asarray(errors), "o-", color=f"C{k}", label=name)
        ax_lost.semilogx(backlash_deg, lost_contacts[name], "o-", color=f"C{k}", label=name)
    ax.set_ylabel("rms |e| [µm]")
    ax.legend(fontsize="small")
    ax.grid(alpha=0.3, which="both")
    ax.set_title(title, fontsize="medium")
    ax_lost.set_ylabel("lost contacts")
    ax_lost.set_xlabel("backlash [deg]")
    ax_lost.grid(alpha=0.3, which="both")
    return save_figure(fig, path)


def _play(sf) -> str:
    """The backlash widths of the file as text: deg for rotary drives, mm for linear ones."""
    units = [u.strip() for u in sf.units["delta"].split(",")]
    plays = {
        f"{np.degrees(b):.3g} deg" if u == "deg" else f"{1e3 * b:.3g} mm"
        for b, u in zip(sf.attrs["backlash"], units, strict=True)
    }
    return " / ".join(sorted(plays))
