"""Cable legs and fixed drive signs, against facts no rpmap code produced: the tension of a hanging
mass, force closure of a point held by cables or by push-only struts (the convex hull of the exit
points, scipy's Delaunay), a suspended robot that cannot be wrench-closed but carries its weight,
brute-force sign enumeration, a second QP solver for the tension distribution, a CASPR model
against the same robot written by hand; the solver engines' skipping of the sign vectors fixed
signs exclude against the same engines solving every test; fixed signs in files and figures."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from scipy.linalg import null_space
from scipy.spatial import Delaunay

from rpmap.cli import main
from rpmap.io.areas import read_map
from rpmap.io.capacity import read_capacity
from rpmap.kinematics import evaluate_kinematics
from rpmap.robot import load_robot, load_robot_text
from rpmap.signs import admissible_indices, admissible_mask, sign_matrix
from rpmap.stiffness.matrices import passive_stiffness
from tests.conftest import ROBOTS, ROOT

G = 9.81


def invoke(args):
    result = CliRunner().invoke(main, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result


def cable_robot(bases, workspace: dict, extra: str = "", platform: str | None = None) -> str:
    dim = len(bases[0])
    kind = platform or ("point2d" if dim == 2 else "point3d")
    legs = "".join(f"  - {{kind: cable, base: {list(map(float, b))}{extra}}}\n" for b in bases)
    grid = "".join(f"  {k}: {v}\n" for k, v in workspace.items())
    return f"platform: {{kind: {kind}}}\ndrives: {{T_min: 1.0, T_max: 1000}}\nlegs:\n{legs}workspace:\n{grid}"


# --- sign convention ---------------------------------------------------------------------------


def test_hanging_mass_pulls_with_positive_tension():
    # one cable straight above a point mass of 2 kg, two more to keep the robot redundant: at the
    # pose below the first exit point, gravity F_e = (0, 0, −m g) is balanced by T = (m g, 0, 0)
    # with the two others slack — the first row of J⁺ is (0, 0, −1)
    text = cable_robot(
        [[0, 0, 2], [3, 0, 2], [0, 3, 2], [-3, -3, 2]],
        {"x": [0, 0, 1], "y": [0, 0, 1], "z": [0, 0, 1]},
    )
    robot = load_robot_text(text)
    kin = evaluate_kinematics(robot, np.zeros((1, 3)))
    J = kin.jacobian[0]
    np.testing.assert_allclose(J[0], [0, 0, -1], atol=1e-15)
    T = np.array([2 * G, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(J.T @ T, [0, 0, -2 * G], atol=1e-12)
    assert robot.fixed_signs.tolist() == [1, 1, 1, 1]


def test_cable_refuses_a_pushing_sign(tmp_path):
    text = cable_robot([[0, 0], [1, 0], [0, 1]], {"x": [0.2, 0.3, 2], "y": [0.2, 0.3, 2]})
    path = tmp_path / "r.yaml"
    path.write_text(text.replace("base: [0.0, 0.0]}", "base: [0.0, 0.0], sign: -1}"))
    result = CliRunner().invoke(main, ["robot", "check", str(path)])
    assert result.exit_code == 2
    assert "legs[0].sign: a cable can only pull" in result.output


# --- admissible sign vectors --------------------------------------------------------------------


@pytest.mark.parametrize("fixed", [[0, 0, 0], [1, 0, 0], [0, -1, 1], [1, 1, 1], [-1, 0, -1, 0]])
def test_admissible_sign_vectors_by_brute_force(fixed):
    fixed = np.array(fixed)
    S = sign_matrix(len(fixed))
    expected = [k for k, s in enumerate(S) if all(f == 0 or f == x for f, x in zip(fixed, s))]
    assert admissible_indices(fixed).tolist() == expected
    assert admissible_mask(fixed).sum() == 2 ** int(np.sum(fixed == 0))


def test_fixed_sign_of_a_rigid_leg_masks_the_map(tmp_path):
    # the same planar robot with and without `sign: -1` on its first drive: the fixed map is the
    # free map restricted to the sign vectors with drive 1 '-'
    free = (ROBOTS / "planar_4rr.yaml").read_text()
    fixed = free.replace("kind: rotary,", "kind: rotary, sign: -1,", 1)
    assert fixed != free
    paths = []
    for name, text in (("free", free), ("fixed", fixed)):
        robot_path = tmp_path / f"{name}.yaml"
        robot_path.write_text(text)
        out = tmp_path / f"{name}.h5"
        invoke(["areas", robot_path, "--grid", "x=0:0.5:11", "--grid", "y=0:0.5:11", "-q", "-o", out])
        paths.append(out)
    a, b = read_map(paths[0]), read_map(paths[1])
    allowed = admissible_mask([-1, 0, 0, 0])
    assert b.attrs["fixed_signs"].tolist() == [-1, 0, 0, 0]
    assert a.attrs["fixed_signs"].tolist() == [0, 0, 0, 0]
    for k in range(16):
        np.testing.assert_array_equal(b.good(k), a.good(k) & allowed[k])
    assert any(a.good(k).any() for k in range(16) if allowed[k])


# --- force closure: the convex hull of the exit points ----------------------------------------


def hull_distance(points: np.ndarray, hull: Delaunay) -> np.ndarray:
    """Distance of points (P, d) to the boundary of the hull, by its facet equations."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(hull.points).equations  # a·x + b ≤ 0 inside, |a| = 1
    return np.min(np.abs(points @ eq[:, :-1].T + eq[:, -1]), axis=1)


