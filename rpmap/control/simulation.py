"""Closed-loop simulation of a redundant robot following a work cycle, with gear backlash.

Model (SI units; "drive units" are rad for rotary drives, m for linear ones, and the torque
units N·m or N that go with them):

- **Rigid mechanism**, reduced to the platform coordinates X (m, m) exactly as in
  :mod:`rpmap.kinematics.dynamics`::

      M(X) Ẍ + h(X, Ẋ) = J⁺(X)ᵀ τ + F_e

  with ``F_D(X, Ẋ, Ẍ) = −M(X)Ẍ − h(X, Ẋ)`` the reduced dynamic force (A.7): M is read off F_D
  with unit accelerations, and h, quadratic in Ẋ, as the form ``h_k = ẊᵀC_k Ẋ`` from F_D at
  Ẋ = e_i + e_j. τ (n,) is the torque each gear output applies to its joint, positive along
  +φ; F_e the load the environment exerts on the platform. rpmap's drive forces T_a
  (``J⁺ᵀT_a = F_e + F_D``, the load the mechanism puts on the drives) are ``T_a = −τ``.
- **Drives**: motor coordinate θ (motor units: φ·i), motor inertia J_m (kg m²; kg for a linear
  motor coordinate), gear ratio i (``gear_ratio`` of the robot file), backlash b (drive units at
  the output, the whole play), output stiffness k and damping c. With the gear deflection
  ``δ = θ/i − φ``::

      τ = k·dz(δ, b) + c·δ̇     while |δ| > b/2 (a flank in contact), τ = 0 in the gap,

  ``dz(δ, b) = δ − b/2`` (δ > b/2), 0 (|δ| ≤ b/2), ``δ + b/2`` (δ < −b/2); a flank can only
  push, so τ is clipped at 0 on its side (no sticking). The motor obeys
  ``J_m θ̈ = u − τ/i`` with its torque command u held over a control period.
- **Controller** (every control period Δ, zero-order hold): computed torque in task space at
  the measured state (X, Ẋ exact, no sensor noise or delay), ``a = Ẍ_d + K_d ė + K_p e`` (e = X_d − X), ``F = M a + h − F_e``; drive
  torques τ_c with ``J⁺ᵀτ_c = F`` from a distribution (min-norm, or anti-backlash: the QP
  (4.2.9) with the cycle's constant sign vector, ``T_a = −τ_c``); motor torques
  ``u = τ_c/i + J_m i φ̈_ref`` with ``φ̈_ref = J⁺a + ẊᵀHẊ`` (the motor's own inertia fed forward).
  The reference X_d, Ẋ_d, Ẍ_d and the load F_e are the cycle's at the control instants (F_e is
  held over the period too).
- **Figures**: tracking error norms over the linear and the angular coordinates (m, rad); a lost
  contact is a gear leaving its flank (a gear in its gap at the start is not counted, its time
  is); motor energy ``∫ Σ u θ̇ dt`` (exact, u being constant over a period) and ``Σ |u Δθ|``
  over the periods (the work the motors do in either direction).
- **Integration**: scipy's RK45 (fixed ``max_step``, deterministic) over each control period. The
  mechanism's model is evaluated exactly at the start of each period, (X_k, Ẋ_k); within the
  period the integrator uses M(X_k), C(X_k) and Φ to second order about X_k,
  ``Φ ≈ Φ_k + J⁺_k ΔX + ½ΔXᵀH_kΔX`` with ``J⁺ ≈ J⁺_k + H_kΔX`` (its exact derivative, so the
  gears' work on the mechanism is consistent). The error per period is O(‖ΔX‖) in M and
  O(‖ΔX‖³) in Φ (ΔX ≈ 0.2 mm at 0.2 m/s and Δ = 1 ms); the energy test bounds its effect.
  Contact changes are located by the integrator's event detection.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp

from rpmap._typing import FloatArray
from rpmap.control.distributor import ForceDistributor, min_norm_forces
from rpmap.errors import PoseError
from rpmap.forces.cycle import MAX_SAMPLES, CycleDescription, CycleSamples, sample_cycle
from rpmap.forces.trajectory import compute_trajectory
from rpmap.kinematics import evaluate_kinematics
from rpmap.kinematics.dynamics import kinetic_energy, reduced_dynamic_force
from rpmap.limits import MAX_SUBSTEPS
from rpmap.robot.model import Robot
from rpmap.signs import sign_index, sign_string, sign_vector

#: Default backlash of rotary drives, deg (whole play at the output).
DEFAULT_BACKLASH_DEG = 0.1
#: Default backlash of linear drives, m.
DEFAULT_BACKLASH_LINEAR = 10e-6
#: Default output stiffness where the robot gives no k_phi: N·m/rad (rotary), N/m (linear).
DEFAULT_STIFFNESS = {"rad": 1.0e3, "m": 1.0e6}
#: Default motor inertia: kg m² (rotary), kg (linear motor coordinate).
DEFAULT_MOTOR_INERTIA = {"rad": 1.0e-3, "m": 1.0}
#: Default damping ratio of each gear: c = 2 ζ sqrt(k J_m i²).
DEFAULT_GEAR_DAMPING_RATIO = 0.3
#: Distributions offered.
DISTRIBUTIONS = ("anti-backlash", "min-norm")


@dataclass(frozen=True)
class DriveParameters:
    """Per-drive parameters, each shape (n,) (units in the module docstring).

    Attributes
    ----------
    gear_ratio
        i = θ/φ.
    motor_inertia
        J_m at the motor, kg m² (kg for a linear motor coordinate).
    backlash
        b, the whole play at the output, drive units (rad or m).
    stiffness
        k at the output, N·m/rad or N/m.
    damping
        c at the output, N·m·s/rad or N·s/m.
    """

    gear_ratio: FloatArray
    motor_inertia: FloatArray
    backlash: FloatArray
    stiffness: FloatArray
    damping: FloatArray

    @property
    def n(self) -> int:
        """Number of drives."""
        return int(self.gear_ratio.shape[0])


def drive_parameters(
    robot: Robot,
    *,
    backlash: npt.ArrayLike | None = None,
    stiffness: npt.ArrayLike | None = None,
    motor_inertia: npt.ArrayLike | None = None,
    damping: npt.ArrayLike | None = None,
    damping_ratio: float = DEFAULT_GEAR_DAMPING_RATIO,
) -> DriveParameters:
    """Drive parameters of ``robot``: scalars or (n,) arrays, defaults where None.

    Defaults: backlash :data:`DEFAULT_BACKLASH_DEG` (rotary) / :data:`DEFAULT_BACKLASH_LINEAR`;
    stiffness the robot's ``k_phi`` where > 0, else :data:`DEFAULT_STIFFNESS`; motor inertia
    :data:`DEFAULT_MOTOR_INERTIA`; damping ``2 ζ sqrt(k J_m i²)`` with ζ = ``damping_ratio``.
    """
    n = robot.n
    units = robot.drive_units

    def per_drive(value, default: FloatArray, name: str, allow_zero: bool) -> FloatArray:
        if value is None:
            return default
        v = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
        bad = ~np.isfinite(v) | (v < 0 if allow_zero else v <= 0)
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise PoseError(
                f"{name} of drive {k + 1} must be {'≥' if allow_zero else '>'} 0, got {v[k]:g}"
            )
        return v

    if not (math.isfinite(damping_ratio) and damping_ratio >= 0):
        raise PoseError(f"gear damping ratio must be ≥ 0, got {damping_ratio:g}")
    gear = np.where(robot.gear_ratio > 0, robot.gear_ratio, 1.0).astype(float)
    b0 = np.array(
        [
            math.radians(DEFAULT_BACKLASH_DEG) if u == "rad" else DEFAULT_BACKLASH_LINEAR
            for u in units
        ]
    )
    k0 = np.where(robot.k_phi > 0, robot.k_phi, [DEFAULT_STIFFNESS[u] for u in units])
    J0 = np.array([DEFAULT_MOTOR_INERTIA[u] for u in units])
    b = per_drive(backlash, b0, "backlash", True)
    k = per_drive(stiffness, k0.astype(float), "stiffness", False)
    J_m = per_drive(motor_inertia, J0, "motor inertia", False)
    c0 = 2 * damping_ratio * np.sqrt(k * J_m * gear**2)
    c = per_drive(damping, c0, "damping", True)
    return DriveParameters(gear, J_m, b, k, c)


def dead_zone(delta: FloatArray, backlash: FloatArray) -> FloatArray:
    """dz(δ, b): δ − b/2 above the gap, δ + b/2 below it, 0 inside (|δ| ≤ b/2)."""
    half = 0.5 * np.asarray(backlash)
    return np.where(delta > half, delta - half, np.where(delta < -half, delta + half, 0.0))


def gear_torque(
    delta: FloatArray, delta_rate: FloatArray, drives: DriveParameters
) -> tuple[FloatArray, npt.NDArray[np.bool_]]:
    """Transmitted torque τ (n,) and contact flags (n,) for deflections δ and rates δ̇ (n,)."""
    half = 0.5 * drives.backlash
    upper = delta > half
    lower = delta < -half
    spring = drives.stiffness * dead_zone(delta, drives.backlash)
    tau = spring + drives.damping * delta_rate
    tau = np.where(upper, np.maximum(tau, 0.0), np.where(lower, np.minimum(tau, 0.0), 0.0))
    return tau, upper | lower


@dataclass(frozen=True)
class MechanismModel:
    """The mechanism's model at one state, for one control period (module docstring).

    Attributes: ``X`` (m,), ``phi`` (n,), ``J`` (n, m), ``H`` (n, m, m), ``M`` (m, m),
    ``M_inv`` (m, m), ``C`` (m, m, m) with ``h_k(Ẋ) = ẊᵀC_kẊ``.
    """

    X: FloatArray
    phi: FloatArray
    J: FloatArray
    H: FloatArray
    M: FloatArray
    M_inv: FloatArray
    C: FloatArray

    def h(self, Xd: FloatArray) -> FloatArray:
        """h(X_k, Ẋ) (m,), N / N·m."""
        return np.einsum("kij,i,j->k", self.C, Xd, Xd)

    def drive_state(
        self, X: FloatArray, Xd: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Φ (n,), J⁺ (n, m) and Φ̇ (n,) at (X, Ẋ), to second order about ``self.X``."""
        dX = X - self.X
        HdX = self.H @ dX
        J = self.J + HdX
        return self.phi + self.J @ dX + 0.5 * HdX @ dX, J, J @ Xd


