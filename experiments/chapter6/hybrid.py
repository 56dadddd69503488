"""Experiments of thesis 6.3.4: ``hybrid-squat``, ``hybrid-elbow``, ``hybrid-cost``.

Each compares the WBC in actuation space of the hybrid model with the analogue
tree-type WBC on the serial abstraction (conservative independent-joint limits).
Kinematic runs (metrics without prefix): the WBC runs at a fixed rate on its own
closed-loop model, the commanded actuator velocities are integrated and the forward
mapping ``u ↦ q`` closes the loops every cycle (the serial side integrates ``ẏ``).
MuJoCo runs (``mujoco_*``): the WBC reads the simulated state, closes the loops of
the measured strokes and servoes the actuators; MuJoCo closes the loops with soft
equalities and :class:`~wbc.actuation.sim.ClosedLoopSimulation` projects its state
onto the closed loops after every physics step. ``run(out_dir, quick)`` functions
follow ``experiments`` (metrics with the thesis's numbers next to them, checks).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from robots import hybrid
from robots.hybrid import elbow_arm
from wbc.actuation.model import ActuationModel
from wbc.actuation.sim import ClosedLoopSimulation
from wbc.composition import build
from wbc.controllers.cartesian import CartesianPositionController
from wbc.controllers.joint_limits import JointLimitAvoidance
from wbc.scenes.actuation_velocity import ActuationVelocityScene
from wbc.solvers.qp import QPSolver
from wbc.spec import ControllerSpec
from wbc.tasks import CartesianTask, JointTask

__all__ = ["cost_table", "run_cost", "run_elbow", "run_squat"]

FEET = ("left_foot", "right_foot")
#: QP accuracy: the box checks compare commands with the limits to 1e-7.
EPS_ABS = 1e-9


def _pose(p: np.ndarray) -> pin.SE3:
    return pin.SE3(np.eye(3), np.asarray(p, float))


def _save_json(out_dir: Path, name: str, data: dict) -> None:
    (out_dir / name).write_text(json.dumps(data, indent=1))


def _save_series(out_dir: Path, name: str, runs: dict, fields: tuple[str, ...]) -> None:
    """Write the array ``fields`` of each run (``{key: {field: list}}``) to ``name``."""
    _save_json(
        out_dir, name, {k: {f: getattr(r, f).tolist() for f in fields} for k, r in runs.items()}
    )


def _plot(
    out_dir: Path, name: str, panels: list[tuple[str, list[tuple[np.ndarray, np.ndarray, str]]]]
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.4 * len(panels)), sharex=True)
    for ax, (ylabel, lines) in zip(np.atleast_1d(axes), panels, strict=True):
        for t, y, label in lines:
            ax.plot(t, y, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(out_dir / name, dpi=110)
    plt.close(fig)


# -- hybrid-squat (fig. 6.9, 6.10) ----------------------------------------------------
@dataclass
class SquatRun:
    """Trajectory of one squat."""

    t: np.ndarray
    com: np.ndarray  # CoM of the full (hybrid) model (m)
    com_own: np.ndarray  # CoM the controller's own model reports (m)
    actuators: np.ndarray  # ankle actuator strokes of the full model (m)
    pitch: np.ndarray  # left ankle pitch (rad)
    feet_drift: float  # largest sole displacement (m)
    inside_box: bool
    fallbacks: int


#: P gain of the squat's CoM and pelvis tasks (1/s) and the CoM velocity bound (m/s)
SQUAT_KP, SQUAT_MAX_SPEED = 2.0, 0.3
#: weight of the joint-limit task at a limit (its activation scales it, 5.3)
SQUAT_LIMIT_WEIGHT = 0.5


def _squat_spec(
    robot,
    kind: str,
    dt: float,
    limit_margin=None,
    eps_abs: float = EPS_ABS,
    balance_kp: float = SQUAT_KP,
    limit_box: tuple[np.ndarray, np.ndarray] | None = None,
) -> ControllerSpec:
    """The squat controller: CoM and pelvis orientation, CoM height and joint limits.

    CoM over the feet and the pelvis orientation on the first level; the CoM height
    and the joint-limit task (activation-weighted, 5.3) on the second; the feet are
    rigid contacts. Both CoM tasks get the same target; the horizontal one has the
    gain ``balance_kp``.

    Args:
        robot: the hybrid robot (``kind`` "hybrid") or its serial abstraction.
        kind: "hybrid" (actuation space) or "serial".
        dt: control period (s).
        limit_margin: shrinks the hybrid scene's actuator box (actuator units).
        eps_abs: the QP's accuracy.
        balance_kp: P gain of the horizontal CoM task (1/s).
        limit_box: ``(lower, upper)`` of the joint-limit avoidance, whose
            repulsion then is the caller's (it acts on the commands, which the
            model's state need not hold); default the robot's limits, driven by
            the built controller from the model's joints.
    """
    hybrid_model = kind == "hybrid"
    settings: dict = {"dt": dt}
    if hybrid_model and limit_margin is not None:
        settings["limit_margin"] = limit_margin
    lo, hi = robot.position_limits if limit_box is None else limit_box

    def com(kp: float) -> dict:
        return {"type": "com", "velocity": {"kp": kp, "max_output": SQUAT_MAX_SPEED}}

    limits: dict = {
        "name": "joint_limits",
        "type": "joint",
        "joints": "actuated",
        "weights": SQUAT_LIMIT_WEIGHT,
        "priority": 1,
    }
    if limit_box is None:
        limits["controller"] = {
            "type": "joint_limits",
            "velocity": {"kp": 0.05, "influence_distance": (0.1 * (hi - lo)).tolist()},
        }
    return ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "rate_hz": 1.0 / dt,
            "tasks": [
                {
                    "name": "com_xy",
                    "type": "com",
                    "weights": [1.0, 1.0, 0.0],
                    "priority": 0,
                    "controller": com(balance_kp),
                },
                {
                    "name": "pelvis",
                    "type": "cartesian",
                    "root": "world",
                    "tip": "pelvis",
                    "weights": [0, 0, 0, 1, 1, 1],
                    "priority": 0,
                    "controller": {"type": "pose", "velocity": {"kp": SQUAT_KP}},
                },
                {
                    "name": "com_z",
                    "type": "com",
                    "weights": [0.0, 0.0, 1.0],
                    "priority": 1,
                    "controller": com(SQUAT_KP),
                },
                limits,
            ],
            "contacts": list(FEET),
            "limits": {"gain": 0.5},
            "scene": {
                "type": "actuation_velocity" if hybrid_model else "velocity_qp",
                "settings": settings,
            },
            "solver": {"type": "qp", "settings": {"eps_abs": eps_abs}},
        }
    )


def _squat_reference(t: float, c0: np.ndarray, duration: float, depth: float):
    """CoM reference (m) and its velocity (m/s) of the squat at time ``t`` (s)."""
    phase = 0.5 * (1.0 - np.cos(2.0 * np.pi * t / duration))
    c_ref = c0 + np.array([0.0, 0.0, -depth * phase])
    c_ref_dot = np.array([0.0, 0.0, -depth * np.pi / duration * np.sin(2.0 * np.pi * t / duration)])
    return c_ref, c_ref_dot


def _squat(kind: str, duration: float, dt: float, depth: float) -> SquatRun:
    robot = hybrid.load("hybrid_ankle_legs")
    kin = hybrid.ClosedLoopKinematics(robot)
    serial = robot.serial
    target = robot if kind == "hybrid" else serial
    wbc = build(_squat_spec(target, kind, dt), target)
    model = wbc.model
    com_tasks = (wbc.binding("com_xy"), wbc.binding("com_z"))
    lo, hi = target.position_limits
    q = target.q0.copy()
    model.update(q)
    c0 = model.com().copy()
    wbc.binding("pelvis").set_target(pose=model.frame_pose("pelvis"))
    act_idx = [
        robot.actuated_joints.index(f"{side}_act{i}") for side in ("left", "right") for i in (1, 2)
    ]
    ipitch = robot.independent_joints.index("left_ankle_pitch")
    feet0 = [model.frame_pose(f).translation.copy() for f in FEET]
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    com, com_own, acts, pitch = np.zeros(n), np.zeros(n), np.zeros((n, 4)), np.zeros(n)
    inside, drift = True, 0.0
    q_full = robot.q0.copy()
    nb = 6
    for k in range(n):
        c_ref, c_ref_dot = _squat_reference(t[k], c0, duration, depth)
        for b in com_tasks:
            b.set_target(position=c_ref, velocity=c_ref_dot)
        x = wbc.compute(q)
        dv = np.zeros(target.nv)
        if kind == "hybrid":
            dv[:nb] = x[:nb] * dt
            u = model.actuator_positions + x[nb:] * dt
            q = kin.forward(u, pin.integrate(robot.model, q, dv)).q
            q_full = q
            inside &= bool(np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9))
        else:
            q = pin.integrate(serial.model, q, x * dt)
            y = q[serial.actuated_q]
            inside &= bool(np.all(y >= lo - 1e-9) and np.all(y <= hi + 1e-9))
            q_full = kin.inverse(y, q_full, base=q[:7]).q
        data = robot.model.createData()
        com[k] = pin.centerOfMass(robot.model, data, q_full)[2]
        model.update(q)
        com_own[k] = model.com()[2]
        acts[k] = q_full[robot.actuated_q][act_idx]
        pitch[k] = kin.independent_of(q_full)[ipitch]
        drift = max(
            drift,
            *(
                float(np.linalg.norm(model.frame_pose(f).translation - p0))
                for f, p0 in zip(FEET, feet0, strict=True)
            ),
        )
    return SquatRun(t, com, com_own, acts, pitch, drift, inside, wbc.solver.fallback_count)


@dataclass
class MujocoSquatRun:
    """A squat with MuJoCo in the loop: measured state in, servo references out."""

    t: np.ndarray
    com: np.ndarray  # MuJoCo's CoM of the robot (m, world), per cycle
    support_margin: np.ndarray  # CoM ground projection inside the soles' hull (m)
    actuators: np.ndarray  # measured ankle strokes (m), per cycle
    command_inside: bool  # every actuator command inside its box, every cycle
    measured_excess: float  # largest measured actuator excursion beyond its box (m or rad)
    tracking_error: float  # largest |command − measured| of the ankle actuators (m)
    feet_drift: float  # largest sole displacement (m)
    loop_residual: float  # MuJoCo's largest loop-equality violation after projection (m)
    step_violation: float  # largest violation MuJoCo left within one step (m)
    fallbacks: int


#: Room kept from the stroke ends for the servos' tracking error (m, rad). The ankle
#: servos (catalog gains, with the static feed-forward) lag the command by up to
#: 0.45 mm in this squat (``tracking_error``); 0.5 mm keeps the measured strokes 0.3 mm
#: inside the box (``mujoco_measured_box_excess_max``).
SQUAT_MARGIN_PRISMATIC = 5e-4
SQUAT_MARGIN_REVOLUTE = 5e-3
#: Physics rate of the squat (Hz): at 2 kHz the loop equalities' 1 ms time constant
#: applies and MuJoCo's loop violation under the body weight drops from 8.5e-5 m
#: (1 kHz) to about 7e-6 m (measured with 5x stiffer servos and no feed-forward);
#: the state is projected onto the closed loops after every step anyway.
SQUAT_PHYSICS_HZ = 2000.0
#: Gain (1/s) of the CoM's horizontal loop in the MuJoCo squat. That loop runs through
#: the servos' lag and the body's pendulum dynamics: with the kinematic runs' 2 1/s the
#: nominal squat stood but a 0.25 m squat, a 10 ms WBC period and a 4 s serial squat
#: tipped over; 5 and 10 tipped everything; 0.5 and 1 kept all of these up with the CoM
#: at least 8 cm inside the soles' hull.
SQUAT_BALANCE_KP = 1.0
#: QP accuracy of the MuJoCo squat. Its second level freezes the first level's rows
#: (2.13, 2.14) next to the contact equalities, a consistent but redundant set; at
#: 1e-9 proxsuite declared it primal infeasible in 3 of 1200 cycles once the state is
#: projected onto the closed loops (:class:`ClosedLoopSimulation`), at 1e-8 in 1 with
#: the catalog servos and feed-forward, at 1e-7 in none. Velocity errors of 1e-7 move a
#: 5 ms command by 5e-10 m, far inside the 0.5 mm stroke margin.
SQUAT_MUJOCO_EPS_ABS = 1e-7


def _support_margin(sim, robot) -> float:
    """Signed distance of the CoM's ground projection to the edge of the soles' hull (m)."""
    from scipy.spatial import ConvexHull

    corners = []
    for frame, (hx, hy) in robot.contact_frames.items():
        pose = sim.frame_pose(frame)
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            corners.append(
                (pose.rotation @ np.array([sx * hx, sy * hy, 0.0]) + pose.translation)[:2]
            )
    hull = ConvexHull(np.array(corners))
    c = sim.data.subtree_com[1][:2]
    return float(-np.max(hull.equations[:, :2] @ c + hull.equations[:, 2]))


def _gravity_feedforward(model: ActuationModel, feet: list[int]) -> np.ndarray:
    """Actuator forces holding the robot statically on both feet (N, N·m).

    The actuation-space equations of motion (6.4) at rest, ``g_u = Sᵀ τ + J_cuᵀ f``:
    the floating-base rows fix the contact wrenches (the least-norm ``f`` with
    ``J_cu,bᵀ f = g_b``), the actuator rows then give ``τ = g_a − J_cu,aᵀ f``.
    """
    g = model.gravity()
    Jc = np.vstack([model.relative_jacobian_by_id(0, fid, 0) for fid in feet])
    nb = model.n_base
    f = np.linalg.lstsq(Jc[:, :nb].T, g[:nb], rcond=None)[0]
    return g[nb:] - Jc[:, nb:].T @ f


def _squat_mujoco(
    kind: str, duration: float, dt: float, depth: float, feedforward: bool = True
) -> MujocoSquatRun:
    """The squat of :func:`_squat` with MuJoCo closing the loops and servoing the actuators.

    As on RH5 (6.2.2), the velocity WBC (6.1) runs every ``dt`` on the measured state
    (base pose and actuator strokes; the loops closed by ``u ↦ q``) and hands
    position and velocity references to joint-level servos (PD with the static
    feed-forward of :func:`_gravity_feedforward` unless ``feedforward`` is False). The
    references are the integrated commands: integrating onto the measurement would let
    the servos' static sag accumulate. The hybrid scene bounds the commands in actuation space
    (:meth:`ActuationVelocityScene.set_command_positions`, with
    :data:`SQUAT_MARGIN_PRISMATIC`); the serial WBC bounds ``ẏ`` in its conservative
    box and its command ``y`` is mapped to the actuators by ``y ↦ q``.
    """
    robot = hybrid.load("hybrid_ankle_legs")
    kin = hybrid.ClosedLoopKinematics(robot)
    serial = robot.serial
    lo, hi = robot.position_limits
    prismatic = [robot.mechanism.joint(j).kind == "prismatic" for j in robot.actuated_joints]
    margin = np.where(prismatic, SQUAT_MARGIN_PRISMATIC, SQUAT_MARGIN_REVOLUTE)
    box_lo, box_hi = (lo + margin, hi - margin) if kind == "hybrid" else serial.position_limits
    target = robot if kind == "hybrid" else serial
    spec = _squat_spec(
        target,
        kind,
        dt,
        limit_margin=margin,
        eps_abs=SQUAT_MUJOCO_EPS_ABS,
        balance_kp=SQUAT_BALANCE_KP,
        limit_box=(box_lo, box_hi),
    )
    wbc = build(spec, target)
    model, scene = wbc.model, wbc.scene
    com_xy, com_z, pelvis = (wbc.binding(n) for n in ("com_xy", "com_z", "pelvis"))
    # The box bounds the commands, not the measured strokes the model holds: the
    # repulsion is computed here on the command.
    limits = wbc.task("joint_limits")
    avoid = JointLimitAvoidance(box_lo, box_hi, kp=0.05, influence_distance=0.1 * (box_hi - box_lo))
    sim = ClosedLoopSimulation(robot, physics_hz=SQUAT_PHYSICS_HZ)
    dyn = model if kind == "hybrid" else ActuationModel(robot)
    feet_ids = [dyn.frame_index(f) for f in FEET]
    q_full = robot.q0.copy()
    sim.reset(q_full)
    steps = max(1, int(round(dt / sim.dt)))
    y_names = robot.independent_joints
    sq = np.array([serial.model.joints[serial.model.getJointId(j)].idx_q for j in y_names])
    sv = np.array([serial.model.joints[serial.model.getJointId(j)].idx_v for j in y_names])
    ys = np.array([serial.actuated_joints.index(j) for j in y_names])

    def serial_q(q_tree: np.ndarray) -> np.ndarray:
        qs = serial.q0.copy()
        qs[:7] = q_tree[:7]
        qs[sq] = kin.independent_of(q_tree)
        return qs

    model.update(q_full if kind == "hybrid" else serial_q(q_full))
    c0 = model.com().copy()
    pelvis.set_target(pose=model.frame_pose("pelvis"))
    command = kin.actuators_of(q_full) if kind == "hybrid" else serial_q(q_full)[serial.actuated_q]
    act_idx = [
        robot.actuated_joints.index(f"{side}_act{i}") for side in ("left", "right") for i in (1, 2)
    ]
    feet0 = [sim.frame_pose(f).translation.copy() for f in FEET]
    n = int(round(duration / dt))
    t = np.arange(n) * dt
    com, support, acts = np.zeros(n), np.zeros(n), np.zeros((n, 4))
    inside, excess, lag, drift, residual = True, -np.inf, 0.0, 0.0, 0.0
    for k in range(n):
        c_ref, c_ref_dot = _squat_reference(t[k], c0, duration, depth)
        measured = sim.q
        q_full = kin.forward(kin.actuators_of(measured), measured).q
        if kind == "hybrid":
            model.update(q_full)
            scene.set_command_positions(command)
        else:
            # The library scene bounds ẏ relative to the model's joints: the serial model
            # takes the commanded joints (measured base), so the bounds refer to the
            # command as in the hybrid scene and the command stays in the box.
            qs = serial_q(q_full)
            qs[serial.actuated_q] = command
            model.update(qs)
        # balance on the measured CoM alone; the height follows the squat's reference
        com_xy.set_target(position=c_ref)
        com_z.set_target(position=c_ref, velocity=c_ref_dot)
        wbc.update_references()
        limits.set_reference(avoid.compute(command))
        limits.weights = SQUAT_LIMIT_WEIGHT * avoid.activation
        x = wbc.solve()
        if kind == "hybrid":
            ud = x[6:]
            command = command + ud * dt
            u_cmd = command
        else:
            # The tree-type WBC's joints are the independent ones: its command goes to
            # the actuators through the loop closure (y ↦ q ↦ u, ẏ ↦ u̇ = G_u ẏ).
            command = command + x[6:] * dt
            y = command[ys]
            q_cmd = kin.inverse(y, q_full, base=measured[:7]).q
            u_cmd = kin.actuators_of(q_cmd)
            yd = np.concatenate([x[:6], x[sv]])
            ud = (kin.maps(q_cmd).G_u @ yd)[6:]
        inside &= bool(np.all(u_cmd >= lo - 1e-9) and np.all(u_cmd <= hi + 1e-9))
        if feedforward:
            # Joint-level PD with feed-forward (6.2.2): the servos hold the commands
            # without the static sag under the body's weight. The feed-forward belongs to
            # the actuators, so the serial run takes it from the same (hybrid) model.
            dyn.update(q_full)
            sim.set_torque(_gravity_feedforward(dyn, feet_ids), sim.kp, sim.kv, u_cmd, ud)
        else:
            sim.set_position_reference(u_cmd, ud)
        # The box and the loops are checked at every physics step, not only per cycle.
        for _ in range(steps):
            sim.step()
            u_meas = sim.joint_positions
            excess = max(excess, float(np.max(u_meas - hi)), float(np.max(lo - u_meas)))
            lag = max(lag, float(np.max(np.abs(u_meas[act_idx] - u_cmd[act_idx]))))
            residual = max(residual, sim.loop_residual())
        com[k] = sim.data.subtree_com[1][2]
        support[k] = _support_margin(sim, robot)
        acts[k] = u_meas[act_idx]
        drift = max(
            drift,
            *(
                float(np.linalg.norm(sim.frame_pose(f).translation - p0))
                for f, p0 in zip(FEET, feet0, strict=True)
            ),
        )
    return MujocoSquatRun(
        t,
        com,
        support,
        acts,
        inside,
        excess,
        lag,
        drift,
        residual,
        sim.step_violation,
        wbc.solver.fallback_count,
    )


def run_squat(out_dir: Path, quick: bool = False) -> dict:
    """CoM squat with actuation-space vs conservative independent-joint limits (fig. 6.9)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    duration, dt, depth = (3.0, 0.01, 0.2) if quick else (6.0, 0.005, 0.2)
    runs = {kind: _squat(kind, duration, dt, depth) for kind in ("serial", "hybrid")}
    s, h = runs["serial"], runs["hybrid"]
    # MuJoCo in the loop at RH5's 5 ms WBC period; the full 6 s squat also in quick
    # mode (a faster squat is a different, more dynamic experiment).
    mj = {kind: _squat_mujoco(kind, 6.0, 0.005, depth) for kind in ("serial", "hybrid")}
    ms, mh = mj["serial"], mj["hybrid"]
    ms_range = float(ms.com.max() - ms.com.min())
    mh_range = float(mh.com.max() - mh.com.min())
    lo, hi = hybrid.ankle_legs.STROKE
    s_range = float(s.com.max() - s.com.min())
    h_range = float(h.com.max() - h.com.min())
    _plot(
        out_dir,
        "squat.png",
        [
            (
                "CoM z (m)",
                [
                    (s.t, s.com, "serial (kinematic)"),
                    (h.t, h.com, "hybrid (kinematic)"),
                    (ms.t, ms.com, "serial (MuJoCo)"),
                    (mh.t, mh.com, "hybrid (MuJoCo)"),
                ],
            ),
            (
                "ankle actuators (m)",
                [
                    (s.t, s.actuators[:, 0], "serial L1"),
                    (h.t, h.actuators[:, 0], "hybrid L1"),
                    (h.t, np.full_like(h.t, hi), "stroke limit"),
                ],
            ),
            (
                "ankle pitch (rad)",
                [
                    (s.t, s.pitch, "serial"),
                    (h.t, h.pitch, "hybrid"),
                    (s.t, np.full_like(s.t, hybrid.ankle_legs.PITCH_SERIAL[0]), "serial box"),
                ],
            ),
        ],
    )
    _save_series(out_dir, "squat.json", runs, ("t", "com", "actuators", "pitch"))
    metrics = {
        "serial_com_min": {"value": float(s.com.min()), "unit": "m", "thesis": 0.957},
        "serial_com_max": {"value": float(s.com.max()), "unit": "m", "thesis": 1.100},
        "hybrid_com_min": {"value": float(h.com.min()), "unit": "m", "thesis": 0.911},
        "hybrid_com_max": {"value": float(h.com.max()), "unit": "m", "thesis": 1.100},
        "serial_com_range": {"value": s_range, "unit": "m", "thesis": 0.143},
        "hybrid_com_range": {"value": h_range, "unit": "m", "thesis": 0.189},
        # The thesis's "4.5 cm or approx. 25 %" is the gain over the hybrid range.
        "range_gain_m": {"value": h_range - s_range, "unit": "m", "thesis": 0.045},
        "range_gain": {"value": 1.0 - s_range / h_range, "unit": "1", "thesis": 0.25},
        "hybrid_ankle_pitch_min": {"value": float(h.pitch.min()), "unit": "rad", "thesis": None},
        "serial_ankle_pitch_min": {"value": float(s.pitch.min()), "unit": "rad", "thesis": -0.5236},
        "serial_actuator_max": {"value": float(s.actuators.max()), "unit": "m", "thesis": None},
        "hybrid_actuator_max": {"value": float(h.actuators.max()), "unit": "m", "thesis": 0.0647},
        "stroke_upper": {"value": hi, "unit": "m", "thesis": 0.0647},
        "serial_own_model_com_min": {"value": float(s.com_own.min()), "unit": "m", "thesis": None},
        "feet_drift_max": {"value": max(s.feet_drift, h.feet_drift), "unit": "m", "thesis": None},
        # MuJoCo in the loop (5 ms WBC, servos with static feed-forward, measured state).
        "mujoco_serial_com_min": {"value": float(ms.com.min()), "unit": "m", "thesis": 0.957},
        "mujoco_serial_com_max": {"value": float(ms.com.max()), "unit": "m", "thesis": 1.100},
        "mujoco_hybrid_com_min": {"value": float(mh.com.min()), "unit": "m", "thesis": 0.911},
        "mujoco_hybrid_com_max": {"value": float(mh.com.max()), "unit": "m", "thesis": 1.100},
        "mujoco_range_gain_m": {"value": mh_range - ms_range, "unit": "m", "thesis": 0.045},
        "mujoco_range_gain": {"value": 1.0 - ms_range / mh_range, "unit": "1", "thesis": 0.25},
        "mujoco_support_margin_min": {
            "value": float(min(ms.support_margin.min(), mh.support_margin.min())),
            "unit": "m",
            "thesis": None,
        },
        "mujoco_hybrid_actuator_max": {
            "value": float(mh.actuators.max()),
            "unit": "m",
            "thesis": 0.0647,
        },
        "mujoco_measured_box_excess_max": {
            "value": max(ms.measured_excess, mh.measured_excess),
            "unit": "m",
            "thesis": None,
        },
        "mujoco_ankle_tracking_error_max": {
            "value": max(ms.tracking_error, mh.tracking_error),
            "unit": "m",
            "thesis": None,
        },
        "mujoco_feet_drift_max": {
            "value": max(ms.feet_drift, mh.feet_drift),
            "unit": "m",
            "thesis": None,
        },
        # After the post-step projection (ClosedLoopSimulation), and MuJoCo's own soft
        # loops within one step (before it).
        "mujoco_loop_residual_max": {
            "value": max(ms.loop_residual, mh.loop_residual),
            "unit": "m",
            "thesis": None,
        },
        "mujoco_step_violation_max": {
            "value": max(ms.step_violation, mh.step_violation),
            "unit": "m",
            "thesis": None,
        },
    }
    checks = {
        "hybrid_actuators_inside_box_every_cycle": h.inside_box
        and bool(np.all(h.actuators >= lo - 1e-9) and np.all(h.actuators <= hi + 1e-9)),
        "serial_inside_conservative_box_every_cycle": s.inside_box,
        "serial_actuators_inside_stroke": bool(
            np.all(s.actuators >= lo - 1e-9) and np.all(s.actuators <= hi + 1e-9)
        ),
        "hybrid_squats_lower": bool(h.com.min() < s.com.min() - 0.01),
        "no_solver_fallbacks": s.fallbacks == 0 and h.fallbacks == 0,
        "mujoco_commands_inside_box_every_cycle": ms.command_inside and mh.command_inside,
        "mujoco_measured_actuators_inside_box_every_cycle": max(
            ms.measured_excess, mh.measured_excess
        )
        <= 0.0,
        "mujoco_com_inside_support_polygon_every_cycle": bool(
            ms.support_margin.min() > 0.0 and mh.support_margin.min() > 0.0
        ),
        "mujoco_hybrid_squats_lower": bool(mh.com.min() < ms.com.min() - 0.01),
        "mujoco_feet_stay": max(ms.feet_drift, mh.feet_drift) < 0.01,
        "mujoco_no_solver_fallbacks": ms.fallbacks == 0 and mh.fallbacks == 0,
        "mujoco_loops_closed_to_1e-9_every_step": max(ms.loop_residual, mh.loop_residual) < 1e-9,
    }
    return {"metrics": metrics, "checks": checks}