#: The point's legs and their fixed sign: cables (pull only, +1 by nature: the all-pull vector
#: '++…+', index 0) and struts, rigid telescopic legs given ``sign: -1`` (push only: the all-push
#: vector '--…-', index 2**n − 1). Pushing along −u_i spans what pulling along u_i spans, negated:
#: the same force closure, the same hull.
HULL_LEGS = {"cables": ("kind: cable", 1), "struts": ("kind: telescopic, sign: -1", -1)}


@pytest.mark.parametrize("legs", list(HULL_LEGS))
@pytest.mark.parametrize("dim,n,seed", [(2, 3, 1), (2, 5, 2), (3, 4, 3), (3, 6, 4)])
def test_all_pull_or_all_push_is_good_exactly_inside_the_hull(tmp_path, dim, n, seed, legs):
    rng = np.random.default_rng(seed)
    bases = rng.uniform(-1, 1, size=(n, dim))
    count = 21 if dim == 2 else 9
    axes = {c: [-1.0, 1.0, count] for c in "xyz"[:dim]}
    path = tmp_path / f"{legs}.yaml"
    kind, sign = HULL_LEGS[legs]
    path.write_text(cable_robot(bases.round(6), axes).replace("kind: cable", kind))
    out = tmp_path / f"{legs}.h5"
    result = invoke(["areas", path, "-q", "-o", out])
    assert "admissible sign vectors: 1" in result.output
    mf = read_map(out)
    the_one = 0 if sign > 0 else 2**n - 1  # all '+' (pull) or all '-' (push)
    assert mf.attrs["fixed_signs"].tolist() == [sign] * n
    poses = mf.poses_file_units()
    good = mf.good(the_one).reshape(-1)
    tested = (mf.reachable & ~mf.singular).reshape(-1)
    hull = Delaunay(np.round(bases, 6))
    inside = hull.find_simplex(poses) >= 0
    clear = hull_distance(poses, hull) > 1e-3
    compare = clear & tested
    assert compare.sum() > 0.5 * len(poses)
    np.testing.assert_array_equal(good[compare], inside[compare])
    assert inside[compare].any() and (~inside[compare]).any()
    for k in range(2**n):  # no other sign vector is admissible
        assert k == the_one or not mf.good(k).any()


# --- a suspended robot: no wrench closure, but it carries its weight ---------------------------


def test_cogiro_has_no_wrench_closure_but_a_static_workspace(tmp_path):
    robot_path = ROBOTS / "cogiro.yaml"
    grid = ["--grid", "x=-6:6:7", "--grid", "y=-4:4:5", "--grid", "z=1:4:4"]
    out = tmp_path / "cogiro.h5"
    result = invoke(["areas", robot_path, *grid, "-q", "-o", out])
    assert "sign vectors with a good pose: 0 of 1 admissible" in result.output
    mf = read_map(out)
    assert not any(mf.good(k).any() for k in range(mf.n_signs))

    robot = load_robot(robot_path)
    weight = robot.platform_body.mass * G
    com = robot.platform_body.com
    load = [0, 0, -weight, -com[1] * weight, com[0] * weight, 0]  # at zero orientation
    cap = tmp_path / "cogiro.cap.h5"
    invoke(["capacity", robot_path, *grid, "--load", ",".join(f"{v:.6g}" for v in load),
            "-q", "-o", cap])  # fmt: skip
    cf = read_capacity(cap)
    margin = np.stack([cf.margin(k).reshape(-1) for k in range(8)], -1)  # a few of the 256
    assert np.isnan(margin[:, 1:]).all()  # only the all-pull sign vector is evaluated
    held = margin[:, 0] >= 0
    assert 0.3 < held.mean() < 1.0  # it carries its weight over a region, not everywhere
    # independent check at the poses: a tension vector 100 ≤ T ≤ 5000 N with J⁺ᵀT = F_e exists
    # exactly where the margin is ≥ 0 (HiGHS LP, by scipy)
    from scipy.optimize import linprog

    poses = robot.from_file_units(read_map(out).poses_file_units())
    kin = evaluate_kinematics(robot, poses, hessians=False)
    # by construction: every anchor is below every exit point (z ≤ 4 m), each cable pulls the
    # platform up (∂L/∂z < 0), so positive tensions make no downward force: no wrench closure
    assert (kin.jacobian[:, :, 2] < 0).all()
    for p in range(len(poses)):
        if abs(margin[p, 0]) < 1.0:
            continue
        res = linprog(np.zeros(8), A_eq=kin.jacobian[p].T, b_eq=load,
                      bounds=[(100, 5000)] * 8, method="highs")  # fmt: skip
        assert (res.status == 0) == held[p]