def mechanism_model(robot: Robot, X: FloatArray, Xd: FloatArray) -> MechanismModel:
    """Evaluate M, h's quadratic form, Φ, J⁺, H at the state (X, Ẋ) (m,) from rpmap's model."""
    m = robot.m
    kin = evaluate_kinematics(robot, X[None], hessians=True)
    if not kin.reachable[0]:
        where = np.round(robot.to_file_units(X), 6).tolist()
        raise PoseError(f"the simulated robot left its workspace at X = {where}")
    pairs = [(i, j) for i in range(m) for j in range(i, m)]
    rows_d = np.zeros((m + len(pairs), m))
    rows_dd = np.zeros_like(rows_d)
    rows_dd[:m] = np.eye(m)
    for r, (i, j) in enumerate(pairs):
        rows_d[m + r, i] += 1.0
        rows_d[m + r, j] += 1.0 if i != j else 0.0
    F = reduced_dynamic_force(robot, np.broadcast_to(X, rows_d.shape), rows_d, rows_dd)
    M = -F[:m].T
    M = 0.5 * (M + M.T)
    h_rows = -F[m:]
    diag = {i: h_rows[r] for r, (i, j) in enumerate(pairs) if i == j}
    C = np.zeros((m, m, m))
    for r, (i, j) in enumerate(pairs):
        if i == j:
            C[:, i, i] = h_rows[r]
        else:
            C[:, i, j] = C[:, j, i] = 0.5 * (h_rows[r] - diag[i] - diag[j])
    eig = np.linalg.eigvalsh(M)
    if not eig[0] > 1e-12 * max(eig[-1], 1e-300):
        raise PoseError(
            "the robot's mass matrix M(X) is singular: give the platform and links masses "
            "and inertias in the robot file (the simulation needs M positive definite)"
        )
    return MechanismModel(
        X=X.copy(),
        phi=kin.phi[0],
        J=kin.jacobian[0],
        H=kin.hessians[0],
        M=M,
        M_inv=np.asarray(np.linalg.inv(M), dtype=np.float64),
        C=C,
    )


