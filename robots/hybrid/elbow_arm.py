"""``hybrid_elbow_arm``: a fixed-base arm whose elbow is a slider crank (RH5v2, fig. 6.7).

The elbow joint (independent, passive) is driven by a linear actuator that is hinged
to the upper arm behind the elbow and pushes on a crank point of the forearm (1-RRPR,
a planar loop). The stroke rate per elbow rate ``dl/dθ`` changes with the elbow
angle, so the admissible elbow velocity and torque are configuration dependent: the
elbow is fastest near the stretched arm and strongest when flexed by about 60–90°.

Joints: shoulder pitch, roll, yaw (actuated), elbow (independent), wrist pitch
(actuated), actuator hinge (passive) and stroke (actuated): ``N_n = 7``,
``N_m = N_p = 5``.
"""

from __future__ import annotations

import numpy as np

from .description import Joint, Link, Loop, Mechanism, Shape, limb, serial_chain

UPPER_ARM = 0.30  # m
FOREARM = 0.26  # m
HAND = 0.08  # m
HINGE = (-0.035, 0.22)  # m, actuator hinge (x, z) relative to the elbow, upper-arm frame
CRANK = 0.08  # m, crank radius on the forearm
CRANK_ANGLE = np.deg2rad(150.0)  # angle between hinge and crank directions, stretched arm
ACT_VELOCITY = 0.266  # m/s, actuator velocity box (thesis 6.3.4)
ACT_FORCE = 2000.0  # N
ELBOW_RANGE = (-2.3, 0.0)  # rad

#: The conservative elbow velocity of the serial abstraction: the actuator limit
#: divided by the largest stroke rate ``max |dl/dθ|`` over ``ELBOW_RANGE``
#: (``tests/hybrid`` recomputes it from the mapping).
ELBOW_VELOCITY_SERIAL = 3.32  # rad/s


def crank_point() -> np.ndarray:
    """Return the crank point (x, z) on the forearm, relative to the elbow (m)."""
    phi = np.arctan2(HINGE[0], HINGE[1]) + CRANK_ANGLE
    return CRANK * np.array([np.sin(phi), np.cos(phi)])


def mechanism() -> Mechanism:
    """Return the description of ``hybrid_elbow_arm``."""
    grey, blue, dark = (0.75, 0.75, 0.8, 1.0), (0.3, 0.45, 0.8, 1.0), (0.25, 0.25, 0.3, 1.0)
    bx, bz = crank_point()
    hinge = np.array([HINGE[0], -UPPER_ARM + HINGE[1]])
    d = np.array([bx, -UPPER_ARM + bz]) - hinge
    rod = float(np.linalg.norm(d))
    beta = float(np.arctan2(d[0], d[1]))
    links = (
        Link(
            "shoulder_base", 3.0, (0, 0, 0), (0.1, 0.1, 0.1), (Shape("sphere", (0.06,), rgba=grey),)
        ),
        Link("shoulder_pitch_link", 0.5, (0, 0, 0), (0.06, 0.06, 0.06)),
        Link("shoulder_roll_link", 0.5, (0, 0, 0), (0.06, 0.06, 0.06)),
        limb("upper_arm", 2.2, -0.15, 0.08, UPPER_ARM, 0.035, blue),
        limb("forearm", 1.2, -0.11, 0.07, FOREARM, 0.03, blue),
        Link(
            "hand",
            0.5,
            (0, 0, -0.05),
            (0.06, 0.08, 0.1),
            (Shape("box", (0.05, 0.08, 0.10), (0, 0, -0.05), rgba=dark),),
        ),
        Link(
            "elbow_act_cylinder",
            0.3,
            (0, 0, 0.06),
            (0.03, 0.03, 0.12),
            (Shape("cylinder", (0.014, 0.12), (0, 0, 0.06), rgba=grey),),
        ),
        Link(
            "elbow_act_rod",
            0.1,
            (0, 0, rod - 0.05),
            (0.012, 0.012, 0.1),
            (Shape("cylinder", (0.007, 0.12), (0, 0, rod - 0.06), rgba=dark),),
        ),
    )
    origins = {"elbow": (0, 0, -UPPER_ARM), "wrist_pitch": (0, 0, -FOREARM)}
    chain = (  # joint, child link, axis, limits (rad), velocity (rad/s), effort (N·m), actuated
        ("shoulder_pitch", "shoulder_pitch_link", (0, 1, 0), (-3.0, 1.0), 4.0, 120.0, True),
        ("shoulder_roll", "shoulder_roll_link", (1, 0, 0), (-1.5, 1.5), 4.0, 120.0, True),
        ("shoulder_yaw", "upper_arm", (0, 0, 1), (-2.0, 2.0), 4.0, 80.0, True),
        ("elbow", "forearm", (0, 1, 0), ELBOW_RANGE, 20.0, 200.0, False),
        ("wrist_pitch", "hand", (0, 1, 0), (-1.5, 1.5), 4.0, 30.0, True),
    )
    joints = (
        *serial_chain("shoulder_base", chain, origins),
        Joint(
            "elbow_act_hinge",
            "revolute",
            "upper_arm",
            "elbow_act_cylinder",
            (0, 1, 0),
            xyz=(hinge[0], 0, hinge[1]),
            rpy=(0.0, beta, 0.0),
            lower=-1.5,
            upper=1.5,
            velocity=20.0,
            effort=100.0,
        ),
        Joint(
            "elbow_act",
            "prismatic",
            "elbow_act_cylinder",
            "elbow_act_rod",
            (0, 0, 1),
            lower=-0.150,
            upper=0.003,
            velocity=ACT_VELOCITY,
            effort=ACT_FORCE,
            actuated=True,
        ),
    )
    loops = (
        Loop(
            "elbow_act_loop",
            "elbow_act_rod",
            (0.0, 0.0, rod),
            "forearm",
            (bx, 0.0, bz),
            planar_normal=1,
        ),
    )
    kp = {j.name: (1.0e5 if j.kind == "prismatic" else 600.0) for j in joints if j.actuated}
    kv = {j.name: (2.0e3 if j.kind == "prismatic" else 30.0) for j in joints if j.actuated}
    return Mechanism(
        name="hybrid_elbow_arm",
        description="a 5-dof arm whose elbow is a slider crank driven by a linear actuator "
        "(RH5v2 elbow, thesis fig. 6.7)",
        root="shoulder_base",
        links=links,
        joints=joints,
        loops=loops,
        floating_base=False,
        base_height=1.2,
        frames={"world": "universe", "base": "shoulder_base", "hand": "hand_tcp"},
        extra_frames={"hand_tcp": ("hand", (0.0, 0.0, -HAND))},
        posture={"shoulder_pitch": -0.5, "elbow": -1.4, "wrist_pitch": 0.0},
        kp=kp,
        kv=kv,
        serial_velocity={"elbow": ELBOW_VELOCITY_SERIAL},
        # RK4 keeps MuJoCo's soft loop within about 2e-7 m in fast punches at 1 kHz,
        # against 4e-5 m with implicitfast (its servos are soft enough for RK4).
        mj_integrator="RK4",
    )
