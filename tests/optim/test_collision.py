"""Robot–obstacle distances (5.1.3): analytic primitive pairs, meshes by QP, MuJoCo agreement."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull as ScipyHull

import robots
from wbc.collision import (
    Box,
    Capsule,
    ConvexHull,
    RobotObstacleDistance,
    Sphere,
    point_jacobian,
)


def _one_link_model(shape):
    """A free-flying single link carrying one coal shape."""
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    fid = model.addFrame(pin.Frame("link", jid, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    geom = pin.GeometryModel()
    geom.addGeometryObject(pin.GeometryObject("link_0", jid, fid, pin.SE3.Identity(), shape))
    return model, geom


def _q(pos, rot=None):
    quat = pin.Quaternion(np.eye(3) if rot is None else rot)
    return np.r_[pos, quat.x, quat.y, quat.z, quat.w]


def _segment_segment(p1, q1, p2, q2):
    """Distance between segments [p1,q1], [p2,q2]: samples on one, exact projection on the other.

    The distance is smooth in the sample parameter near its minimum, so 20001
    samples bound the error far below 1e-6.
    """
    s = np.linspace(0, 1, 20001)
    a = p1 + s[:, None] * (q1 - p1)
    d2 = q2 - p2
    t = np.clip(((a - p2) @ d2) / (d2 @ d2), 0, 1)
    b = p2 + t[:, None] * d2
    return np.min(np.linalg.norm(a - b, axis=1))


def _point_box(c, center, R, half):
    local = R.T @ (c - center)
    clamped = np.clip(local, -half, half)
    return np.linalg.norm(local - clamped), center + R @ clamped


ROT = pin.rpy.rpyToMatrix(0.3, -0.2, 0.7)


@pytest.mark.parametrize("backend", ["coal"])
def test_sphere_sphere_box_capsule_analytic(backend):
    r_link = 0.07
    model, geom = _one_link_model(Sphere(r_link).to_coal())
    rod = RobotObstacleDistance(model, geom, backend=backend)
    c = np.array([0.31, -0.12, 0.45])
    q = _q(c)
    # sphere
    rod.set_obstacle("s", Sphere(0.1), pin.SE3(np.eye(3), np.array([0.9, 0.2, 0.1])))
    (res,) = rod.compute(q)
    center = np.array([0.9, 0.2, 0.1])
    expected = np.linalg.norm(c - center) - r_link - 0.1
    assert abs(res.distance - expected) < 1e-6
    u = (center - c) / np.linalg.norm(center - c)
    assert np.linalg.norm(res.point_robot - (c + r_link * u)) < 1e-6
    assert np.linalg.norm(res.point_obstacle - (center - 0.1 * u)) < 1e-6
    # rotated box
    rod.remove_obstacle("s")
    half = np.array([0.05, 0.1, 0.2])
    bc = np.array([0.0, 0.5, 0.3])
    rod.set_obstacle("b", Box(tuple(half)), pin.SE3(ROT, bc))
    (res,) = rod.compute(q)
    dist, closest = _point_box(c, bc, ROT, half)
    assert abs(res.distance - (dist - r_link)) < 1e-6
    assert np.linalg.norm(res.point_obstacle - closest) < 1e-6
    assert res.obstacle == "b"
    # rotated capsule
    rod.remove_obstacle("b")
    cc = np.array([0.6, -0.4, 0.2])
    rod.set_obstacle("c", Capsule(0.03, 0.25), pin.SE3(ROT, cc))
    (res,) = rod.compute(q)
    axis = ROT[:, 2]
    a, b = cc - 0.25 * axis, cc + 0.25 * axis
    t = np.clip((c - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    expected = np.linalg.norm(c - (a + t * (b - a))) - 0.03 - r_link
    assert abs(res.distance - expected) < 1e-6


def test_capsule_capsule_and_box_box_analytic():
    model, geom = _one_link_model(Capsule(0.04, 0.2).to_coal())
    rod = RobotObstacleDistance(model, geom)
    c1 = np.array([0.1, 0.2, 0.3])
    q = _q(c1, ROT)
    c2 = np.array([0.5, 0.0, 0.6])
    R2 = pin.rpy.rpyToMatrix(1.0, 0.4, -0.3)
    rod.set_obstacle("c", Capsule(0.05, 0.15), pin.SE3(R2, c2))
    (res,) = rod.compute(q)
    a1, b1 = c1 - 0.2 * ROT[:, 2], c1 + 0.2 * ROT[:, 2]
    a2, b2 = c2 - 0.15 * R2[:, 2], c2 + 0.15 * R2[:, 2]
    expected = _segment_segment(a1, b1, a2, b2) - 0.09
    assert abs(res.distance - expected) < 1e-6
    assert abs(np.linalg.norm(res.point_robot - res.point_obstacle) - res.distance) < 1e-6

    # axis-aligned boxes separated along x and y: distance is the corner gap
    model, geom = _one_link_model(Box((0.1, 0.1, 0.1)).to_coal())
    rod = RobotObstacleDistance(model, geom)
    rod.set_obstacle("b", Box((0.2, 0.05, 0.3)), pin.SE3(np.eye(3), np.array([0.5, 0.4, 0.0])))
    (res,) = rod.compute(_q(np.zeros(3)))
    gap = np.array([0.5 - 0.2 - 0.1, 0.4 - 0.05 - 0.1, 0.0])
    assert abs(res.distance - np.linalg.norm(gap)) < 1e-6


def test_point_cluster_hull_equals_box():
    rng = np.random.default_rng(1)
    half = np.array([0.1, 0.2, 0.05])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    inner = rng.uniform(-1, 1, size=(300, 3)) * half
    cluster = np.vstack([corners, inner]) + [0.4, 0.1, 0.5]
    model, geom = _one_link_model(Sphere(0.05).to_coal())
    rod = RobotObstacleDistance(model, geom)
    rod.set_obstacle("cluster", ConvexHull(cluster))
    c = np.array([0.0, -0.3, 0.9])
    (res,) = rod.compute(_q(c))
    dist, _ = _point_box(c, np.array([0.4, 0.1, 0.5]), np.eye(3), half)
    assert abs(res.distance - (dist - 0.05)) < 1e-6


def _qp_distance(A1, b1, A2, b2, x0, y0):
    """min ||x - y||² s.t. A1 x <= b1, A2 y <= b2 (two polytopes), by daqp's active set.

    An active-set QP is exact at its optimum whatever the scipy version (SLSQP's line
    search stopped early on scipy 1.17). ``x0``/``y0`` are interior points: the
    polytopes are checked not to be empty.
    """
    import qpsolvers

    assert np.all(A1 @ x0 <= b1) and np.all(A2 @ y0 <= b2)
    H = np.block([[np.eye(3), -np.eye(3)], [-np.eye(3), np.eye(3)]]) * 2.0
    C = np.zeros((A1.shape[0] + A2.shape[0], 6))
    C[: A1.shape[0], :3] = A1
    C[A1.shape[0] :, 3:] = A2
    u = np.r_[b1, b2]
    # a vanishing ridge makes the Hessian definite (x - y is all the cost sees)
    z = qpsolvers.solve_qp(H + 1e-12 * np.eye(6), np.zeros(6), C, u, solver="daqp")
    assert z is not None
    assert np.all(C @ z <= u + 1e-9)
    return np.linalg.norm(z[:3] - z[3:])


@pytest.fixture(scope="module")
def panda():
    return robots.load("panda")


def test_mesh_link_against_polytope_qp(panda):
    """Link meshes are convex hulls: their distance to a box equals a QP between polytopes."""
    rod = RobotObstacleDistance(
        panda.model, panda.collision_model, links=["panda_link4", "panda_hand"]
    )
    half = np.array([0.05, 0.08, 0.2])
    center = np.array([0.55, 0.25, 0.45])
    rod.set_obstacle("box", Box(tuple(half)), pin.SE3(ROT, center))
    q = panda.q0.copy()
    data = panda.model.createData()
    pin.forwardKinematics(panda.model, data, q)
    results = rod.compute(q)
    # box as halfspaces in world
    A2 = np.vstack([ROT.T, -ROT.T])
    b2 = np.r_[half + ROT.T @ center, half - ROT.T @ center]
    for res in results:
        gos = [
            go
            for go in panda.collision_model.geometryObjects
            if panda.model.frames[go.parentFrame].name == res.link
        ]
        verts = []
        for go in gos:
            M = data.oMi[go.parentJoint] * go.placement
            v = np.asarray(go.geometry.vertices())
            verts.append(v @ M.rotation.T + M.translation)
        hull = ScipyHull(np.vstack(verts))
        A1, b1 = hull.equations[:, :3], -hull.equations[:, 3]
        expected = _qp_distance(A1, b1, A2, b2, hull.points.mean(axis=0), center)
        assert abs(res.distance - expected) < 1e-5, (res.link, res.distance, expected)
        # the reported points lie on (or in) their bodies and realise the distance
        assert np.all(A1 @ res.point_robot - b1 < 1e-6)
        assert np.all(A2 @ res.point_obstacle - b2 < 1e-6)
        assert abs(np.linalg.norm(res.point_robot - res.point_obstacle) - res.distance) < 1e-6


def test_mujoco_backend_agrees_with_coal(panda):
    rng = np.random.default_rng(3)
    kw = dict(mj_spec=panda.mj_spec)
    coal_q = RobotObstacleDistance(panda.model, panda.collision_model)
    mj_q = RobotObstacleDistance(panda.model, panda.collision_model, backend="mujoco", **kw)
    obstacles = {
        "ball": (Sphere(0.08), pin.SE3(np.eye(3), np.array([0.5, 0.2, 0.5]))),
        "box": (Box((0.05, 0.1, 0.3)), pin.SE3(ROT, np.array([0.3, -0.4, 0.3]))),
        "bar": (Capsule(0.03, 0.3), pin.SE3(np.eye(3), np.array([-0.3, -0.3, 0.4]))),
        "hull": (ConvexHull(rng.normal(size=(100, 3)) * 0.05 + [0, 0.5, 0.4]), None),
    }
    for name, (shape, pose) in obstacles.items():
        coal_q.set_obstacle(name, shape, pose)
        mj_q.set_obstacle(name, shape, pose)
    lo, hi = panda.position_limits
    for _ in range(3):
        q = panda.q0.copy()
        q[panda.actuated_q] = rng.uniform(lo, hi) * 0.5
        for a, b in zip(coal_q.compute(q), mj_q.compute(q), strict=True):
            assert a.link == b.link and a.obstacle == b.obstacle
            assert abs(a.distance - b.distance) < 1e-5
            assert np.linalg.norm(a.point_robot - b.point_robot) < 1e-3
        # moving the obstacle is seen at once by both
        pose = pin.SE3(np.eye(3), rng.uniform(-0.5, 0.5, 3) + [0.3, 0, 0.5])
        coal_q.move_obstacle("ball", pose)
        mj_q.move_obstacle("ball", pose)


def test_mujoco_backend_agrees_with_coal_on_a_floating_base():
    g1 = robots.load("g1")
    rng = np.random.default_rng(8)
    links = ["left_wrist_yaw_link", "pelvis_contour_link", "torso_link"]
    kw = dict(links=links)
    coal_q = RobotObstacleDistance(g1.model, g1.collision_model, **kw)
    mj_q = RobotObstacleDistance(
        g1.model, g1.collision_model, backend="mujoco", mj_spec=g1.mj_spec, **kw
    )
    for rod in (coal_q, mj_q):
        rod.set_obstacle("ball", Sphere(0.1), pin.SE3(np.eye(3), np.array([0.6, 0.3, 0.9])))
    for _ in range(3):
        q = g1.q0.copy()
        q[:3] += rng.uniform(-0.3, 0.3, 3)
        q[3:7] = pin.Quaternion(pin.exp3(rng.normal(size=3) * 0.5)).coeffs()  # x, y, z, w
        for a, b in zip(coal_q.compute(q), mj_q.compute(q), strict=True):
            assert abs(a.distance - b.distance) < 1e-5, a.link


def test_point_jacobian_matches_finite_differences(panda):
    model = panda.model
    data = model.createData()
    rod = RobotObstacleDistance(model, panda.collision_model, links=["panda_link6"])
    rod.set_obstacle("s", Sphere(0.05), pin.SE3(np.eye(3), np.array([0.6, 0.3, 0.4])))
    q = panda.q0.copy()
    (res,) = rod.compute(q)
    pin.computeJointJacobians(model, data, q)
    J = point_jacobian(model, data, res.joint_id, res.point_robot)
    local = data.oMi[res.joint_id].actInv(res.point_robot)
    eps = 1e-6
    Jfd = np.zeros_like(J)
    for k in range(model.nv):
        dq = np.zeros(model.nv)
        dq[k] = eps
        qp = pin.integrate(model, q, dq)
        pin.forwardKinematics(model, data, qp)
        Jfd[:, k] = (data.oMi[res.joint_id].act(local) - res.point_robot) / eps
    assert np.max(np.abs(J - Jfd)) < 1e-5


def test_bad_input_names_the_field(panda):
    with pytest.raises(ValueError, match="radius"):
        Sphere(-1.0)
    with pytest.raises(ValueError, match="half_extents"):
        Box((0.1, 0.0, 0.1))
    with pytest.raises(ValueError, match="points"):
        ConvexHull(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="links"):
        RobotObstacleDistance(panda.model, panda.collision_model, links=["nope"])
    with pytest.raises(ValueError, match="backend"):
        RobotObstacleDistance(panda.model, panda.collision_model, backend="bullet")
    rod = RobotObstacleDistance(panda.model, panda.collision_model)
    with pytest.raises(ValueError, match="pose"):
        rod.set_obstacle("x", Sphere(0.1), pin.SE3(np.eye(3), np.array([np.nan, 0, 0])))
    with pytest.raises(KeyError, match="unknown obstacle"):
        rod.move_obstacle("x", pin.SE3.Identity())
    with pytest.raises(ValueError, match="q must have shape"):
        rod.compute(np.zeros(3))
