"""Robot–obstacle distances with the two closest points per robot link (thesis 5.1.3).

The robot is seen through its pinocchio collision model. Each link (a pinocchio
frame carrying collision geometry) is wrapped as in KCCD: meshes become their
convex hulls, primitives stay primitives. Obstacles are spheres, boxes,
capsules or point clusters wrapped as convex hulls; they can move every cycle.
For every link the query returns the minimum distance over its geometries and
all obstacles, with the closest point on the link (the control point ``p`` of
the potential field 5.1) and on the obstacle (its centre ``p0``).

Two backends compute the same thing: ``"coal"`` (pinocchio's geometry library,
GJK/EPA on the shapes) and ``"mujoco"`` (``mj_geomDistance`` on a copy of the
robot's ``MjSpec`` with the obstacles added as mocap bodies). They agree to
1e-6 m. ``wbc-studio bench rollouts`` times both (case
``distance/panda-10-links-4-obstacles``); coal (pinocchio's ``computeDistances`` on
one geometry model, forward kinematics included) is the faster there, so it is the
default.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import mujoco
import numpy as np
import pinocchio as pin

from .robot_model import point_jacobian

__all__ = [
    "Box",
    "Capsule",
    "ConvexHull",
    "LinkDistance",
    "Obstacle",
    "RobotObstacleDistance",
    "Sphere",
    "add_obstacle_bodies",
    "obstacle_geom_name",
    "point_jacobian",
]


# -- obstacle shapes --------------------------------------------------------------------


@dataclass(frozen=True)
class Sphere:
    """A sphere of ``radius`` (m) centred at the obstacle origin."""

    radius: float

    def __post_init__(self) -> None:
        _check_positive("radius", self.radius)

    def to_coal(self) -> coal.CollisionGeometry:
        """Return the coal shape."""
        return coal.Sphere(float(self.radius))


@dataclass(frozen=True)
class Box:
    """An axis-aligned (in the obstacle frame) box with ``half_extents`` (m, 3)."""

    half_extents: tuple[float, float, float]

    def __post_init__(self) -> None:
        h = np.asarray(self.half_extents, dtype=float)
        if h.shape != (3,) or not np.all(np.isfinite(h)) or np.any(h <= 0):
            raise ValueError(f"half_extents must be 3 positive numbers, got {self.half_extents!r}")

    def to_coal(self) -> coal.CollisionGeometry:
        """Return the coal shape (coal takes full side lengths)."""
        return coal.Box(*(2.0 * np.asarray(self.half_extents, dtype=float)))


@dataclass(frozen=True)
class Capsule:
    """A capsule along the obstacle z axis: ``radius`` and ``half_length`` of the segment (m)."""

    radius: float
    half_length: float

    def __post_init__(self) -> None:
        _check_positive("radius", self.radius)
        _check_positive("half_length", self.half_length)

    def to_coal(self) -> coal.CollisionGeometry:
        """Return the coal shape (coal takes the full segment length)."""
        return coal.Capsule(float(self.radius), 2.0 * float(self.half_length))


@dataclass(frozen=True, eq=False)
class ConvexHull:
    """The convex hull of a point cluster (m, shape (N, 3), N ≥ 4), as a KCCD volume.

    The points are given in the obstacle frame; a sensor cluster in world
    coordinates is used with the identity pose.
    """

    points: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 4:
            raise ValueError(f"points must have shape (N >= 4, 3), got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ValueError("points contain NaN or infinite values")
        object.__setattr__(self, "points", p)

    def to_coal(self) -> coal.CollisionGeometry:
        """Return the coal convex hull (qhull)."""
        return _convex_from_points(self.points)


Shape = Sphere | Box | Capsule | ConvexHull


@dataclass
class Obstacle:
    """A named obstacle: a shape at a pose in the world frame (``pin.SE3``)."""

    name: str
    shape: Shape
    pose: pin.SE3 = field(default_factory=pin.SE3.Identity)


@dataclass(frozen=True)
class LinkDistance:
    """The closest pair between one robot link and all obstacles.

    Attributes:
        link: pinocchio frame name of the link.
        joint_id: pinocchio joint the link moves with (for its Jacobian).
        distance: minimum distance (m); negative when penetrating.
        point_robot: closest point on the link, world frame (m).
        point_obstacle: closest point on the obstacle, world frame (m).
        obstacle: name of the closest obstacle ("" when there is none).
    """

    link: str
    joint_id: int
    distance: float
    point_robot: np.ndarray
    point_obstacle: np.ndarray
    obstacle: str


# -- the query --------------------------------------------------------------------------


class RobotObstacleDistance:
    """Per-link robot–obstacle distances and closest points.

    Args:
        model: pinocchio model of the robot.
        collision_model: its collision geometry (``robot.collision_model``).
        links: pinocchio frame names of the links to check; default every frame
            carrying collision geometry that moves (parent joint ≠ universe).
        backend: ``"coal"`` or ``"mujoco"``.
        mj_spec: the robot's ``MjSpec`` (``robot.mj_spec``), needed for ``"mujoco"``.
        max_distance: beyond this distance (m) MuJoCo reports ``max_distance``;
            the coal backend is exact at any range.

    Raises:
        ValueError: unknown backend, unknown link, or a link without geometry.
    """

    def __init__(
        self,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        links: list[str] | None = None,
        backend: str = "coal",
        mj_spec: mujoco.MjSpec | None = None,
        max_distance: float = 10.0,
    ) -> None:
        if backend not in ("coal", "mujoco"):
            raise ValueError(f"backend must be 'coal' or 'mujoco', got {backend!r}")
        if backend == "mujoco" and mj_spec is None:
            raise ValueError("mj_spec is required for backend 'mujoco'")
        self.model = model
        self.data = model.createData()
        self.backend = backend
        self._free_flyer = (
            model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"
        )
        self.max_distance = float(max_distance)
        by_frame: dict[str, list[pin.GeometryObject]] = {}
        for go in collision_model.geometryObjects:
            if go.parentJoint == 0:
                continue
            by_frame.setdefault(model.frames[go.parentFrame].name, []).append(go)
        if links is None:
            links = list(by_frame)
        for name in links:
            if name not in by_frame:
                raise ValueError(
                    f"links: {name!r} has no moving collision geometry; "
                    f"known: {', '.join(by_frame)}"
                )
        self.links = list(links)
        self._joint = [int(by_frame[n][0].parentJoint) for n in self.links]
        # Per link: (geometry, placement in the parent joint frame, MuJoCo geom name).
        self._geoms: list[list[tuple[coal.CollisionGeometry, pin.SE3, str]]] = []
        for name in self.links:
            self._geoms.append(
                [(_link_shape(go), go.placement, "col_" + go.name) for go in by_frame[name]]
            )
        self._obstacles: dict[str, Obstacle] = {}
        self._mj_spec = mj_spec
        self._mj: tuple[mujoco.MjModel, mujoco.MjData] | None = None
        self._mj_names: tuple[str, ...] = ()
        self._gm: pin.GeometryModel | None = None

    # -- obstacles --------------------------------------------------------------------
    @property
    def obstacles(self) -> dict[str, Obstacle]:
        """The current obstacles by name (read only; use the setters to change them)."""
        return dict(self._obstacles)

    def set_obstacle(self, name: str, shape: Shape, pose: pin.SE3 | None = None) -> None:
        """Add or replace the obstacle ``name``."""
        if not isinstance(shape, Sphere | Box | Capsule | ConvexHull):
            raise TypeError(f"shape must be Sphere, Box, Capsule or ConvexHull, got {shape!r}")
        pose = pin.SE3.Identity() if pose is None else pose
        _check_pose("pose", pose)
        self._obstacles[name] = Obstacle(name, shape, pose.copy())
        self._gm = None
        self._mj = None

    def move_obstacle(self, name: str, pose: pin.SE3) -> None:
        """Set the pose of an existing obstacle (cheap; call it every cycle)."""
        if name not in self._obstacles:
            raise KeyError(f"unknown obstacle {name!r}; known: {', '.join(self._obstacles)}")
        _check_pose("pose", pose)
        self._obstacles[name].pose = pose.copy()
        if self._gm is not None:
            self._gm.geometryObjects[self._obstacle_geom[name]].placement = pose

    def remove_obstacle(self, name: str) -> None:
        """Remove the obstacle ``name``."""
        if name not in self._obstacles:
            raise KeyError(f"unknown obstacle {name!r}")
        del self._obstacles[name]
        self._gm = None
        self._mj = None

    # -- queries ----------------------------------------------------------------------
    def compute(self, q: np.ndarray) -> list[LinkDistance]:
        """Run forward kinematics at ``q`` and return one :class:`LinkDistance` per link."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,):
            raise ValueError(f"q must have shape ({self.model.nq},), got {q.shape}")
        pin.forwardKinematics(self.model, self.data, q)
        return self.compute_from_data(self.data, q)

    def compute_from_data(self, data: pin.Data, q: np.ndarray | None = None) -> list[LinkDistance]:
        """Return the per-link distances from joint placements already in ``data.oMi``.

        ``q`` is needed only by the MuJoCo backend (it runs its own kinematics).
        """
        if self.backend == "mujoco":
            if q is None:
                raise ValueError("q is required by the mujoco backend")
            return self._compute_mujoco(np.asarray(q, dtype=float))
        if not self._obstacles:
            return [
                LinkDistance(link, j, np.inf, np.zeros(3), np.zeros(3), "")
                for link, j in zip(self.links, self._joint, strict=True)
            ]
        if self._gm is None:
            self._build_coal()
        gm, gd = self._gm, self._gd
        pin.updateGeometryPlacements(self.model, data, gm, gd)
        pin.computeDistances(gm, gd)
        results = gd.distanceResults
        dist = np.fromiter((r.min_distance for r in results), float, len(results))
        # Pairs are stored link-major, so each link owns one contiguous slice.
        per_link = np.minimum.reduceat(dist, self._pair_start)
        out = []
        for i, link in enumerate(self.links):
            lo, hi = self._pair_start[i], self._pair_stop[i]
            k = int(lo + np.argmin(dist[lo:hi]))
            res = results[k]
            out.append(
                LinkDistance(
                    link,
                    self._joint[i],
                    float(per_link[i]),
                    res.getNearestPoint1().copy(),
                    res.getNearestPoint2().copy(),
                    self._pair_obstacle[k],
                )
            )
        return out

    def _build_coal(self) -> None:
        gm = pin.GeometryModel()
        link_geoms: list[list[int]] = []
        for i in range(len(self.links)):
            ids = []
            for j, (geom, placement, _) in enumerate(self._geoms[i]):
                go = pin.GeometryObject(f"{self.links[i]}_{j}", self._joint[i], placement, geom)
                ids.append(gm.addGeometryObject(go))
            link_geoms.append(ids)
        self._obstacle_geom = {}
        for name, ob in self._obstacles.items():
            go = pin.GeometryObject(f"obstacle_{name}", 0, ob.pose, ob.shape.to_coal())
            self._obstacle_geom[name] = gm.addGeometryObject(go)
        starts, stops, pair_obstacle = [], [], []
        for ids in link_geoms:
            starts.append(len(pair_obstacle))
            for gid in ids:
                for name, oid in self._obstacle_geom.items():
                    gm.addCollisionPair(pin.CollisionPair(gid, oid))
                    pair_obstacle.append(name)
            stops.append(len(pair_obstacle))
        self._pair_start = np.array(starts)
        self._pair_stop = np.array(stops)
        self._pair_obstacle = pair_obstacle
        self._gm = gm
        self._gd = pin.GeometryData(gm)

    def minimum(self, q: np.ndarray) -> LinkDistance:
        """Return the closest link–obstacle pair at ``q``."""
        return min(self.compute(q), key=lambda r: r.distance)

    # -- MuJoCo backend ---------------------------------------------------------------
    def _build_mujoco(self) -> None:
        spec = self._mj_spec.copy()
        add_obstacle_bodies(spec, self._obstacles.values(), collide=False)
        m = spec.compile()
        d = mujoco.MjData(m)
        self._mj = (m, d)
        self._mj_names = tuple(self._obstacles)
        self._mj_link_geoms = [
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname) for _, _, gname in geoms]
            for geoms in self._geoms
        ]
        self._mj_obstacle_geoms = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, obstacle_geom_name(n))
            for n in self._mj_names
        ]
        self._mj_mocap = [
            m.body_mocapid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, obstacle_geom_name(n))]
            for n in self._mj_names
        ]

    def _compute_mujoco(self, q: np.ndarray) -> list[LinkDistance]:
        if self._mj is None:
            self._build_mujoco()
        m, d = self._mj
        d.qpos[: q.shape[0]] = q
        if self._free_flyer:
            # pinocchio's free-flyer quaternion is (x, y, z, w), MuJoCo's (w, x, y, z)
            d.qpos[3:7] = q[[6, 3, 4, 5]]
        for name, mocap in zip(self._mj_names, self._mj_mocap, strict=True):
            pose = self._obstacles[name].pose
            d.mocap_pos[mocap] = pose.translation
            quat = pin.Quaternion(pose.rotation)
            d.mocap_quat[mocap] = [quat.w, quat.x, quat.y, quat.z]
        mujoco.mj_kinematics(m, d)
        fromto = np.zeros(6)
        out = []
        for i, link in enumerate(self.links):
            best = (np.inf, np.zeros(3), np.zeros(3), "")
            for g1 in self._mj_link_geoms[i]:
                for name, g2 in zip(self._mj_names, self._mj_obstacle_geoms, strict=True):
                    dist = mujoco.mj_geomDistance(m, d, g1, g2, self.max_distance, fromto)
                    if dist < best[0]:
                        best = (dist, fromto[:3].copy(), fromto[3:].copy(), name)
            out.append(
                LinkDistance(link, int(self._joint[i]), float(best[0]), best[1], best[2], best[3])
            )
        return out