# -- hybrid-elbow (fig. 6.11) ---------------------------------------------------------
@dataclass
class ElbowRun:
    """Trajectory of one punching motion."""

    t: np.ndarray
    elbow_velocity: np.ndarray  # rad/s
    actuator_velocity: np.ndarray  # m/s (hybrid: commanded; serial: implied by G_u)
    ee_speed: np.ndarray  # m/s
    ee_error: np.ndarray  # m
    inside_box: bool
    fallbacks: int


def _punch_points(robot) -> tuple[np.ndarray, np.ndarray]:
    serial = robot.serial
    data = serial.model.createData()
    fid = serial.frame_id("hand")
    points = []
    for y in ([-1.3, 0.0, 0.0, -1.9, 0.3], [-1.45, 0.0, 0.0, -0.12, 0.0]):
        pin.framesForwardKinematics(serial.model, data, np.array(y))
        points.append(data.oMf[fid].translation.copy())
    return points[0], points[1]


def _min_jerk(s: float) -> tuple[float, float]:
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def _punch_reference(t: float, p_a, p_b, stroke: float, hold: float):
    period = 2 * (stroke + hold)
    tau = t % period
    if tau < stroke:
        s, ds = _min_jerk(tau / stroke)
        return p_a + s * (p_b - p_a), ds / stroke * (p_b - p_a)
    if tau < stroke + hold:
        return p_b.copy(), np.zeros(3)
    if tau < 2 * stroke + hold:
        s, ds = _min_jerk((tau - stroke - hold) / stroke)
        return p_b + s * (p_a - p_b), ds / stroke * (p_a - p_b)
    return p_a.copy(), np.zeros(3)