# ----------------------------------------------------------------------------------------------
# force distribution: the one adapter


Distribute = Callable[[FloatArray, FloatArray], tuple[FloatArray, bool]]


def make_distributor(
    robot: Robot,
    name: str,
    sign: npt.ArrayLike | None = None,
    T_min: npt.ArrayLike | None = None,
    T_max: npt.ArrayLike | None = None,
) -> Distribute:
    """``distribute(J⁺ (n, m), F_X (m,)) -> (T_a (n,), ok)`` in rpmap's convention J⁺ᵀT_a = F_X.

    ``min-norm``: T_a = J⁺(J⁺ᵀJ⁺)⁻¹F_X. ``anti-backlash``: the QP (4.2.9) with sign vector
    ``sign`` (n,) and bounds T_min ≤ D(s)T_a ≤ T_max, solved by :class:`ForceDistributor` (warm-
    started from the previous period); where the request is infeasible its least-violating forces
    (equilibrium exact) are used and ``ok`` is False.
    """
    if name == "min-norm":

        def min_norm(J: FloatArray, F_X: FloatArray) -> tuple[FloatArray, bool]:
            return min_norm_forces(J, F_X), True

        return min_norm
    if name != "anti-backlash":
        raise PoseError(f"unknown distribution {name!r}; valid: {', '.join(DISTRIBUTIONS)}")
    if sign is None:
        raise PoseError("the anti-backlash distribution needs a sign vector")
    distributor = ForceDistributor(
        robot, [int(v) for v in np.asarray(sign).ravel()], T_min=T_min, T_max=T_max
    )

    def distribute(J: FloatArray, F_X: FloatArray) -> tuple[FloatArray, bool]:
        d = distributor.distribute(F_X, jacobian=J)
        if np.all(np.isfinite(d.T)):
            return d.T, bool(d.ok)
        return min_norm_forces(J, F_X), False

    return distribute


# ----------------------------------------------------------------------------------------------
# the plant