# --- tension distribution along a path ----------------------------------------------------------


def test_tension_distribution_against_an_independent_qp(tmp_path):
    robot_path = ROBOTS / "planar_cable4.yaml"
    cycle = tmp_path / "line.yaml"
    cycle.write_text(
        "circle:\n  center: {x: 1.0, y: 0.75}\n  radius: 0.3\n  points: 12\n"
        "load: {constant: [0.0, -19.62, 0.0]}\n"
    )
    out = tmp_path / "traj.h5"
    result = CliRunner().invoke(main, ["trajectory", str(robot_path), str(cycle), "-o", str(out)])
    assert result.exit_code == 0, result.output
    assert "chosen: ++++" in result.output
    import h5py

    with h5py.File(out, "r") as f:
        T = np.asarray(f["T_a"][()])
        X = np.asarray(f["X"][()])
        assert f.attrs["fixed_signs"].tolist() == [1, 1, 1, 1]
    robot = load_robot(robot_path)
    kin = evaluate_kinematics(robot, robot.from_file_units(X), hessians=False)
    F = np.array([0.0, -19.62, 0.0])
    for p in range(len(X)):
        # r = n − m = 1: T = T_p + z N over the interval of z the bounds 1 ≤ T ≤ 500 N leave;
        # the least-norm T is the projection of z* = −N·T_p onto that interval
        J = kin.jacobian[p]
        T_p = np.linalg.lstsq(J.T, F, rcond=None)[0]
        N = null_space(J.T)[:, 0]
        lo, hi = (1.0 - T_p) / N, (500.0 - T_p) / N
        z_lo, z_hi = np.max(np.minimum(lo, hi)), np.min(np.maximum(lo, hi))
        assert z_lo <= z_hi
        ref = T_p + np.clip(-N @ T_p, z_lo, z_hi) * N
        assert np.all(T[p] > 0)
        np.testing.assert_allclose(T[p], ref, rtol=1e-6, atol=1e-6)


def _least_norm_in_box(J, F, lo, hi):
    """min |T| with J T' = F and lo <= T <= hi for r = n - m = 2, by brute force (no solver):
    T = T_p + N z with N an orthonormal null basis, so |T|^2 = |T_p|^2 + |z|^2 and z* is the point
    of the polygon {z : lo <= T_p + N z <= hi} nearest the origin: the origin itself, its
    projection onto one of the 2n edge lines, or a vertex of two of them."""
    T_p = np.linalg.lstsq(J.T, F, rcond=None)[0]
    N = null_space(J.T)
    assert N.shape[1] == 2
    A = np.vstack([N, -N])  # A z <= b
    b = np.concatenate([hi - T_p, T_p - lo])
    candidates = [np.zeros(2)]
    for i in range(len(A)):
        a = A[i]
        candidates.append(a * b[i] / (a @ a))
        for j in range(i + 1, len(A)):
            M = np.array([A[i], A[j]])
            if abs(np.linalg.det(M)) > 1e-12:
                candidates.append(np.linalg.solve(M, [b[i], b[j]]))
    scale = max(1.0, float(np.max(np.abs(hi))))
    feasible = [z for z in candidates if np.all(A @ z <= b + 1e-9 * scale)]
    assert feasible
    z = min(feasible, key=lambda z: z @ z)
    return T_p + N @ z


def test_tension_distribution_of_a_spatial_cable_robot_against_brute_force(tmp_path):
    """cubic_spatial (8 cables, 6 DOF, r = 2) along a line with the platform's own dynamics: the
    drive forces of `rpmap trajectory` against the least-norm tensions found by enumerating the
    candidate optima of the 2-D problem (no QP solver, no rpmap code but the kinematics)."""
    robot_path = ROBOTS / "cubic_spatial.yaml"
    cycle = tmp_path / "line.yaml"
    cycle.write_text(
        "time_step: 0.02\n"
        "start: {x: 0.33, y: 0.44, z: 0.47, roll_deg: 0, pitch_deg: 0, yaw_deg: 0}\n"
        "load: {constant: [0, 0, -9.81, 0, 0, 0]}\n"
        "segments:\n  - line: {to: {x: 0.43, z: 0.5, yaw_deg: 5}, profile: constant, speed: 0.1}\n"
    )
    out = tmp_path / "traj.h5"
    result = CliRunner().invoke(main, ["trajectory", str(robot_path), str(cycle), "-o", str(out)])
    assert result.exit_code == 0, result.output
    import h5py

    with h5py.File(out, "r") as f:
        T = np.asarray(f["T_a"][()])
        X = np.asarray(f["X"][()])
        F_X = np.asarray(f["F_X"][()])
    robot = load_robot(robot_path)
    kin = evaluate_kinematics(robot, robot.from_file_units(X), hessians=False)
    lo, hi = np.asarray(robot.T_min, float), np.asarray(robot.T_max, float)
    active = 0
    for p in range(len(X)):
        ref = _least_norm_in_box(kin.jacobian[p], F_X[p], lo, hi)
        np.testing.assert_allclose(T[p], ref, rtol=1e-6, atol=1e-6 * float(np.max(hi)))
        active += int(np.any(np.isclose(ref, lo, rtol=0, atol=1e-9)))
    assert active > 0  # some points have cables at their lower bound: the bounds matter