def _elbow(kind: str, punches: int, dt: float, stroke: float, hold: float) -> ElbowRun:
    robot = hybrid.load("hybrid_elbow_arm")
    kin = hybrid.ClosedLoopKinematics(robot)
    serial = robot.serial
    p_a, p_b = _punch_points(robot)
    y_a = np.array([-1.3, 0.0, 0.0, -1.9, 0.3])
    q_full = kin.inverse(y_a).q
    target = robot if kind == "hybrid" else serial
    spec = ControllerSpec.from_dict(
        {
            "robot": target.name,
            "rate_hz": 1.0 / dt,
            "tasks": [
                {
                    "name": "hand",
                    "type": "cartesian",
                    "root": "world",
                    "tip": "hand",
                    "weights": [1, 1, 1, 0, 0, 0],
                },
                {
                    "name": "posture",
                    "type": "joint",
                    "joints": ["shoulder_roll", "shoulder_yaw", "wrist_pitch"],
                    "weights": 0.05,
                },
            ],
            "scene": {
                "type": "actuation_velocity" if kind == "hybrid" else "velocity_qp",
                "settings": {"dt": dt},
            },
            "solver": {"type": "qp", "settings": {"eps_abs": EPS_ABS}},
        }
    )
    wbc = build(spec, target)
    model, scene = wbc.model, wbc.scene
    hand, posture = wbc.tasks["hand"], wbc.tasks["posture"]
    if kind == "hybrid":
        q = q_full.copy()
        vmax, lo, hi = robot.velocity_limit, *robot.position_limits
    else:
        q = y_a.copy()
        vmax, lo, hi = serial.velocity_limit, *serial.position_limits
    solver = wbc.solver
    ctrl = CartesianPositionController(kp=20.0)
    ie = robot.independent_joints.index("elbow")
    ia = robot.actuated_joints.index("elbow_act")
    elbow_v = robot.model.joints[robot.model.getJointId("elbow")].idx_v
    n = int(round(punches * 2 * (stroke + hold) / dt))
    t = np.arange(n) * dt
    ev, av, speed, err = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    inside = True
    pq = posture.q_indices
    posture_ref = q[pq].copy()
    for k in range(n):
        p_ref, v_ref = _punch_reference(t[k], p_a, p_b, stroke, hold)
        model.update(q)
        p = model.frame_pose("hand").translation
        err[k] = np.linalg.norm(p_ref - p)
        v = ctrl.compute(_pose(p_ref), _pose(p), np.concatenate([v_ref, np.zeros(3)]))
        hand.set_reference(v)
        posture.set_reference(2.0 * (posture_ref - q[pq]))
        x = solver.solve(scene.build_problem())
        if kind == "hybrid":
            u = model.actuator_positions + x * dt
            inside &= bool(np.all(np.abs(x) <= vmax + 1e-7))
            inside &= bool(np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9))
            model.update(q, x)
            ev[k] = model.tree_velocity[elbow_v]
            av[k] = x[ia]
            speed[k] = np.linalg.norm(model.relative_twist("world", "hand")[:3])
            q = kin.forward(u, q).q
        else:
            inside &= bool(np.all(np.abs(x) <= vmax + 1e-7))
            ev[k] = x[ie]
            model.update(q, x)
            speed[k] = np.linalg.norm(model.relative_twist("world", "hand")[:3])
            q_full = kin.inverse(q, q_full).q
            av[k] = kin.maps(q_full).G_u[ia, ie] * x[ie]
            q = pin.integrate(serial.model, q, x * dt)
            inside &= bool(np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9))
    return ElbowRun(t, ev, av, speed, err, inside, solver.fallback_count)