class Plant:
    """Mechanism + drives; state y = [X (m,), Ẋ (m,), θ (n,), θ̇ (n,)] (units: module docstring)."""

    def __init__(self, robot: Robot, drives: DriveParameters) -> None:
        if drives.n != robot.n:
            raise PoseError(f"{drives.n} drive parameter sets for {robot.n} drives")
        self.robot = robot
        self.drives = drives
        self.m, self.n = robot.m, robot.n
        self.rotary = np.array([u == "rad" for u in robot.drive_units])

    def split(self, y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        m, n = self.m, self.n
        return y[:m], y[m : 2 * m], y[2 * m : 2 * m + n], y[2 * m + n :]

    def gears(
        self, model: MechanismModel, y: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, npt.NDArray[np.bool_], FloatArray]:
        """(δ, δ̇, τ, contact, J⁺) at state y, with the period's model."""
        X, Xd, theta, theta_d = self.split(y)
        phi, J, phi_d = model.drive_state(X, Xd)
        i = self.drives.gear_ratio
        delta = theta / i - phi
        delta_d = theta_d / i - phi_d
        tau, contact = gear_torque(delta, delta_d, self.drives)
        return delta, delta_d, tau, contact, J

    def rhs(
        self, model: MechanismModel, y: FloatArray, u: FloatArray, F_e: FloatArray
    ) -> FloatArray:
        """ẏ at state y with motor torques u (n,) and load F_e (m,) held."""
        _, Xd, _, theta_d = self.split(y)
        _, _, tau, _, J = self.gears(model, y)
        Xdd = model.M_inv @ (J.T @ tau + F_e - model.h(Xd))
        theta_dd = (u - tau / self.drives.gear_ratio) / self.drives.motor_inertia
        return np.concatenate([Xd, Xdd, theta_d, theta_dd])

    def energy(self, y: FloatArray) -> float:
        """Mechanical energy (J): exact kinetic energy of the mechanism, motors, gear springs."""
        X, Xd, theta, theta_d = self.split(y)
        kin = evaluate_kinematics(self.robot, X[None], hessians=False)
        phi = self.unwrap(kin.phi[0], theta / self.drives.gear_ratio)
        spring = dead_zone(theta / self.drives.gear_ratio - phi, self.drives.backlash)
        return float(
            kinetic_energy(self.robot, X[None], Xd[None])[0]
            + 0.5 * np.sum(self.drives.motor_inertia * theta_d**2)
            + 0.5 * np.sum(self.drives.stiffness * spring**2)
        )

    def unwrap(self, phi: FloatArray, near: FloatArray) -> FloatArray:
        """Rotary drive angles shifted by multiples of 2π to lie nearest ``near`` (n,)."""
        turns = np.where(self.rotary, np.round((near - phi) / (2 * np.pi)), 0.0)
        return phi + 2 * np.pi * turns


@dataclass(frozen=True)
class ContactEvent:
    """One interval without contact of one drive: times in s (stop = end time if never closed)."""

    drive: int
    start: float
    stop: float


@dataclass(frozen=True)
class _FlankEvent:
    """An event function of ``solve_ivp``: zero where drive ``k``'s gear reaches a flank,
    ``delta_of(t, y)[k] + offset``; ``direction`` is the crossing ``solve_ivp`` reports."""

    delta_of: Callable[[float, FloatArray], FloatArray]
    k: int
    offset: float
    direction: float

    def __call__(self, t: float, y: FloatArray, *args: object) -> float:
        return float(self.delta_of(t, y)[self.k] + self.offset)


def _contact_events(plant: Plant, model_ref: list) -> list:
    """4n event functions (drive k, lost/gained at the upper/lower flank) on the current model."""
    half = 0.5 * plant.drives.backlash
    cache: dict = {}

    def delta_of(t: float, y: FloatArray) -> FloatArray:
        key = (t, y.tobytes())
        if key not in cache:
            cache.clear()
            cache[key] = plant.gears(model_ref[0], y)[0]
        return cache[key]

    events = []
    for k in range(plant.n):
        # (function, direction, kind): upper flank g = δ − b/2, lower flank g = δ + b/2
        for offset, direction, kind in (
            (-half[k], -1.0, "lost"),
            (-half[k], 1.0, "gained"),
            (half[k], 1.0, "lost"),
            (half[k], -1.0, "gained"),
        ):

            events.append((_FlankEvent(delta_of, k, float(offset), direction), k, kind))
    return events


def _rhs(t: float, y: FloatArray, plant: Plant, model: MechanismModel, u, F_e) -> FloatArray:
    return plant.rhs(model, y, u, F_e)


ControlLaw = Callable[[int, float, FloatArray, MechanismModel], tuple[FloatArray, dict]]


@dataclass(frozen=True)
class PlantRun:
    """Samples at the period starts t_k (N,) and the last state; see :func:`run_plant`."""

    t: FloatArray
    y: FloatArray  # (N + 1, 2m + 2n): state at t_k and at the end
    t_end: float
    records: list  # per period: the dict returned by the control law
    u: FloatArray  # (N, n) motor torques held over each period
    delta: FloatArray  # (N + 1, n)
    tau: FloatArray  # (N + 1, n)
    contact: npt.NDArray[np.bool_]  # (N + 1, n)
    phi: FloatArray  # (N + 1, n)
    no_contact: tuple[ContactEvent, ...]
    motor_work: FloatArray  # (n,) ∫ u θ̇ dt, J
    motor_work_abs: FloatArray  # (n,) Σ |u Δθ| over periods, J


def run_plant(
    plant: Plant,
    y0: FloatArray,
    times: FloatArray,
    control: ControlLaw,
    F_e: FloatArray,
    *,
    max_step: float,
    rtol: float = 1e-7,
    atol: float = 1e-10,
) -> PlantRun:
    """Integrate the plant over the periods [times[k], times[k+1]] (one ZOH period each).

    ``control(k, t_k, y_k, model_k) -> (u (n,), record)`` gives the motor torques held over
    period k; ``F_e`` (N, m) the load held over each period (N = len(times) − 1).
    """
    N = len(times) - 1
    m, n = plant.m, plant.n
    Y = np.empty((N + 1, 2 * m + 2 * n))
    U = np.empty((N, n))
    delta = np.empty((N + 1, n))
    tau = np.empty((N + 1, n))
    contact = np.empty((N + 1, n), dtype=bool)
    phi = np.empty((N + 1, n))
    records = []
    y = np.array(y0, dtype=float)
    model_ref: list = [None]
    events = _contact_events(plant, model_ref)
    funcs = [e[0] for e in events]
    work = np.zeros(n)
    work_abs = np.zeros(n)
    lost_since: list[float | None] = [None] * n
    intervals: list[ContactEvent] = []
    i_ratio = plant.drives.gear_ratio
    for k in range(N):
        X, Xd, theta, _ = plant.split(y)
        model = mechanism_model(plant.robot, X, Xd)
        if k:  # continuous drive angles across periods
            model = dataclasses.replace(model, phi=plant.unwrap(model.phi, phi[k - 1]))
        else:
            model = dataclasses.replace(model, phi=plant.unwrap(model.phi, theta / i_ratio))
        model_ref[0] = model
        d, _, t_k, c_k, _ = plant.gears(model, y)
        Y[k], delta[k], tau[k], contact[k], phi[k] = y, d, t_k, c_k, model.phi
        if k == 0:
            lost_since = [None if c_k[j] else float(times[0]) for j in range(n)]
        u, record = control(k, float(times[k]), y, model)
        U[k] = u
        records.append(record)
        sol = solve_ivp(
            _rhs,
            (float(times[k]), float(times[k + 1])),
            y,
            args=(plant, model, u, F_e[k]),
            method="RK45",
            max_step=max_step,
            rtol=rtol,
            atol=atol,
            events=funcs,
        )
        if sol.status < 0:
            raise PoseError(f"integration failed at t = {times[k]:g} s: {sol.message}")
        found = sorted(
            (float(te), idx) for idx, ts in enumerate(sol.t_events) for te in np.atleast_1d(ts)
        )
        for te, idx in found:
            _, j, kind = events[idx]
            if kind == "lost" and lost_since[j] is None:
                lost_since[j] = te
            elif kind == "gained" and lost_since[j] is not None:
                intervals.append(ContactEvent(j, lost_since[j], te))
                lost_since[j] = None
        y_new = sol.y[:, -1]
        d_theta = plant.split(y_new)[2] - theta
        work += u * d_theta
        work_abs += np.abs(u * d_theta)
        y = y_new
    X, Xd, theta, _ = plant.split(y)
    model = mechanism_model(plant.robot, X, Xd)
    model = dataclasses.replace(model, phi=plant.unwrap(model.phi, phi[N - 1] if N else theta))
    d, _, t_k, c_k, _ = plant.gears(model, y)
    Y[N], delta[N], tau[N], contact[N], phi[N] = y, d, t_k, c_k, model.phi
    t_end = float(times[-1])
    for j in range(n):
        start = lost_since[j]
        if start is not None:
            intervals.append(ContactEvent(j, start, t_end))
    intervals.sort(key=lambda e: (e.drive, e.start))
    return PlantRun(
        t=np.asarray(times[:-1], dtype=float),
        y=Y,
        t_end=t_end,
        records=records,
        u=U,
        delta=delta,
        tau=tau,
        contact=contact,
        phi=phi,
        no_contact=tuple(intervals),
        motor_work=work,
        motor_work_abs=work_abs,
    )


# ----------------------------------------------------------------------------------------------
# closed loop


@dataclass(frozen=True)
class SimulationOptions:
    """Controller and integrator settings.

    Attributes
    ----------
    control_period
        Δ, s (zero-order hold of the motor torques; the reference is sampled at this step).
    max_step
        Largest integrator step, s.
    bandwidth
        ω of the task-space PD, rad/s: K_p = ω², K_d = 2ζω.
    damping_ratio
        ζ of the task-space PD.
    start
        Time of the cycle at which the simulation starts (on the reference), s.
    duration
        Simulated time from ``start``, s (None: to the cycle's end).
    """

    control_period: float = 1e-3
    max_step: float = 2.5e-4
    bandwidth: float = 60.0
    damping_ratio: float = 1.0
    start: float = 0.0
    duration: float | None = None

    def __post_init__(self) -> None:
        checks = [
            ("control period", self.control_period, False),
            ("max step", self.max_step, False),
            ("bandwidth", self.bandwidth, False),
            ("damping ratio", self.damping_ratio, True),
            ("start", self.start, True),
        ]
        if self.duration is not None:
            checks.append(("duration", self.duration, False))
        for name, value, zero_ok in checks:
            if not (math.isfinite(value) and (value >= 0 if zero_ok else value > 0)):
                raise PoseError(f"{name} must be {'≥' if zero_ok else '>'} 0, got {value:g}")
        if self.control_period / self.max_step > MAX_SUBSTEPS:
            raise PoseError(
                f"--max-step {self.max_step:g} s: more than {MAX_SUBSTEPS} integrator steps per "
                f"control period ({self.control_period:g} s); give a larger --max-step"
            )


@dataclass(frozen=True)
class SimulationSummary:
    """Figures of one run (units in the names: m, rad, s, J)."""

    rms_error_m: float
    max_error_m: float
    rms_error_rad: float
    max_error_rad: float
    lost_contacts: npt.NDArray[np.int64]  # (n,)
    time_without_contact: FloatArray  # (n,) s
    motor_energy: float  # ∫ Σ u θ̇ dt, J
    motor_energy_abs: float  # Σ |u Δθ|, J
    distribution_failures: int  # periods where the QP gave no verified solution

    def as_dict(self) -> dict:
        """Plain-Python figures (for JSON and HDF5 attributes)."""
        return {k: np.asarray(v).tolist() for k, v in dataclasses.asdict(self).items()}


@dataclass(frozen=True)
class SimulationResult:
    """Per-sample arrays (N samples at the control instants; m coordinates, n drives).

    Attributes
    ----------
    t
        (N,) s.
    X, X_d, error
        (N, m): pose, desired pose, X_d − X (m, rad).
    phi, theta
        (N, n): drive coordinates (rad or m), motor coordinates (motor units).
    delta
        (N, n): gear deflection θ/i − φ (rad or m).
    contact
        (N, n) bool: a flank in contact at the sample.
    tau_cmd, tau
        (N, n): output torque commanded (the distribution's τ_c) and transmitted (N·m or N).
    u
        (N, n): motor torque command held over the period (N·m or N at the motor).
    no_contact
        Every interval without contact.
    sign
        (n,) the rpmap sign vector of T_a = −τ used by the anti-backlash distribution (or None).
    """

    t: FloatArray
    X: FloatArray
    X_d: FloatArray
    error: FloatArray
    phi: FloatArray
    theta: FloatArray
    delta: FloatArray
    contact: npt.NDArray[np.bool_]
    tau_cmd: FloatArray
    tau: FloatArray
    u: FloatArray
    no_contact: tuple[ContactEvent, ...]
    summary: SimulationSummary
    distribution: str
    sign: npt.NDArray[np.int8] | None
    drives: DriveParameters
    options: SimulationOptions


def reference_samples(
    cycle: CycleDescription | CycleSamples,
    control_period: float,
    start: float = 0.0,
    duration: float | None = None,
) -> CycleSamples:
    """The desired motion at the control instants 0, Δ, 2Δ, …, the part from ``start`` (s) over
    ``duration`` (s; None: to the end).

    A YAML cycle is sampled exactly; a sampled (CSV) cycle is interpolated linearly.
    """
    span = cycle.duration if isinstance(cycle, CycleDescription) else cycle.t[-1] - cycle.t[0]
    if span / control_period > MAX_SAMPLES:  # before the control instants are allocated
        raise PoseError(
            f"--control-period {control_period:g} s gives {span / control_period:.3g} control "
            f"steps over the {span:g} s cycle, more than {MAX_SAMPLES}; give a larger one"
        )
    if isinstance(cycle, CycleDescription):
        if cycle.circle_points is not None:
            raise PoseError(
                "a simulation needs a timed cycle (segments), not a quasi-static circle"
            )
        samples = sample_cycle(dataclasses.replace(cycle, time_step=control_period))
    else:
        if cycle.quasi_static:
            raise PoseError(
                "a simulation needs a timed cycle with velocities, not a quasi-static one"
            )
        t = np.arange(cycle.t[0], cycle.t[-1] + 0.5 * control_period, control_period)
        t = t[t <= cycle.t[-1]]

        def interp(a: FloatArray) -> FloatArray:
            return np.stack([np.interp(t, cycle.t, a[:, j]) for j in range(a.shape[1])], axis=1)

        samples = CycleSamples(
            t=t,
            X=interp(cycle.X),
            Xd=interp(cycle.Xd),
            Xdd=interp(cycle.Xdd),
            F_e=interp(cycle.F_e),
            segment=np.zeros(len(t), dtype=np.int64),
            coordinates=cycle.coordinates,
            quasi_static=False,
        )
    t0 = samples.t[0] + start
    t1 = math.inf if duration is None else t0 + duration
    tol = 1e-9 * control_period
    keep = (samples.t >= t0 - tol) & (samples.t <= t1 + tol)
    if not np.all(keep):
        samples = CycleSamples(
            t=samples.t[keep],
            X=samples.X[keep],
            Xd=samples.Xd[keep],
            Xdd=samples.Xdd[keep],
            F_e=samples.F_e[keep],
            segment=samples.segment[keep],
            coordinates=samples.coordinates,
            quasi_static=False,
        )
    if len(samples.t) < 2:
        raise PoseError("the simulated time is shorter than one control period")
    return samples


def simulate(
    robot: Robot,
    cycle: CycleDescription | CycleSamples,
    distribute: Distribute,
    *,
    drives: DriveParameters | None = None,
    options: SimulationOptions = SimulationOptions(),  # noqa: B008 - frozen, immutable
    distribution: str = "",
    sign: npt.ArrayLike | None = None,
) -> SimulationResult:
    """Simulate ``robot`` following ``cycle`` under computed-torque control (module docstring).

    Parameters
    ----------
    distribute
        From :func:`make_distributor`: J⁺ (n, m), F_X (m,) → T_a (n,), rpmap's convention.
    drives
        Default: :func:`drive_parameters` of the robot.
    distribution, sign
        Recorded in the result only (names of what ``distribute`` does).
    """
    drives = drive_parameters(robot) if drives is None else drives
    if tuple(getattr(cycle, "coordinates", ())) != tuple(robot.coordinates):
        raise PoseError(
            f"cycle coordinates {', '.join(cycle.coordinates)} do not match the robot's "
            f"{', '.join(robot.coordinates)}"
        )
    ref = reference_samples(cycle, options.control_period, options.start, options.duration)
    plant = Plant(robot, drives)
    m, n = robot.m, robot.n
    Kp = options.bandwidth**2
    Kd = 2 * options.damping_ratio * options.bandwidth
    i, J_m = drives.gear_ratio, drives.motor_inertia

    def command(
        k: int, y: FloatArray, model: MechanismModel
    ) -> tuple[FloatArray, FloatArray, bool, FloatArray]:
        """(u, τ_c, ok, a) at the state y and reference sample k."""
        X, Xd = y[:m], y[m : 2 * m]
        a = ref.Xdd[k] + Kd * (ref.Xd[k] - Xd) + Kp * (ref.X[k] - X)
        F_phys = model.M @ a + model.h(Xd) - ref.F_e[k]
        T_a, ok = distribute(model.J, -F_phys)
        tau_c = -T_a
        phi_dd = model.J @ a + np.einsum("kij,i,j->k", model.H, Xd, Xd)
        return tau_c / i + J_m * i * phi_dd, tau_c, ok, a

    # initial state: on the reference, every gear loaded with its first commanded torque
    X0, Xd0 = ref.X[0], ref.Xd[0]
    model0 = mechanism_model(robot, X0, Xd0)
    _, tau0, _, _ = command(0, np.concatenate([X0, Xd0, np.zeros(2 * n)]), model0)
    delta0 = tau0 / drives.stiffness + np.sign(tau0) * 0.5 * drives.backlash
    theta0 = i * (model0.phi + delta0)
    theta_d0 = i * (model0.J @ Xd0)
    y0 = np.concatenate([X0, Xd0, theta0, theta_d0])

    def control(k: int, t_k: float, y: FloatArray, model: MechanismModel):
        u, tau_c, ok, _ = command(k, y, model)
        return u, {"tau_cmd": tau_c, "ok": ok}

    run = run_plant(plant, y0, ref.t, control, ref.F_e, max_step=options.max_step)
    N = len(ref.t) - 1
    Y = run.y[:N]
    X = Y[:, :m]
    error = ref.X[:N] - X
    angular = np.array(robot.angular)
    lin_err = np.linalg.norm(error[:, ~angular], axis=1)
    ang_err = np.linalg.norm(error[:, angular], axis=1) if angular.any() else np.zeros(N)
    lost = np.zeros(n, dtype=np.int64)
    without = np.zeros(n)
    initially_lost = ~run.contact[0]
    for e in run.no_contact:
        if not (initially_lost[e.drive] and e.start == ref.t[0]):
            lost[e.drive] += 1
        without[e.drive] += e.stop - e.start
    summary = SimulationSummary(
        rms_error_m=float(np.sqrt(np.mean(lin_err**2))),
        max_error_m=float(np.max(lin_err)),
        rms_error_rad=float(np.sqrt(np.mean(ang_err**2))),
        max_error_rad=float(np.max(ang_err)),
        lost_contacts=lost,
        time_without_contact=without,
        motor_energy=float(np.sum(run.motor_work)),
        motor_energy_abs=float(np.sum(run.motor_work_abs)),
        distribution_failures=int(sum(not r["ok"] for r in run.records)),
    )
    return SimulationResult(
        t=run.t,
        X=X,
        X_d=ref.X[:N].copy(),
        error=error,
        phi=run.phi[:N],
        theta=Y[:, 2 * m : 2 * m + n],
        delta=run.delta[:N],
        contact=run.contact[:N],
        tau_cmd=np.array([r["tau_cmd"] for r in run.records]),
        tau=run.tau[:N],
        u=run.u,
        no_contact=run.no_contact,
        summary=summary,
        distribution=distribution,
        sign=None if sign is None else np.asarray(sign, dtype=np.int8),
        drives=drives,
        options=options,
    )


def cycle_sign_vector(
    robot: Robot,
    cycle: CycleSamples,
    T_min: npt.ArrayLike | None = None,
    T_max: npt.ArrayLike | None = None,
) -> npt.NDArray[np.int8]:
    """The sign vector (n,) of rpmap's search that serves the whole cycle (with its dynamics).

    Raises PoseError when no single sign vector serves the cycle.
    """

    result = compute_trajectory(robot, cycle, T_min=T_min, T_max=T_max)
    if result.search.chosen is None:
        raise PoseError(
            "no single sign vector serves this cycle (see rpmap trajectory): the anti-backlash "
            "distribution needs one; give --sign or use --distribution min-norm"
        )
    return sign_vector(result.search.chosen, robot.n)


def result_arrays(robot: Robot, result: SimulationResult) -> tuple[dict, dict]:
    """Arrays of ``result`` in file units (poses m/deg, rotary drive angles deg) and their units.

    Returns ``(arrays, units)``: name → array, name → unit (one per column, comma-separated).
    """
    ang = np.array(robot.angular)
    rot = np.array([u == "rad" for u in robot.drive_units])

    def per(units) -> str:
        return ", ".join(units)

    def drive_deg(a: FloatArray) -> FloatArray:
        out = np.array(a, dtype=float, copy=True)
        out[:, rot] = np.degrees(out[:, rot])
        return out

    X_units = per("deg" if a else "m" for a in ang)
    drive_units = per("deg" if r else "m" for r in rot)
    force = per(robot.force_units)
    arrays = {
        "t": result.t,
        "X": robot.to_file_units(result.X),
        "X_d": robot.to_file_units(result.X_d),
        "error": robot.to_file_units(result.error),
        "phi": drive_deg(result.phi),
        "theta": drive_deg(result.theta),
        "delta": drive_deg(result.delta),
        "contact": result.contact,
        "tau_cmd": result.tau_cmd,
        "tau": result.tau,
        "u": result.u,
        "no_contact/drive": np.array([e.drive for e in result.no_contact], dtype=np.int64),
        "no_contact/start": np.array([e.start for e in result.no_contact], dtype=float),
        "no_contact/stop": np.array([e.stop for e in result.no_contact], dtype=float),
    }
    units = {
        "t": "s",
        "X": X_units,
        "X_d": X_units,
        "error": X_units,
        "phi": drive_units,
        "theta": per(("deg" if r else "m") + " (motor)" for r in rot),
        "delta": drive_units,
        "contact": "1",
        "tau_cmd": force,
        "tau": force,
        "u": per(f"{u} (motor)" for u in robot.force_units),
        "no_contact/drive": "1",
        "no_contact/start": "s",
        "no_contact/stop": "s",
    }
    return arrays, units


def result_attributes(result: SimulationResult) -> dict:
    """Settings and summary of ``result`` as plain values (lists, numbers, strings)."""

    d = result.drives
    options = {
        k: (np.asarray(v).tolist() if v is not None else None)
        for k, v in dataclasses.asdict(result.options).items()
    }
    return {
        "distribution": result.distribution,
        "sign": ""
        if result.sign is None
        else sign_string(int(sign_index(result.sign)), len(result.sign)),
        "gear_ratio": d.gear_ratio.tolist(),
        "motor_inertia": d.motor_inertia.tolist(),
        "backlash": d.backlash.tolist(),
        "stiffness": d.stiffness.tolist(),
        "damping": d.damping.tolist(),
        "options": options,
        "summary": result.summary.as_dict(),
    }


def _play(backlash: float, unit: str) -> str:
    return f"{math.degrees(backlash):.3g} deg" if unit == "rad" else f"{1e3 * backlash:.3g} mm"


def describe_result(robot: Robot, result: SimulationResult) -> list[str]:
    """The summary of ``result`` as lines of text (what ``rpmap simulate`` prints)."""

    s = result.summary
    span = f"{result.t[0]:g}-{result.t[-1] + result.options.control_period:g} s"
    label = result.distribution
    if result.sign is not None:
        label += f", s = {sign_string(int(sign_index(result.sign)), robot.n)}"
    plays = sorted({_play(b, u) for b, u in zip(result.drives.backlash, robot.drive_units)})
    error = f"tracking error: rms {s.rms_error_m:.3g} m, max {s.max_error_m:.3g} m"
    if any(robot.angular):
        error += f"; rms {s.rms_error_rad:.3g} rad, max {s.max_error_rad:.3g} rad"
    peak = np.max(np.abs(result.tau), axis=0)
    lines = [
        f"{span}, {label}, backlash {' / '.join(plays)}",
        error,
        "lost contacts per drive: " + ", ".join(str(int(v)) for v in s.lost_contacts),
        "time without contact per drive: "
        + ", ".join(f"{v:.3g}" for v in s.time_without_contact)
        + " s",
        "peak |tau| per drive: "
        + ", ".join(f"{v:.3g} {u}" for v, u in zip(peak, robot.force_units, strict=True)),
        f"motor energy: {s.motor_energy:.4g} J (sum of |work| {s.motor_energy_abs:.4g} J)",
    ]
    if s.distribution_failures:
        lines.append(
            f"QP without a verified solution (min-norm used) at {s.distribution_failures} periods"
        )
    return lines