# --- cable stiffness ---------------------------------------------------------------------------


def test_cable_drive_stiffness_is_EA_over_length():
    text = cable_robot(
        [[0, 0], [2, 0], [1, 2]], {"x": [0.5, 1.5, 3], "y": [0.3, 1.2, 3]}, extra=", EA: 2.0e5"
    )
    robot = load_robot_text(text)
    poses = np.array([[1.0, 0.5], [0.7, 0.9]])
    kin = evaluate_kinematics(robot, poses)
    lengths = np.linalg.norm(poses[:, None, :] - robot.bases[None], axis=-1)
    k = robot.drive_stiffness(kin.phi)
    np.testing.assert_allclose(k, 2.0e5 / lengths)
    u = (poses[:, None, :] - robot.bases[None]) / lengths[..., None]  # cable directions
    expected = np.einsum("pk,pki,pkj->pij", 2.0e5 / lengths, u, u)
    np.testing.assert_allclose(passive_stiffness(kin.jacobian, k), expected, rtol=1e-12)


# --- CASPR import ------------------------------------------------------------------------------

BODIES = """<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE bodies_system SYSTEM "../templates/bodies.dtd">
<bodies_system>
  <links display_range="-1 1 -1 1 -1 1">
    <link_rigid num="1" name="box">
      <joint type="SPATIAL_EULER_XYZ" q_initial="0.1 0.2 0.3 0 0 0"/>
      <physical>
        <mass>2.5</mass>
        <com_location>0.01 0.0 0.02</com_location>
        <end_location>0 0 0</end_location>
        <inertia ref="com">
          <Ixx>0.1</Ixx><Iyy>0.2</Iyy><Izz>0.3</Izz><Ixy>0.01</Ixy><Ixz>0.0</Ixz><Iyz>-0.02</Iyz>
        </inertia>
      </physical>
      <parent><num>0</num><location>0.1 0.0 0.0</location></parent>
    </link_rigid>
  </links>
</bodies_system>
"""

CORNERS = list(itertools.product((-1.0, 1.0), repeat=3))


def cables_xml(cable_model: str = "cable_ideal", extra_attachment: str = "") -> str:
    out = ['<?xml version="1.0"?>', '<cables default_cable_set="main">', '  <cable_set id="main">']
    for i, c in enumerate(CORNERS):
        anchor = " ".join(str(0.1 * v) for v in c)
        base = " ".join(str(v) for v in c)
        out.append(
            f'    <{cable_model} name="c{i}" attachment_reference="joint">'
            f"<properties><force_min>{i + 1}</force_min><force_max>50</force_max></properties>"
            f"<attachments><attachment><link>0</link><location>{base}</location></attachment>"
            f"{extra_attachment}"
            f"<attachment><link>1</link><location>{anchor}</location></attachment></attachments>"
            f"</{cable_model}>"
        )
    out += ["  </cable_set>", '  <cable_set id="other"/>', "</cables>"]
    return "\n".join(out) + "\n"


def hand_written() -> str:
    legs = "".join(
        f"  - {{kind: cable, base: {[v - (0.1 if j == 0 else 0.0) for j, v in enumerate(c)]}, "
        f"anchor: {[0.1 * v for v in c]}, T_min: {i + 1}, T_max: 50}}\n"
        for i, c in enumerate(CORNERS)
    )
    return (
        "platform:\n  kind: spatial\n  mass: 2.5\n  com: [0.01, 0, 0.02]\n"
        "  inertia: [[0.1, 0.01, 0], [0.01, 0.2, -0.02], [0, -0.02, 0.3]]\n"
        f"legs:\n{legs}workspace:\n  x: [-0.2, 0.2, 3]\n  y: [-0.2, 0.2, 3]\n  z: [-0.2, 0.2, 3]\n"
        "  roll_deg: [-10, 10, 2]\n  pitch_deg: [0, 0, 1]\n  yaw_deg: [5, 5, 1]\n"
    )


def write(tmp_path: Path, bodies: str, cables: str) -> tuple[Path, Path]:
    b, c = tmp_path / "m_bodies.xml", tmp_path / "m_cables.xml"
    b.write_text(bodies)
    c.write_text(cables)
    return b, c


