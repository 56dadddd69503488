"""The standing controller: torque-mode WBC of a robot on both feet (2.16, 4.13).

One weighted level of the ``acceleration_tsid`` scene: the CoM (weight 10, PD with
K_p = 100 1/s²), the torso orientation in the world (weight 5), one 6-D task per
hand (weight 1) and a joint posture (weak on the legs, stiffer on the small-range
waist so the arms follow the hands), plus joint-limit avoidance on acceleration
level. The soles are rigid contacts with a friction pyramid (μ = 0.7), the centre
of pressure 1 cm inside each sole and a contact-pose feedback that keeps an
unloaded foot in place; torques stay within the effort limits. The torque loop
sends τ as feed-forward plus a low-gain joint PD (section 6.2.2).

Thesis 4.13 poses the CoM as a hard equality of a velocity QP on RH5's stiff
position-controlled joints. On g1's servos (ankle stiffness about twice the
robot's gravity stiffness m g h) a velocity loop closed on the measured CoM
excites the lightly damped sway of the compliant ankles and falls, and one open on
the integrated reference tips over once the knees bend; the torque loop measures
the sway and damps it.
"""

from __future__ import annotations

import numpy as np

from robots import Robot

from .bindings import CartesianBinding, JointBinding
from .com import CoMBinding
from .composition import WholeBodyController, build
from .sim import Simulation
from .spec import ControllerSpec
from .torque_loop import TorqueLoop

__all__ = ["FEET", "HAND_KP", "StandingController", "joint_limits_task", "standing_spec"]

#: task frames of the soles, the only contacts of the standing robot
FEET = ("left_foot", "right_foot")
#: P gain of the hand tasks (1/s²): carried objects are not in the model, and their
#: weight costs a hand about g·m/(m_arm K_p) of position error
HAND_KP = 400.0


def joint_limits_task(influence_distance: float | list[float] = 0.15) -> dict:
    """The joint-limit avoidance task ``limits`` of a standing robot, as a spec entry.

    Every actuated joint, weight 20, on acceleration level: a repulsive PD within
    ``influence_distance`` (rad, or m on a prismatic actuator; one or one per joint) of a limit
    (``joint_limits`` controller), damped with K_v = 20 1/s.
    """
    return {
        "name": "limits",
        "type": "joint",
        "joints": "actuated",
        "weights": 20.0,
        "controller": {
            "type": "joint_limits",
            "acceleration": {"kp": 1.0, "influence_distance": influence_distance, "kv": 20.0},
        },
    }


def standing_spec(robot: Robot, hands: tuple[str, ...], rate_hz: float) -> ControllerSpec:
    """The :class:`ControllerSpec` of the standing controller of ``robot``.

    Args:
        robot: a floating-base catalog robot with the sole frames of :data:`FEET`.
        hands: hand task frames driven by Cartesian tasks (world targets).
        rate_hz: control rate (Hz).
    """
    joints = robot.actuated_joints
    # legs and waist by their joint names: g1's hip/knee/ankle and waist, Talos's leg and
    # torso; a leg left at the arms' weak posture lets the pelvis wander under the CoM
    leg = np.array([any(k in j for k in ("hip", "knee", "ankle", "leg")) for j in joints])
    waist = np.array([j.startswith(("waist", "torso")) for j in joints])
    posture_w = np.where(leg, 0.1, np.where(waist, 1.0, 0.02))

    def acc(kp: float) -> dict:
        return {"acceleration": {"kp": kp}}

    tasks = [
        {
            "name": "com",
            "type": "com",
            "weights": [10.0, 10.0, 1.0],
            "controller": {"type": "com", **acc(100.0)},
        },
        {
            "name": "torso",
            "type": "cartesian",
            "root": "world",
            "tip": "torso",
            "weights": [0.0, 0.0, 0.0, 5.0, 5.0, 5.0],
            "controller": {"type": "pose", **acc(100.0)},
        },
        *[
            {
                "name": h,
                "type": "cartesian",
                "root": "world",
                "tip": h,
                "ref_frame": "world",
                "controller": {"type": "pose", **acc(HAND_KP)},
            }
            for h in hands
        ],
        {
            "name": "posture",
            "type": "joint",
            "joints": "actuated",
            "weights": posture_w.tolist(),
            "controller": {"type": "joint", "target": "default", **acc(50.0)},
        },
        joint_limits_task(),
    ]
    return ControllerSpec.from_dict(
        {
            "robot": robot.name,
            "rate_hz": rate_hz,
            "tasks": tasks,
            "contacts": list(FEET),
            "scene": {
                "type": "acceleration_tsid",
                "settings": {"reduced": True, "contact_gains": [400.0, 40.0]},
            },
            "solver": {"type": "qp", "settings": {"eps_abs": 1e-6}},
        }
    )


class StandingController:
    """The standing controller of :func:`standing_spec`, built and ready to loop.

    Args:
        robot: the catalog robot (floating base, sole contact frames).
        sim: its simulation.
        hands: hand task frames driven by Cartesian tasks.
        rate: control rate (Hz).

    Attributes:
        wbc: the built controller.
        model: the robot model of the scene.
        scene: the scene.
        hand_bindings: hand task frame → its binding (world pose targets).
        com_binding: the CoM binding.
        torso_binding: the torso orientation binding.
        posture: the posture binding.
        bindings: every binding, in task order.
    """

    def __init__(self, robot: Robot, sim: Simulation, hands: tuple[str, ...], rate: float):
        self.sim = sim
        self.rate = float(rate)
        # The contacts must rest on the floor in the state the scene is made in: the
        # model starts at the default posture.
        self.wbc: WholeBodyController = build(standing_spec(robot, tuple(hands), rate), robot)
        self.model = self.wbc.model
        self.scene = self.wbc.scene
        b = self.wbc.bindings
        self.com_binding: CoMBinding = b["com"]
        self.torso_binding: CartesianBinding = b["torso"]
        self.hand_bindings: dict[str, CartesianBinding] = {h: b[h] for h in hands}
        self.posture: JointBinding = b["posture"]
        self.limits = b["limits"]
        self.bindings = list(b.values())

    def make_loop(self) -> TorqueLoop:
        """Return a torque loop with a fresh solver, anchored at the simulation's state."""
        self.wbc.new_solver()
        return self.wbc.make_loop(self.sim, self.rate)

    def hold(self, q: np.ndarray, com_xy) -> None:
        """Hold posture and torso orientation of ``q`` and the CoM at ``com_xy`` (m, world).

        The CoM keeps its height in ``q``.
        """
        model, robot = self.model, self.model.robot
        model.update(q)
        com = model.com().copy()
        com[:2] = com_xy
        self.com_binding.set_target(position=com, velocity=np.zeros(3))
        self.torso_binding.set_target(pose=model.frame_pose("torso"), twist=np.zeros(6))
        self.posture.set_target(q=q[robot.actuated_q])
