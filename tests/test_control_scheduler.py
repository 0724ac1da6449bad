"""The sign scheduler: no chatter on paths that dither across area borders, always a good sign
vector where one exists (checked against the map's bits and the LP engine), deterministic."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import distance_transform_edt

from rpmap.control import SignScheduler
from rpmap.errors import PoseError, ResultFileError
from rpmap.feasibility import DriveBounds, make_engine
from rpmap.io import read_map
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot
from tests.conftest import ROOT

DITHER = 1e-4  # m
CALLS = 40


def load(name: str):
    robot = load_robot(ROOT / "robots" / f"{name}.yaml")
    return robot, read_map(ROOT / "tests" / "maps" / f"{name}.areas.h5")


def good_table(mf, allowed):
    """(*shape, S) bool: the map's good bits of the allowed sign vectors."""
    table = np.stack([mf.good(k) for k in range(mf.n_signs)], axis=-1)
    table[..., ~allowed] = False
    return table


def x_borders(mf, table):
    """(i, j) where grid poses (i, j) and (i + 1, j) both have good sign vectors, not the same."""
    a, b = table[:-1], table[1:]
    hit = (a != b).any(-1) & a.any(-1) & b.any(-1)
    return [tuple(int(v) for v in ij) for ij in np.argwhere(hit)]


@pytest.mark.parametrize("switch_at", ["dwell", "min-force"])
@pytest.mark.parametrize("name", ["planar_4rr", "planar_3rr_of_4rr"])
def test_dithering_across_map_borders_switches_only_for_real_crossings(name, switch_at):
    robot, mf = load(name)
    allowed = np.ones(mf.n_signs, dtype=bool)
    if name == "planar_4rr":
        allowed[[5, 10]] = False  # +-+- and -+-+ are good everywhere: no border without them
    table = good_table(mf, allowed)
    xs, ys = mf.axes[0][1], mf.axes[1][1]
    scheduler = SignScheduler(
        robot, areas=mf, candidates=np.flatnonzero(allowed).tolist(), switch_at=switch_at
    )
    borders = x_borders(mf, table)
    assert len(borders) > 20
    shared_seen = disjoint_seen = 0
    for i, j in borders:
        scheduler.reset()
        middle = np.array([(xs[i] + xs[i + 1]) / 2, ys[j]])
        for t in range(CALLS):
            side = t % 2  # 0: left of the middle (grid pose i), 1: right (i + 1)
            F_X = [1.0 + 0.5 * side, 0.0]  # |F_X| dithers too: a local minimum every 2nd call
            k = scheduler.sign_at(middle + [DITHER * (2 * side - 1), 0.0], F_X)
            assert table[i + side, j, k], "the chosen sign vector is good at the pose"
        if (table[i, j] & table[i + 1, j]).any():
            shared_seen += 1
            assert scheduler.n_switches <= 1  # one sign vector serves both sides: no chatter
        else:
            disjoint_seen += 1  # every step is a real crossing: none serves both sides
            assert scheduler.n_switches == CALLS - 1
    if name == "planar_4rr":
        assert shared_seen > 20
    else:
        assert disjoint_seen > 20  # r = 1: only ±s are good, both change at a border


def exact_good(robot, X, allowed):
    kin = evaluate_kinematics(robot, np.asarray(X)[None], hessians=False)
    result = make_engine("lp").test(kin.jacobian, DriveBounds(robot.T_min, robot.T_max))
    return result.good[0] & allowed


def test_dithering_across_an_exact_border_without_a_map():
    robot, mf = load("planar_4rr")
    allowed = np.ones(16, dtype=bool)
    allowed[[5, 10]] = False
    table = good_table(mf, allowed)
    xs, ys = mf.axes[0][1], mf.axes[1][1]
    scheduler = SignScheduler(robot, candidates=np.flatnonzero(allowed).tolist())
    checked = 0
    pairs = []
    for i, j in x_borders(mf, table):
        a, b = np.array([xs[i], ys[j]]), np.array([xs[i + 1], ys[j]])
        pairs += [(a, b), (b, a)]
    for j, i in x_borders(mf, np.swapaxes(table, 0, 1)):
        a, b = np.array([xs[i], ys[j]]), np.array([xs[i], ys[j + 1]])
        pairs += [(a, b), (b, a)]
    for a, b in pairs:
        if checked == 3:
            break
        scheduler.reset()
        k = scheduler.sign_at(a)
        if exact_good(robot, b, allowed)[k]:
            continue
        lo, hi = 0.0, 1.0  # bisect k's border between a (good) and b (not good)
        for _ in range(40):
            mid = (lo + hi) / 2
            if exact_good(robot, a + mid * (b - a), allowed)[k]:
                lo = mid
            else:
                hi = mid
        border = a + lo * (b - a)
        step = DITHER * (b - a) / np.linalg.norm(b - a)
        sides = [border - step, border + step]
        good = [exact_good(robot, X, allowed) for X in sides]
        scheduler.reset()
        for t in range(20):
            k = scheduler.sign_at(sides[t % 2])
            assert good[t % 2][k]
        if (good[0] & good[1]).any():
            assert scheduler.n_switches <= 1
        checked += 1
    assert checked == 3