def obstacle_geom_name(name: str) -> str:
    """Name of the MuJoCo body and geom :func:`add_obstacle_bodies` gives obstacle ``name``."""
    return f"obstacle_{name}"


def add_obstacle_bodies(spec: mujoco.MjSpec, obstacles, collide: bool = True) -> list[str]:
    """Append every obstacle to ``spec`` as a mocap body with one geom; return the body names.

    Mocap bodies are moved by ``data.mocap_pos``/``mocap_quat`` every cycle and are
    not pushed by contacts. With ``collide`` the geoms collide with the robot
    like the world does (the floor's ``contype``/``conaffinity``), so the robot
    meets a physical obstacle; without it they are for distance queries only.

    Args:
        spec: a copy of ``robot.mj_spec`` (it is modified).
        obstacles: :class:`Obstacle` objects (name, shape, initial pose).
        collide: whether the geoms take part in contacts.
    """
    from robots.mjcf import WORLD_CONAFFINITY, WORLD_CONTYPE

    names = []
    for ob in obstacles:
        body = spec.worldbody.add_body()
        body.name = obstacle_geom_name(ob.name)
        body.mocap = True
        body.pos = np.asarray(ob.pose.translation, dtype=float).tolist()
        quat = pin.Quaternion(ob.pose.rotation)
        body.quat = [quat.w, quat.x, quat.y, quat.z]
        g = body.add_geom()
        g.name = obstacle_geom_name(ob.name)
        g.contype, g.conaffinity = (WORLD_CONTYPE, WORLD_CONAFFINITY) if collide else (0, 0)
        g.rgba = [0.9, 0.3, 0.2, 0.6]
        shape = ob.shape
        if isinstance(shape, Sphere):
            g.type, g.size = mujoco.mjtGeom.mjGEOM_SPHERE, [shape.radius, 0, 0]
        elif isinstance(shape, Box):
            g.type, g.size = mujoco.mjtGeom.mjGEOM_BOX, list(shape.half_extents)
        elif isinstance(shape, Capsule):
            g.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            g.size = [shape.radius, shape.half_length, 0]
        elif isinstance(shape, ConvexHull):
            mesh = spec.add_mesh()
            mesh.name = f"obstacle_mesh_{ob.name}"
            mesh.uservert = shape.points.ravel().tolist()
            g.type, g.meshname = mujoco.mjtGeom.mjGEOM_MESH, mesh.name
        else:
            raise TypeError(f"obstacle {ob.name!r}: unsupported shape {shape!r}")
        names.append(body.name)
    return names


# -- helpers ----------------------------------------------------------------------------


def _check_positive(name: str, value: float) -> None:
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


def _check_pose(name: str, pose: pin.SE3) -> None:
    if not isinstance(pose, pin.SE3):
        raise TypeError(f"{name} must be a pinocchio SE3, got {type(pose).__name__}")
    if not (np.all(np.isfinite(pose.translation)) and np.all(np.isfinite(pose.rotation))):
        raise ValueError(f"{name} contains NaN or infinite values")


def _to_coal_tf(M: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(M.rotation, M.translation)


def _convex_from_points(points: np.ndarray) -> coal.ConvexBase:
    vec = coal.StdVec_Vec3s()
    for p in np.asarray(points, dtype=float):
        vec.append(p)
    return coal.Convex.convexHull(vec, False, "")


def _link_shape(go: pin.GeometryObject) -> coal.CollisionGeometry:
    """Return the KCCD-like volume of one collision geometry: meshes as convex hulls."""
    geom = go.geometry
    if isinstance(geom, coal.BVHModelBase):
        verts = np.asarray(geom.vertices(), dtype=float)
        return _convex_from_points(verts)
    return geom