@dataclass
class MujocoElbowRun:
    """The hybrid punches with MuJoCo closing the loops and stiff actuator servos."""

    peak_elbow_velocity: float  # rad/s, measured
    peak_actuator_velocity: float  # m/s, measured
    peak_command_velocity: float  # m/s, commanded
    loop_residual: float  # MuJoCo's equality violation after projection (m)
    step_violation: float  # largest violation MuJoCo left within one step (m)
    mapping_residual: float  # forward mapping of the measured strokes (m)
    ee_error_rms: float  # m


#: Rate limit (m/s²) of the commanded actuator velocity in the MuJoCo punches. At the
#: end of a stroke the unshaped command reverses from +0.266 to −0.266 m/s within one
#: 2 ms cycle and the servo overshoots it: measured 0.334 m/s. With the velocity servo
#: below and the commanded ``u̇`` changing by at most 8 m/s² (0.266 m/s in 33 ms) the
#: measured peak stays below 0.266 m/s while the commands use the whole box (3 punches,
#: implicitfast: 0.260 m/s, elbow 4.23 rad/s; RK4: 0.254 m/s, 4.11 rad/s; 20 m/s² gave
#: 0.273 m/s). A margin on the box instead (0.07 m/s, the overshoot's size) also kept
#: it inside but cost elbow speed (3.70 rad/s); 5x stiffer or damper servos brought the
#: elbow below the conservative 3.32 rad/s.
ELBOW_ACCELERATION_LIMIT = 8.0