def test_caspr_import_gives_the_hand_written_robot(tmp_path):
    b, c = write(tmp_path, BODIES, cables_xml())
    out = tmp_path / "imported.yaml"
    result = invoke(["robot", "import", "caspr", b, c, "-o", out])
    assert "n = 8 cables, m = 6" in result.output
    imported = load_robot(out)
    hand = load_robot_text(hand_written())
    assert imported.name == "m"
    np.testing.assert_allclose(imported.T_min, hand.T_min)
    np.testing.assert_allclose(imported.T_max, hand.T_max)
    assert imported.platform_body.mass == hand.platform_body.mass
    np.testing.assert_allclose(imported.platform_body.com, hand.platform_body.com)
    np.testing.assert_allclose(imported.platform_body.inertia, hand.platform_body.inertia)
    rng = np.random.default_rng(0)
    poses = np.column_stack([rng.uniform(-0.2, 0.2, (20, 3)), rng.uniform(-0.3, 0.3, (20, 3))])
    a = evaluate_kinematics(imported, poses)
    h = evaluate_kinematics(hand, poses)
    np.testing.assert_allclose(a.jacobian, h.jacobian, rtol=1e-13, atol=1e-15)
    # the exit points are CASPR's less the parent location: CASPR's cable lengths at q = X
    q = poses[0]
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("ZYX", q[[5, 4, 3]]).as_matrix()
    platform_origin = np.array([0.1, 0, 0]) + q[:3]
    L = [np.linalg.norm(np.array(cc) - (platform_origin + R @ (0.1 * np.array(cc)))) for cc in CORNERS]
    np.testing.assert_allclose(a.phi[0], L, rtol=1e-12)


@pytest.mark.parametrize(
    "bodies,cables,expected",
    [
        (BODIES.replace("</links>", '<link_rigid num="2" name="arm"/></links>'), None,
         "2 links; only single-rigid-body models import"),
        (None, cables_xml("cable_vsd"), "<cable_vsd 'c0'>: not supported"),
        (None, cables_xml(extra_attachment="<attachment><link>0</link><location>0 0 2</location></attachment>"),
         "attachments on links ['0', '0', '1']"),
        (BODIES.replace("</links>", "</links><operational_spaces/>"), None,
         "<operational_spaces>: not supported"),
        (BODIES.replace('ref="com"', 'ref="joint"'), None, "ref='joint' is not supported"),
        (None, cables_xml().replace('attachment_reference="joint"', 'attachment_reference="com"', 1),
         "attachment_reference='com' is not supported"),
        ('<?xml version="1.0"?>\n<!DOCTYPE b [<!ENTITY x "boom">]>\n<bodies_system>&x;</bodies_system>',
         None, "refused: entity declarations are not accepted"),
        ('<?xml version="1.0"?>\n<!DOCTYPE b [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n'
         "<bodies_system>&x;</bodies_system>", None, "refused: entity declarations"),
    ],
)  # fmt: skip
def test_caspr_import_refuses_with_one_line(tmp_path, bodies, cables, expected):
    b, c = write(tmp_path, bodies or BODIES, cables or cables_xml())
    out = tmp_path / "imported.yaml"
    result = CliRunner().invoke(main, ["robot", "import", "caspr", str(b), str(c), "-o", str(out)])
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    assert expected in lines[0]
    assert not out.exists()


# --- stiffness tasks with fixed signs ----------------------------------------------------------


def test_stiffness_lp_task_honours_fixed_signs():
    from rpmap.stiffness.tasks import STATUS_SOLVED, solve_stiffness_task

    robot = load_robot(ROBOTS / "planar_4rr.yaml")
    rng = np.random.default_rng(5)
    poses = rng.uniform(0.1, 0.4, size=(30, 2))
    kin = evaluate_kinematics(robot, poses)
    F_e = np.array([4.0, 4.0])
    kwargs = dict(k_phi=robot.k_phi, T_max=np.full(4, 10.0))
    free = solve_stiffness_task("max-k11", kin.jacobian, kin.hessian, F_e, **kwargs)
    fixed = np.array([1, 0, -1, 0])
    held = solve_stiffness_task(
        "max-k11", kin.jacobian, kin.hessian, F_e, fixed_signs=fixed, **kwargs
    )
    solved = held.status == STATUS_SOLVED
    assert solved.sum() > 5
    T = held.T[solved]
    assert np.all(T[:, 0] >= -1e-9) and np.all(T[:, 2] <= 1e-9)  # the fixed signs hold
    residual = np.einsum("pkm,pk->pm", kin.jacobian[solved], T) - F_e  # and equilibrium
    assert np.abs(residual).max() < 1e-8
    both = solved & (free.status == STATUS_SOLVED)
    assert np.all(held.objective[both] <= free.objective[both] + 1e-6)  # a smaller feasible set
    # where the free optimum has the fixed signs, it is the optimum with them too
    agree = both & (free.T[:, 0] >= 0) & (free.T[:, 2] <= 0)
    np.testing.assert_allclose(held.objective[agree], free.objective[agree], rtol=1e-7)


