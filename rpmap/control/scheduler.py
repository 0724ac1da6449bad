"""The sign vector to use at each control period (thesis 4.2.22–23 online): :class:`SignScheduler`.

The good sign vectors at a pose X come from an area map (the good bits of X's nearest grid pose,
:mod:`rpmap.io`) or, without a map, from the exact test at X (the nullspace engine on J⁺(X)
with the robot's drive bounds). Switching a sign vector re-opens the backlash of every drive whose
sign changes, so the scheduler keeps the current one as long as it may (hysteresis).

Rule, at every call ``sign_at(X, F_X)``:

1. G = the good sign vectors at X (restricted to ``candidates`` when given).
2. Score of s ∈ G — larger is more robust:

   - with a map: the *depth* of X's nearest grid pose inside the good set of s, in grid steps
     (the Euclidean distance transform of the good mask: the distance to the nearest grid pose
     where s is not good; wrapping axes are not wrapped, which can only understate the depth);
   - without a map: the exact robustness radius ρ of F_X for s at X
     (:func:`rpmap.forces.robustness.robustness_radius`, N / N·m; F_X = 0 when not given): every
     load within ρ of F_X is producible with the signs s and the bounds.

   Ties go to the larger coverage of the map (share of poses where s is good), then to the lower
   sign index. The best of G is the highest score.
3. No current s (first call, after :meth:`reset`) → the best of G.
   Current s not in G → switch at once to the best of G ∩ G_prev, the sign vectors also good at
   the previous call's pose, or to the best of G when that is empty.
   Current s in G → keep it; count the calls in a row where it is *worse* than the best by the
   margin, ``score(current) < (1 − margin) · score(best)`` (an infinite best beats any finite
   score); after ``dwell`` such calls in a row switch to the best (the count restarts on any call
   that is not worse, and on a switch). With ``switch_at="min-force"`` the due switch waits,
   as the trajectory planner places its switches where |F_X| is smallest
   (:func:`rpmap.forces.search.plan_sign_switches`), until |F_X| (Euclidean, of the F_X given)
   stops falling: it happens at the first call, once due, where |F_X| is not below the previous
   call's — one call after a local minimum of |F_X|, which is seen only when |F_X| rises again
   (at once when no F_X is given at this call or the previous one), so the drives whose sign
   changes cross their backlash near the smallest load on the way. Only voluntary switches wait.
4. G empty (no good sign vector at X, or X off the map's reachable poses) → keep the current s;
   with no current s, the signs of the minimum-norm forces ``J⁺(J⁺ᵀJ⁺)⁻¹F_X`` (the thesis's
   candidate set B) when F_X is given and J⁺(X) exists, else the lowest candidate index.

So a path that dithers between two poses X₁, X₂ across the border of the current s's good set
switches at most once when some sign vector is good at both (the forced switch takes one of
those, and it stays good on both sides; a voluntary switch needs ``dwell`` worse calls *in a
row*), and at every crossing only when none is (then every crossing is real: no sign vector
serves both poses). The chosen s is good at X whenever some candidate is. Deterministic: no
randomness, ties broken by index.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt

from rpmap._typing import FloatArray
from rpmap.control.distributor import min_norm_forces
from rpmap.errors import PoseError, ResultFileError
from rpmap.feasibility import DriveBounds, make_engine
from rpmap.forces.map_cycle import nearest_grid_indices
from rpmap.forces.robustness import robustness_radius
from rpmap.io import MapFile, read_map
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot.model import Robot
from rpmap.signs import parse_sign, sign_index, sign_vector

#: Default dwell: calls in a row the current s must be worse than the best before a switch.
DEFAULT_DWELL = 50
#: Default relative margin of "worse": score(current) < (1 − margin) · score(best).
DEFAULT_MARGIN = 0.5
#: When a due voluntary switch happens: at once ("dwell"), or where |F_X| stops falling.
SWITCH_RULES = ("dwell", "min-force")


class SignScheduler:
    """Picks the sign vector at each pose, preferring the current one (see the module docstring).

    Parameters
    ----------
    robot
        The robot (its drive bounds are used for the exact test when there is no map).
    areas
        An area map of this robot (:class:`rpmap.io.MapFile` or the path of one); None: the
        exact test at every pose.
    candidates
        Sign vectors allowed (indices or strings like ``'+-+-'``); None: all 2**n.
    hysteresis
        The dwell: calls in a row the current s must be worse than the best by ``margin``
        before a switch (0: switch to the best as soon as it is better by the margin).
    margin
        Relative margin of "worse", in [0, 1).
    switch_at
        ``"dwell"``: a voluntary switch happens as soon as it is due; ``"min-force"``: once due,
        at the first call where |F_X| is not below the previous call's (near the smallest
        |F_X|; see the module docstring).
    T_min, T_max
        Bounds of the exact test without a map (default the robot's); ignored with a map (its
        bounds are those it was made with).

    Raises
    ------
    ResultFileError
        A map of another robot (drive count, coordinates) or an unreadable one.
    PoseError
        Bad candidates, dwell, margin or switch rule.
    """

    def __init__(
        self,
        robot: Robot,
        *,
        areas: MapFile | str | None = None,
        candidates: Sequence[int | str] | None = None,
        hysteresis: int = DEFAULT_DWELL,
        margin: float = DEFAULT_MARGIN,
        switch_at: str = "dwell",
        T_min: npt.ArrayLike | None = None,
        T_max: npt.ArrayLike | None = None,
    ) -> None:
        n = robot.n
        self.robot = robot
        if isinstance(areas, str):
            areas = read_map(areas)
        if areas is not None:
            names = tuple(name for name, _, _ in areas.axes)
            if areas.n != n or areas.m != robot.m or names != tuple(robot.coordinates):
                raise ResultFileError(
                    f"{areas.path}: map of a robot with n = {areas.n} drives and coordinates "
                    f"{', '.join(names)}, not of {robot.name} (n = {n}, "
                    f"{', '.join(robot.coordinates)})"
                )
        self.areas = areas
        if candidates is None:
            allowed = np.ones(2**n, dtype=bool)
        else:
            allowed = np.zeros(2**n, dtype=bool)
            for c in candidates:
                k = parse_sign(c, n) if isinstance(c, str) else int(c)
                if not 0 <= k < 2**n:
                    raise PoseError(f"candidate sign index {k} out of range [0, {2**n})")
                allowed[k] = True
            if not allowed.any():
                raise PoseError("candidates: give at least one sign vector")
        self._allowed = allowed
        if int(hysteresis) != hysteresis or hysteresis < 0:
            raise PoseError(f"hysteresis (dwell) must be an integer ≥ 0, got {hysteresis!r}")
        if not 0 <= margin < 1:
            raise PoseError(f"margin must be in [0, 1), got {margin!r}")
        if switch_at not in SWITCH_RULES:
            rules = ", ".join(SWITCH_RULES)
            raise PoseError(f"switch_at must be one of {rules}, got {switch_at!r}")
        self.dwell = int(hysteresis)
        self.margin = float(margin)
        self.switch_at = switch_at
        self.bounds = DriveBounds(
            robot.T_min if T_min is None else np.broadcast_to(T_min, (n,)),
            robot.T_max if T_max is None else np.broadcast_to(T_max, (n,)),
        )
        self._engine = make_engine("nullspace") if areas is None else None
        self._depth: dict[int, np.ndarray] = {}
        self.current: int | None = None
        self._worse = 0
        self._previous_good = np.zeros(0, dtype=np.int64)
        self._previous_force: float | None = None
        self.n_switches = 0

    def reset(self) -> None:
        """Forget the current sign vector, the dwell count and the previous |F_X|."""
        self.current = None
        self._worse = 0
        self._previous_good = np.zeros(0, dtype=np.int64)
        self._previous_force = None
        self.n_switches = 0

    def good_at(self, pose: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Sign indices (ascending) good at ``pose`` (m,) among the candidates."""
        good, _ = self._good_and_scores(np.asarray(pose, dtype=np.float64), None)
        return good

    def sign_at(self, pose: npt.ArrayLike, F_X: npt.ArrayLike | None = None) -> int:
        """The sign index to use at ``pose`` (m,) (m, rad) under load ``F_X`` (m,) (N, N·m).

        Stateful: the answer depends on the previous calls (hysteresis; see the module docstring).
        """
        X = np.asarray(pose, dtype=np.float64)
        if X.shape != (self.robot.m,):
            raise PoseError(f"pose must have {self.robot.m} coordinates, got shape {X.shape}")
        F = None if F_X is None else np.asarray(F_X, dtype=np.float64)
        if F is not None and F.shape != (self.robot.m,):
            raise PoseError(f"F_X must have {self.robot.m} entries, got shape {F.shape}")
        good, scores = self._good_and_scores(X, F)
        previous, self._previous_good = self._previous_good, good
        # |F_X| is only looked at by switch_at="min-force"
        force = None if F is None or self.switch_at == "dwell" else float(np.linalg.norm(F))
        previous_force, self._previous_force = self._previous_force, force
        if good.size == 0:
            if self.current is None:
                self.current = self._fallback(X, F)
            self._worse = 0
            return self.current
        tie = self._tie_break(good)
        best = int(good[_best(scores, tie)])
        if self.current is None:
            self.current, self._worse = best, 0
            return best
        where = np.flatnonzero(good == self.current)
        if where.size == 0:  # forced: prefer what was also good at the previous pose
            both = np.isin(good, previous)
            if both.any():
                pick = np.flatnonzero(both)[_best(scores[both], tie[both])]
                best = int(good[pick])
            self._switch(best)
            return best
        mine = scores[int(where[0])]
        top = scores[int(np.flatnonzero(good == best)[0])]
        if best != self.current and _worse(mine, top, self.margin):
            self._worse += 1
            if self._worse >= self.dwell and self._force_allows(force, previous_force):
                self._switch(best)
        else:
            self._worse = 0
        return self.current

    def _force_allows(self, force: float | None, previous: float | None) -> bool:
        """A due voluntary switch may happen now: always for "dwell"; for "min-force" once
        |F_X| is no longer falling (or unknown)."""
        if self.switch_at == "dwell" or force is None or previous is None:
            return True
        return force >= previous

    def _switch(self, k: int) -> None:
        self.current = k
        self._worse = 0
        self.n_switches += 1

    def _tie_break(self, good: np.ndarray) -> np.ndarray:
        if self.areas is None:
            return np.zeros(good.size)
        return self.areas.coverage[good]

    def _fallback(self, X: FloatArray, F: FloatArray | None) -> int:
        n = self.robot.n
        if F is not None:
            kin = evaluate_kinematics(self.robot, X[None], hessians=False)
            if kin.reachable[0]:
                T = min_norm_forces(kin.jacobian[0], F)
                if np.all(np.isfinite(T)):
                    k = int(sign_index(T))
                    if self._allowed[k]:
                        return k
        return int(np.flatnonzero(self._allowed)[0]) if n else 0

    def _good_and_scores(
        self, X: FloatArray, F: FloatArray | None
    ) -> tuple[npt.NDArray[np.int64], FloatArray]:
        if self.areas is not None:
            return self._from_map(self.areas, X)
        engine = self._engine
        assert engine is not None  # made when no map is given
        kin = evaluate_kinematics(self.robot, X[None], hessians=False)
        if not kin.reachable[0]:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        result = engine.test(kin.jacobian, self.bounds)
        good = np.flatnonzero(result.good[0] & self._allowed)
        load = np.zeros(self.robot.m) if F is None else F
        scores = np.empty(good.size)
        for j, k in enumerate(good):
            rho, _ = robustness_radius(
                kin.jacobian, load, sign_vector(int(k), self.robot.n),
                self.bounds.T_min, self.bounds.T_max,
            )
            scores[j] = rho[0]
        return good, scores

    def _from_map(self, mf: MapFile, X: FloatArray) -> tuple[npt.NDArray[np.int64], FloatArray]:
        idx = nearest_grid_indices(mf.axes, mf.wraps, self.robot.to_file_units(X[None]))[0]
        flat = int(np.ravel_multi_index(tuple(idx), mf.shape))
        bits = np.unpackbits(mf.good_bits[flat], bitorder="little")[: mf.n_signs].astype(bool)
        good = np.flatnonzero(bits & self._allowed)
        scores = np.array([self._depth_of(mf, int(k))[tuple(idx)] for k in good], dtype=float)
        return good, scores

    def _depth_of(self, mf: MapFile, k: int) -> np.ndarray:
        """Depth in grid steps of every grid pose in the good set of k (0 outside)."""
        if k not in self._depth:
            self._depth[k] = distance_transform_edt(mf.good(k))
        return self._depth[k]


def _worse(mine: float, top: float, margin: float) -> bool:
    """score ``mine`` is worse than ``top`` by the relative margin."""
    if np.isinf(top) and top > 0:
        return not (np.isinf(mine) and mine > 0)
    return bool(top > 0 and mine < (1.0 - margin) * top)


def _best(scores: FloatArray, tie: FloatArray) -> int:
    """Position of the highest score; ties to the larger ``tie``, then the first (lowest index)."""
    order = np.lexsort((np.arange(scores.size), -tie, -scores))
    return int(order[0])