def _elbow_mujoco(
    punches: int,
    dt: float,
    stroke: float,
    hold: float,
    acceleration_limit: float = ELBOW_ACCELERATION_LIMIT,
) -> MujocoElbowRun:
    """Run the actuation-space WBC on MuJoCo: measure ``u``, close the loops, servo ``u``."""
    robot = hybrid.load("hybrid_elbow_arm")
    kin = hybrid.ClosedLoopKinematics(robot)
    p_a, p_b = _punch_points(robot)
    q = kin.inverse(np.array([-1.3, 0.0, 0.0, -1.9, 0.3])).q
    model = ActuationModel(robot)
    hand = CartesianTask("hand", "world", "hand", weights=[1, 1, 1, 0, 0, 0])
    posture = JointTask("posture", ["shoulder_roll", "shoulder_yaw", "wrist_pitch"], weights=0.05)
    scene = ActuationVelocityScene(
        model, [hand, posture], dt=dt, acceleration_limit=acceleration_limit
    )
    solver = QPSolver(eps_abs=EPS_ABS)
    ctrl = CartesianPositionController(kp=20.0)
    sim = ClosedLoopSimulation(robot)
    sim.reset(q)
    steps = max(1, int(round(dt / sim.dt)))
    posture_ref = q[posture.q_indices].copy()
    elbow_v = robot.model.joints[robot.model.getJointId("elbow")].idx_v
    ia = robot.actuated_joints.index("elbow_act")
    act_v = robot.actuated_v[ia]
    n = int(round(punches * 2 * (stroke + hold) / dt))
    ev = av = cmd = res = mres = 0.0
    err = []
    for k in range(n):
        p_ref, v_ref = _punch_reference(k * dt, p_a, p_b, stroke, hold)
        measured = sim.q
        sol = kin.forward(kin.actuators_of(measured), measured)
        mres = max(mres, sol.residual)
        q = sol.q
        model.update(q)
        p = model.frame_pose("hand").translation
        err.append(float(np.linalg.norm(p_ref - p)))
        feedforward = np.concatenate([v_ref, np.zeros(3)])
        hand.set_reference(ctrl.compute(_pose(p_ref), _pose(p), feedforward))
        posture.set_reference(2.0 * (posture_ref - q[posture.q_indices]))
        x = solver.solve(scene.build_problem())
        scene.set_command_velocities(x)
        cmd = max(cmd, abs(float(x[ia])))
        # The WBC closes the position loop on the measured strokes every cycle; the
        # servo holds the measured stroke and gets u̇ fed forward (a velocity servo).
        # A look-ahead ``u + u̇ dt`` as position reference would run the actuator at
        # (1 + kp dt / kv) u̇, 10 % above the command here.
        sim.set_position_reference(model.actuator_positions, x)
        for _ in range(steps):  # measured at every physics step
            sim.step()
            res = max(res, sim.loop_residual())
            v = sim.v
            ev, av = max(ev, abs(float(v[elbow_v]))), max(av, abs(float(v[act_v])))
    return MujocoElbowRun(
        ev, av, cmd, res, sim.step_violation, mres, float(np.sqrt(np.mean(np.square(err))))
    )