def test_stiffness_equality_task_with_a_unique_solution_and_fixed_signs():
    # isotropic on a 4-drive point robot: 4 equations, 4 unknowns — one solution per pose, so
    # with fixed signs it is solved exactly where that solution has them
    from rpmap.stiffness.tasks import STATUS_INFEASIBLE, STATUS_SOLVED, solve_stiffness_task

    robot = load_robot(ROBOTS / "planar_4rr.yaml")
    poses = np.random.default_rng(6).uniform(0.1, 0.4, size=(40, 2))
    kin = evaluate_kinematics(robot, poses)
    args = ("isotropic", kin.jacobian, kin.hessian, np.array([4.0, 4.0]))
    free = solve_stiffness_task(*args, k_phi=robot.k_phi)
    ok = free.status == STATUS_SOLVED
    fixed = np.sign(free.T[np.flatnonzero(ok)[0]]).astype(int) * np.array([1, 0, 1, 0])
    held = solve_stiffness_task(*args, k_phi=robot.k_phi, fixed_signs=fixed)
    agree = ok & np.all((fixed == 0) | (np.sign(free.T) == fixed), axis=1)
    assert agree.any() and (ok & ~agree).any()
    np.testing.assert_array_equal(held.status == STATUS_SOLVED, agree)
    assert np.all(held.status[ok & ~agree] == STATUS_INFEASIBLE)
    np.testing.assert_allclose(held.T[agree], free.T[agree])