def shallow_then_deep():
    """(robot, map, candidates, p, q, k1): k1 is the best sign vector at grid pose p and still
    good at q, where another one is more than 2.2 times deeper (a voluntary switch is due)."""
    robot, mf = load("planar_4rr")
    allowed = np.ones(16, dtype=bool)
    allowed[[5, 10]] = False
    table = good_table(mf, allowed)
    depth = np.stack([distance_transform_edt(table[..., k]) for k in range(16)], axis=-1)
    # a pose p whose best sign k1 is still good but shallow at a pose q where another is deeper
    found = None
    for p in np.argwhere(table.any(-1)):
        k1 = int(np.lexsort((np.arange(16), -mf.coverage, -depth[tuple(p)]))[0])
        shallow = table[..., k1] & (depth.max(-1) > 2.2 * depth[..., k1])
        if shallow.any():
            found = p, np.argwhere(shallow)[0], k1
            break
    p, q, k1 = found
    xs, ys = mf.axes[0][1], mf.axes[1][1]
    candidates = np.flatnonzero(allowed).tolist()
    return robot, mf, candidates, [xs[p[0]], ys[p[1]]], [xs[q[0]], ys[q[1]]], k1


def test_voluntary_switch_after_the_dwell():
    robot, mf, candidates, p, q, k1 = shallow_then_deep()
    dwell = 7
    scheduler = SignScheduler(robot, areas=mf, candidates=candidates, hysteresis=dwell, margin=0.5)
    assert scheduler.sign_at(p) == k1
    seen = [scheduler.sign_at(q) for _ in range(dwell + 3)]
    assert seen[: dwell - 1] == [k1] * (dwell - 1)
    assert seen[dwell - 1] != k1 and len(set(seen[dwell - 1:])) == 1
    assert scheduler.n_switches == 1


@pytest.mark.parametrize("lowest", [3, 10, 15])
def test_min_force_switch_waits_for_the_smallest_load(lowest):
    robot, mf, candidates, p, q, k1 = shallow_then_deep()
    dwell = 7
    calls = 20
    # |F_X| falls to its minimum at call `lowest`, then rises; mixed directions, one norm
    size = 1.0 + np.abs(np.arange(calls) - lowest)
    angle = np.linspace(0.0, 2.0, calls)
    loads = size[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    # oracle: due from call dwell - 1 (as with the dwell rule), then the first call whose |F_X|
    # is not below the previous one's
    expected = next(i for i in range(dwell - 1, calls) if size[i] >= size[i - 1])
    assert expected == max(dwell - 1, lowest + 1)
    runs = {}
    for rule in ("dwell", "min-force"):
        scheduler = SignScheduler(
            robot, areas=mf, candidates=candidates, hysteresis=dwell, switch_at=rule
        )
        assert scheduler.sign_at(p) == k1
        runs[rule] = [scheduler.sign_at(q, F) for F in loads]
        assert scheduler.n_switches == 1
    switched = {rule: seen.index(next(k for k in seen if k != k1)) for rule, seen in runs.items()}
    assert switched == {"dwell": dwell - 1, "min-force": expected}
    assert runs["min-force"][expected:] == runs["dwell"][expected:]  # the same target


def test_deterministic_and_good_on_a_random_walk():
    robot, mf = load("planar_4rr")
    rng = np.random.default_rng(5)
    walk = np.cumsum(rng.normal(scale=0.01, size=(300, 2)), axis=0) + 0.25
    walk = np.clip(walk, -0.1, 0.6)
    runs = []
    for _ in range(2):
        scheduler = SignScheduler(robot, areas=mf)
        runs.append([scheduler.sign_at(X) for X in walk])
    assert runs[0] == runs[1]
    table = good_table(mf, np.ones(16, dtype=bool))
    idx = np.rint((walk + 0.1) / 0.02).astype(int)
    for (i, j), k in zip(idx, runs[0]):
        if table[i, j].any():
            assert table[i, j, k]


def test_no_good_sign_keeps_the_current_one_and_bad_arguments():
    robot, mf = load("planar_4rr")
    scheduler = SignScheduler(robot, areas=mf, candidates=["+-++"])
    reachable_good = mf.good(0b0100)
    i, j = np.argwhere(reachable_good)[0]
    k = scheduler.sign_at([mf.axes[0][1][i], mf.axes[1][1][j]])
    assert k == 0b0100
    i, j = np.argwhere(~reachable_good)[0]
    assert scheduler.sign_at([mf.axes[0][1][i], mf.axes[1][1][j]]) == k
    other, other_map = load("planar_3rr_of_4rr")
    with pytest.raises(ResultFileError):
        SignScheduler(robot, areas=other_map)
    with pytest.raises(PoseError):
        SignScheduler(robot, candidates=[16])
    with pytest.raises(PoseError):
        SignScheduler(robot, margin=1.5)
    with pytest.raises(PoseError):
        SignScheduler(robot, switch_at="soon")
    with pytest.raises(PoseError):
        scheduler.sign_at([0.1, 0.2, 0.3])