def run_elbow(out_dir: Path, quick: bool = False) -> dict:
    """Fast punches: elbow speed with actuator vs conservative joint velocity limits (6.11)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    punches, dt = (1, 0.004) if quick else (3, 0.002)
    runs = {kind: _elbow(kind, punches, dt, stroke=0.3, hold=0.2) for kind in ("serial", "hybrid")}
    s, h = runs["serial"], runs["hybrid"]
    mj = _elbow_mujoco(punches, 0.002, stroke=0.3, hold=0.2)
    s_peak = float(np.max(np.abs(s.elbow_velocity)))
    h_peak = float(np.max(np.abs(h.elbow_velocity)))
    limit_u = elbow_arm.ACT_VELOCITY
    limit_y = elbow_arm.ELBOW_VELOCITY_SERIAL
    _plot(
        out_dir,
        "elbow.png",
        [
            ("hand speed (m/s)", [(s.t, s.ee_speed, "serial"), (h.t, h.ee_speed, "hybrid")]),
            (
                "actuator vel. (m/s)",
                [
                    (s.t, s.actuator_velocity, "serial"),
                    (h.t, h.actuator_velocity, "hybrid"),
                    (h.t, np.full_like(h.t, limit_u), "limit"),
                ],
            ),
            (
                "elbow vel. (rad/s)",
                [
                    (s.t, s.elbow_velocity, "serial"),
                    (h.t, h.elbow_velocity, "hybrid"),
                    (s.t, np.full_like(s.t, limit_y), "conservative"),
                ],
            ),
        ],
    )
    series = ("t", "elbow_velocity", "actuator_velocity", "ee_speed")
    _save_series(out_dir, "elbow.json", runs, series)
    metrics = {
        "serial_peak_elbow_velocity": {"value": s_peak, "unit": "rad/s", "thesis": 3.09},
        "hybrid_peak_elbow_velocity": {"value": h_peak, "unit": "rad/s", "thesis": None},
        "elbow_velocity_ratio": {"value": h_peak / s_peak, "unit": "1", "thesis": 2.0},
        "conservative_elbow_limit": {"value": limit_y, "unit": "rad/s", "thesis": 3.09},
        "actuator_velocity_limit": {"value": limit_u, "unit": "m/s", "thesis": 0.266},
        "hybrid_peak_actuator_velocity": {
            "value": float(np.max(np.abs(h.actuator_velocity))),
            "unit": "m/s",
            "thesis": 0.266,
        },
        "serial_peak_actuator_velocity": {
            "value": float(np.max(np.abs(s.actuator_velocity))),
            "unit": "m/s",
            "thesis": None,
        },
        "serial_peak_hand_speed": {"value": float(s.ee_speed.max()), "unit": "m/s", "thesis": None},
        "hybrid_peak_hand_speed": {"value": float(h.ee_speed.max()), "unit": "m/s", "thesis": None},
        "serial_hand_error_rms": {
            "value": float(np.sqrt(np.mean(s.ee_error**2))),
            "unit": "m",
            "thesis": None,
        },
        "hybrid_hand_error_rms": {
            "value": float(np.sqrt(np.mean(h.ee_error**2))),
            "unit": "m",
            "thesis": None,
        },
        # The same WBC with MuJoCo in the loop: measured strokes, loops closed by MuJoCo.
        "mujoco_peak_elbow_velocity": {
            "value": mj.peak_elbow_velocity,
            "unit": "rad/s",
            "thesis": None,
        },
        "mujoco_peak_actuator_velocity": {
            "value": mj.peak_actuator_velocity,
            "unit": "m/s",
            "thesis": 0.266,
        },
        "mujoco_command_acceleration_limit": {
            "value": ELBOW_ACCELERATION_LIMIT,
            "unit": "m/s^2",
            "thesis": None,
        },
        "mujoco_peak_commanded_actuator_velocity": {
            "value": mj.peak_command_velocity,
            "unit": "m/s",
            "thesis": None,
        },
        "mujoco_loop_residual_max": {"value": mj.loop_residual, "unit": "m", "thesis": None},
        "mujoco_step_violation_max": {"value": mj.step_violation, "unit": "m", "thesis": None},
        "mujoco_mapping_residual_max": {"value": mj.mapping_residual, "unit": "m", "thesis": None},
        "mujoco_hand_error_rms": {"value": mj.ee_error_rms, "unit": "m", "thesis": None},
    }
    checks = {
        "hybrid_actuators_inside_box_every_cycle": h.inside_box
        and bool(np.max(np.abs(h.actuator_velocity)) <= limit_u + 1e-7),
        "serial_inside_conservative_box_every_cycle": s.inside_box and s_peak <= limit_y + 1e-7,
        "serial_actuator_never_exceeds_its_limit": bool(
            np.max(np.abs(s.actuator_velocity)) <= limit_u + 1e-6
        ),
        "hybrid_exceeds_conservative_elbow_limit": h_peak > limit_y,
        "hybrid_elbow_at_least_1_5x_faster": h_peak > 1.5 * s_peak,
        "no_solver_fallbacks": s.fallbacks == 0 and h.fallbacks == 0,
        "mujoco_commands_inside_actuator_box": mj.peak_command_velocity <= limit_u + 1e-7,
        "mujoco_measured_actuator_inside_box": mj.peak_actuator_velocity <= limit_u,
        "mujoco_mapping_closes_measured_loops": mj.mapping_residual < 1e-9,
        "mujoco_loops_closed_to_1e-9_every_step": mj.loop_residual < 1e-9,
        "mujoco_elbow_beats_conservative_limit": mj.peak_elbow_velocity > limit_y,
    }
    return {"metrics": metrics, "checks": checks}


# -- hybrid-cost (table 6.4, fig. 6.13) -----------------------------------------------
def _cost_spec(robot, scene_type: str) -> ControllerSpec:
    """The cost-table controller: CoM and pelvis orientation on the legs, the hand on the arm.

    ``scene_type`` is a scene name of :data:`wbc.scenes.SCENES`; the feet are rigid
    contacts of the legs.
    """
    if robot.floating_base:
        tasks = [
            {"name": "com", "type": "com"},
            {
                "name": "pelvis",
                "type": "cartesian",
                "root": "world",
                "tip": "pelvis",
                "weights": [0, 0, 0, 1, 1, 1],
            },
        ]
        contacts = list(FEET)
    else:
        tasks = [{"name": "hand", "type": "cartesian", "root": "world", "tip": "hand"}]
        contacts = []
    return ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "tasks": tasks,
            "contacts": contacts,
            "scene": {"type": scene_type},
            "solver": {"type": "qp", "settings": {"eps_abs": EPS_ABS}},
        }
    )


def _timed_cycles(wbc, cycles: int, velocities: np.ndarray, update) -> tuple[list, np.ndarray]:
    """Time ``cycles`` calls of ``update()`` plus the solve; return the times (s), last ``x``.

    Before each timed part every task's reference moves and ``velocities`` (a view into
    the velocity vector that ``update`` reads) is redrawn (standard deviation 0.01,
    seed 0), outside the timer.
    """
    tasks = list(wbc.tasks.values())
    rng = np.random.default_rng(0)
    times, x = [], None
    for k in range(cycles):
        for task in tasks:
            task.set_reference(0.05 * np.sin(0.01 * k + np.arange(task.dim)))
        velocities[:] = 0.01 * rng.standard_normal(len(velocities))
        t0 = time.perf_counter()
        update()
        x = wbc.solver.solve(wbc.scene.build_problem())
        times.append(time.perf_counter() - t0)
    return times, x


def _cost_case(robot_name: str, kind: str, scene_type: str, cycles: int) -> dict:
    robot = hybrid.load(robot_name)
    target = robot if kind == "hybrid" else robot.serial
    kin = hybrid.ClosedLoopKinematics(robot) if kind == "hybrid" else None
    scene_name = "actuation_velocity" if scene_type == "velocity" else "actuation_tsid"
    wbc = build(_cost_spec(target, scene_name), target)
    model, solver = wbc.model, wbc.solver
    q = target.q0.copy()
    u = q[target.actuated_q].copy()
    ud = np.zeros(model.nv)
    state = {"q": q}

    def update() -> None:
        if kin is not None:
            # The robot reports actuator positions: closing the loops (u ↦ q) is part of
            # the update.
            state["q"] = model.update_actuators(u, ud, state["q"]).q
        else:
            model.update(q, ud)

    times, x = _timed_cycles(wbc, cycles, ud[model.n_base :], update)
    p = wbc.scene.problem
    r = robot
    n_tree = target.nv
    n_ind = r.n_independent
    return {
        "robot": robot_name,
        "model": kind,
        "wbc": "(6.1)" if scene_type == "velocity" else "(6.3)",
        "N_n": int(n_tree),
        "N_m": int(n_ind),
        "N_p": int(r.n_actuators),
        "N_q": int(p.n),
        "N_c": int(p.A.shape[0]),
        "median_us": float(np.median(times) * 1e6),
        "p99_us": float(np.percentile(times, 99) * 1e6),
        "n": cycles,
        "fallbacks": solver.fallback_count,
        "x_finite": bool(np.isfinite(x).all()),
    }


def _library_case(robot_name: str, scene_type: str, cycles: int) -> dict:
    """The library's own tree-type scene on the serial abstraction, for reference."""
    serial = hybrid.load(robot_name).serial
    scene_name = "velocity_qp" if scene_type == "velocity" else "acceleration_tsid"
    wbc = build(_cost_spec(serial, scene_name), serial)
    q = serial.q0.copy()
    qd = np.zeros(serial.nv)
    actuated = qd[len(qd) - len(serial.actuated_joints) :]
    times, _ = _timed_cycles(wbc, cycles, actuated, lambda: wbc.model.update(q, qd))
    return {
        "median_us": float(np.median(times) * 1e6),
        "N_q": int(wbc.scene.problem.n),
        "fallbacks": wbc.solver.fallback_count,
    }