def test_trajectory_refuses_a_sign_vector_against_the_fixed_signs(tmp_path):
    cycle = tmp_path / "circle.yaml"
    cycle.write_text(
        "circle:\n  center: {x: 1.0, y: 0.75}\n  radius: 0.2\n  points: 8\n"
        "load: {constant: [0.0, -19.62, 0.0]}\n"
    )
    robot = ROBOTS / "planar_cable4.yaml"
    args = ["trajectory", str(robot), str(cycle), "-o", str(tmp_path / "t.h5"), "--sign", "+++-"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert "disagrees with the fixed drive signs ++++" in result.output


# --- the solver engines skip the sign vectors that fixed signs exclude -----------------------


def fixed_planar_4rr(tmp_path: Path) -> Path:
    """planar_4rr with drive 1 fixed to '-' and drive 3 to '+': 4 of its 16 sign vectors are
    admissible, 4 of its 8 canonical tests are needed."""
    text = (ROBOTS / "planar_4rr.yaml").read_text()
    legs = text.split("  - {kind: rotary,")
    assert len(legs) == 5
    legs[1] = " sign: -1," + legs[1]
    legs[3] = " sign: 1," + legs[3]
    path = tmp_path / "planar_4rr_fixed.yaml"
    path.write_text("  - {kind: rotary,".join(legs))
    assert load_robot(path).fixed_signs.tolist() == [-1, 0, 1, 0]
    return path


class CountSolves:
    """Counts the tests the qp engine's piqp workspace and the lp engine's block LPs solve."""

    def __init__(self, monkeypatch):
        from rpmap.feasibility import lp, qp

        self.qp_tests = self.lp_blocks = 0
        solve_all, solve_block = qp.PiqpWorkspace.solve_all, lp.BlockLP.solve

        def counted_solve_all(workspace, A, signs):
            self.qp_tests += A.shape[0] * signs.shape[0]
            return solve_all(workspace, A, signs)

        def counted_block(block, A, signs):
            self.lp_blocks += 1
            return solve_block(block, A, signs)

        monkeypatch.setattr(qp.PiqpWorkspace, "solve_all", counted_solve_all)
        monkeypatch.setattr(lp.BlockLP, "solve", counted_block)


@pytest.mark.parametrize("engine", ["qp", "lp"])
def test_solver_maps_with_fixed_signs_skip_tests(tmp_path, engine):
    # the oracle: the same engine on the free robot, every test solved, masked afterwards
    fixed_path = fixed_planar_4rr(tmp_path)
    grid = ["--grid", "x=0:0.5:11", "--grid", "y=0:0.5:11", "--engine", engine, "-j", 1, "-q"]
    counts = {}
    for name, robot_path in (("free", ROBOTS / "planar_4rr.yaml"), ("fixed", fixed_path)):
        with pytest.MonkeyPatch.context() as patch:
            counts[name] = CountSolves(patch)
            invoke(["areas", robot_path, *grid, "-o", tmp_path / f"{name}.h5"])
    free, fixed = read_map(tmp_path / "free.h5"), read_map(tmp_path / "fixed.h5")
    allowed = np.packbits(admissible_mask([-1, 0, 1, 0]), bitorder="little")
    np.testing.assert_array_equal(fixed.good_bits, free.good_bits & allowed)
    np.testing.assert_array_equal(fixed.undecided_bits, free.undecided_bits & allowed)
    assert fixed.good_bits.any()
    tested = int(np.count_nonzero(free.reachable & ~free.singular))
    if engine == "qp":  # 4 of the 8 canonical tests per pose in piqp's first pass
        assert counts["free"].qp_tests == 8 * tested
        assert counts["fixed"].qp_tests == 4 * tested
    else:  # n + 2m = 8 columns a test: the 8 tests of a pose are one block LP, still solved
        assert counts["free"].lp_blocks == counts["fixed"].lp_blocks == tested


def cubic_jacobians(count: int) -> tuple[np.ndarray, object]:
    """J⁺ (count, 8, 6) of cubic_spatial at random poses of its workspace box, turned by up to
    15 deg about each axis (some wrench-closed, some not), and its bounds."""
    from rpmap.feasibility import DriveBounds

    robot = load_robot(ROBOTS / "cubic_spatial.yaml")
    rng = np.random.default_rng(7)
    low, high = [0.08, 0.14, 0.17], [0.68, 0.74, 0.77]
    poses = np.column_stack(
        [rng.uniform(low, high, (count, 3)), np.radians(rng.uniform(-15, 15, (count, 3)))]
    )
    kin = evaluate_kinematics(robot, poses, hessians=False)
    assert kin.reachable.all()
    return kin.jacobian, DriveBounds(robot.T_min, robot.T_max)


@pytest.mark.parametrize("engine", ["qp", "lp", "qp-clarabel"])
def test_solver_engines_skip_only_what_the_caller_does_not_read(engine):
    # 8 cables, all fixed '+': 1 of the 256 sign vectors is admissible, 1 of the 128 canonical
    # tests needed; its answers equal the engine's own with every test solved, bit for bit
    from rpmap.feasibility import make_engine

    name, _, solver = engine.partition("-")
    J, bounds = cubic_jacobians(12)
    admissible = admissible_mask(np.ones(8))
    full = make_engine(name, solver or None).test(J, bounds)
    part = make_engine(name, solver or None).test(J, bounds, admissible=admissible)
    part.check()
    np.testing.assert_array_equal(part.good[:, admissible], full.good[:, admissible])
    np.testing.assert_array_equal(part.undecided[:, admissible], full.undecided[:, admissible])
    assert full.good[:, 0].any() and not full.good[:, 0].all()  # both answers occur
    answered = admissible | admissible[::-1]  # s, and −s by the s <=> −s symmetry
    assert not part.good[:, ~answered].any() and not part.undecided[:, ~answered].any()
    first = {"full": full.n_solves - full.n_retries, "part": part.n_solves - part.n_retries}
    if name == "qp":  # one solve per canonical test in the first pass
        assert first == {"full": 12 * 128, "part": 12 * 1}
    else:  # 512 // (8 + 2·6) = 25 tests a block LP: 6 block LPs a pose, 1 needed
        assert first == {"full": 12 * 6, "part": 12 * 1}
    packed = make_engine(name, solver or None).test_bits(J, bounds, admissible=admissible)
    bit0 = lambda bits: (bits[:, 0] & 1) == 1  # noqa: E731
    np.testing.assert_array_equal(bit0(packed[0]), full.good[:, 0] & ~full.undecided[:, 0])
    np.testing.assert_array_equal(bit0(packed[1]), full.undecided[:, 0])


def test_admissible_canonical_by_brute_force():
    from rpmap.signs import admissible_canonical

    for fixed in ([0, 0, 0], [1, 0, 0], [0, -1, 1], [1, 1, 1, 1], [-1, 0, -1, 0, 0]):
        n = len(fixed)
        allowed = admissible_mask(fixed)
        signs = sign_matrix(n)
        expected = [
            any(allowed[j] for j, t in enumerate(signs) if (t == s).all() or (t == -s).all())
            for s in signs[: 2 ** (n - 1)]
        ]
        assert admissible_canonical(allowed).tolist() == expected
        f = int(np.count_nonzero(fixed))
        assert sum(expected) == (2 ** (n - 1) if f == 0 else 2 ** (n - f))


# --- files and figures name the fixed drives -----------------------------------------------------


class CaptureFigure:
    """Replaces a plotting module's save_figure: keeps the figure, writes nothing."""

    def __init__(self, monkeypatch, module):
        self.figure = None

        def keep(fig, path, dpi=120):
            self.figure = fig
            return Path(path)

        monkeypatch.setattr(module, "save_figure", keep)

    def titles(self) -> list[str]:
        texts = [ax.get_title() for ax in self.figure.axes] + [self.figure.get_suptitle()]
        return [t for t in texts if t]


def test_fixed_signs_note():
    from rpmap.plotting import fixed_signs_note

    assert fixed_signs_note({"fixed_signs": np.array([1, 0, -1], dtype=np.int8)}) == (
        " (fixed signs +*-)"
    )
    assert fixed_signs_note({"fixed_signs": np.zeros(3, dtype=np.int8)}) == ""
    assert fixed_signs_note({}) == ""  # files written before fixed signs


def test_trajectory_plot_names_the_fixed_drives(tmp_path, monkeypatch):
    import rpmap.plotting.trajectory as module
    from rpmap.io.trajectory import read_trajectory_file

    cycle = tmp_path / "circle.yaml"
    cycle.write_text(
        "circle:\n  center: {x: 1.0, y: 0.75}\n  radius: 0.2\n  points: 8\n"
        "load: {constant: [0.0, -19.62, 0.0]}\n"
    )
    out = tmp_path / "t.h5"
    invoke(["trajectory", ROBOTS / "planar_cable4.yaml", cycle, "-o", out])
    invoke(["plot", "trajectory", out, "-o", tmp_path / "t.png"])
    assert (tmp_path / "t.png").stat().st_size > 1000
    capture = CaptureFigure(monkeypatch, module)
    module.plot_drive_forces(read_trajectory_file(out), tmp_path / "x.png")
    assert "planar_cable4 (fixed signs ++++): drive forces, s = ++++" in capture.titles()


def test_stiffness_plots_name_the_fixed_drives(tmp_path, monkeypatch):
    import rpmap.plotting.stiffness as module
    from rpmap.io.stiffness import read_stiffness_file

    out = tmp_path / "s.h5"
    invoke(["stiffness", "control", fixed_planar_4rr(tmp_path), "--task", "max-k11",
            "--load", "4,4", "--grid", "x=0.0:0.5:6", "--grid", "y=0.0:0.5:5", "-o", out])  # fmt: skip
    sf = read_stiffness_file(out)
    assert sf.attrs["fixed_signs"].tolist() == [-1, 0, 1, 0]
    invoke(["plot", "stiffness", out, "-o", tmp_path / "s.png"])
    capture = CaptureFigure(monkeypatch, module)
    module.plot_stiffness_map(sf, tmp_path / "x.png")
    title = "planar_4rr (fixed signs -*+*): task max-k11"
    assert any(t.startswith(title) for t in capture.titles())


def test_simulation_file_and_plot_name_the_fixed_drives(tmp_path, monkeypatch):
    import rpmap.plotting.simulation as module
    from rpmap.io.simulation import read_simulation_file

    text = (ROBOTS / "crosshead.yaml").read_text()
    fixed = text.replace("  - kind: rotary\n", "  - kind: rotary\n    sign: -1\n", 1)
    assert fixed != text
    paths = {}
    for name, robot_text in (("free", text), ("fixed", fixed)):
        robot_path = tmp_path / f"{name}.yaml"
        robot_path.write_text(robot_text)
        paths[name] = tmp_path / f"{name}.simulation.h5"
        invoke(["simulate", robot_path, ROOT / "configs" / "crosshead_cycle.yaml", "--sign", "-+-+",
                "--start", 0.9, "--duration", 0.01, "-o", paths[name]])  # fmt: skip
    free, held = read_simulation_file(paths["free"]), read_simulation_file(paths["fixed"])
    assert free.attrs["fixed_signs"].tolist() == [0, 0, 0, 0]
    assert held.attrs["fixed_signs"].tolist() == [-1, 0, 0, 0]
    np.testing.assert_array_equal(held.arrays["tau"], free.arrays["tau"])  # same --sign: same run
    invoke(["plot", "simulation", paths["fixed"], "-o", tmp_path / "s.png"])
    capture = CaptureFigure(monkeypatch, module)
    module.plot_simulation(held, tmp_path / "x.png")
    assert any(t.startswith("crosshead (fixed signs -***): anti-backlash s = -+-+")
               for t in capture.titles())  # fmt: skip
    module.plot_simulation(free, tmp_path / "x.png")
    assert any(t.startswith("crosshead: anti-backlash") for t in capture.titles())


def test_design_file_and_plot_name_the_fixed_drives(tmp_path, monkeypatch):
    import rpmap.plotting.design as module
    from rpmap.design import design_robot, load_design
    from rpmap.io.design import read_design_file

    design = tmp_path / "d.yaml"
    design.write_text(
        "robot:\n  name: toy\n  platform: {kind: point2d}\n  drives: {T_min: 1.0e-6, T_max: 10}\n"
        "  legs:\n    - {kind: telescopic, base: [-1, -1], sign: -1}\n"
        "    - {kind: telescopic, base: [1, -1]}\n"
        '    - {kind: telescopic, base: ["${t}", 2.5]}\n'
        "variables:\n  t: [-1.0, 1.0]\n"
        "workspace:\n  x: [-0.5, 0.5, 5]\n  y: [-0.5, 0.5, 5]\nobjectives: [coverage]\n"
    )
    out = tmp_path / "d.h5"
    design_robot(load_design(design), out, seed=1, maxiter=1, popsize=3)
    df = read_design_file(out)
    assert df.attrs["fixed_signs"].tolist() == [-1, 0, 0]
    capture = CaptureFigure(monkeypatch, module)
    module.plot_design(df, tmp_path / "x.png")
    assert any(t.startswith("toy (fixed signs -**): ") for t in capture.titles())