def cost_table(cycles: int = 300) -> list[dict]:
    """Cycle times of serial and hybrid models for both scenes and both robots (table 6.4)."""
    rows = []
    for name in ("hybrid_elbow_arm", "hybrid_ankle_legs"):
        for scene_type in ("velocity", "tsid"):
            for kind in ("serial", "hybrid"):
                rows.append(_cost_case(name, kind, scene_type, cycles))
    return rows


def run_cost(out_dir: Path, quick: bool = False) -> dict:
    """Cycle time hybrid vs serial model for the same tasks (table 6.4, fig. 6.13)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = cost_table(60 if quick else 400)
    _save_json(out_dir, "cost.json", {"rows": rows})
    metrics, checks = {}, {}
    ratios = []
    for i in range(0, len(rows), 2):
        s, h = rows[i], rows[i + 1]
        key = f"{s['robot']}/{'velocity' if s['wbc'] == '(6.1)' else 'tsid'}"
        ratio = h["median_us"] / s["median_us"]
        ratios.append(ratio)
        metrics[f"{key}/serial_us"] = {"value": s["median_us"], "unit": "us", "thesis": None}
        metrics[f"{key}/hybrid_us"] = {"value": h["median_us"], "unit": "us", "thesis": None}
        metrics[f"{key}/ratio"] = {"value": ratio, "unit": "1", "thesis": "1.2-2.5"}
        metrics[f"{key}/N_n_serial_hybrid"] = {
            "value": [s["N_n"], h["N_n"]],
            "unit": "dof",
            "thesis": None,
        }
        metrics[f"{key}/N_q_N_c"] = {"value": [h["N_q"], h["N_c"]], "unit": "1", "thesis": None}
        lib = _library_case(
            s["robot"], "velocity" if s["wbc"] == "(6.1)" else "tsid", max(rows[i]["n"], 30)
        )
        metrics[f"{key}/library_serial_us"] = {
            "value": lib["median_us"],
            "unit": "us",
            "thesis": None,
        }
        metrics[f"{key}/hybrid_over_library"] = {
            "value": h["median_us"] / lib["median_us"],
            "unit": "1",
            "thesis": "1.2-2.5",
        }
        checks[f"{key}/same_qp_size"] = (s["N_q"], s["N_c"]) == (h["N_q"], h["N_c"])
        checks[f"{key}/library_same_qp_size"] = lib["N_q"] == h["N_q"]
        checks[f"{key}/solved_without_fallback"] = (
            s["fallbacks"] == 0 and h["fallbacks"] == 0 and s["x_finite"] and h["x_finite"]
        )
    metrics["ratio_min"] = {"value": float(min(ratios)), "unit": "1", "thesis": 1.2}
    metrics["ratio_max"] = {"value": float(max(ratios)), "unit": "1", "thesis": 2.5}
    case = np.arange(len(ratios))
    serial_us = np.array([r["median_us"] for r in rows[::2]])
    hybrid_us = np.array([r["median_us"] for r in rows[1::2]])
    _plot(
        out_dir,
        "cost.png",
        [
            ("cycle time (us)", [(case, serial_us, "serial"), (case, hybrid_us, "hybrid")]),
        ],
    )
    return {"metrics": metrics, "checks": checks}
