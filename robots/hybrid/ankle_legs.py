"""``hybrid_ankle_legs``: two legs on a floating pelvis with RH5-like parallel ankles.

Each ankle is a 2-dof orientational parallel mechanism in the manner of RH5's
2SPRR+1U (thesis fig. 6.6): the foot hangs on a universal joint (pitch, then roll)
under the shank, and two linear actuators, each on a cardan joint at the shank,
push on points of the foot behind the ankle, one on each side. Moving both
actuators in the same direction pitches the foot, in opposite directions rolls it.
The loop closes where the rod end meets the foot (a spherical joint: a 3D point
constraint).

Per leg: hip yaw, roll, pitch and knee (actuated, also independent), ankle pitch and
roll (independent, passive), and per actuator two cardan joints (passive) and the
prismatic stroke (actuated): ``N_n = 6 + 2·12 = 30``, ``N_m = 6 + 12 = 18``,
``N_p = 12`` (the floating base counts in ``N_n`` and ``N_m``, cf. table 6.4).
"""

from __future__ import annotations

import numpy as np

from .description import Joint, Link, Loop, Mechanism, Shape, limb, serial_chain

THIGH = 0.50  # m
SHANK = 0.50  # m
HIP_Y = 0.10  # m, lateral hip offset
ROD_TOP = 0.30  # m, actuator cardan above the ankle centre
LEVER_X = -0.05  # m, foot attachment behind the ankle axis
LEVER_Y = 0.035  # m, foot attachment beside the ankle axis
LEVER_Z = -0.03  # m, foot attachment below the ankle axis
ROD_LENGTH = ROD_TOP - LEVER_Z  # m, cardan to foot point at zero stroke
SOLE_Z = -0.075  # m, sole below the ankle centre
STROKE = (-0.035, 0.0245)  # m, actuator box in actuation space (cf. table in 6.3.4)
ACT_VELOCITY = 0.15  # m/s
ACT_FORCE = 4000.0  # N
SERVO_KP_PRISMATIC, SERVO_KV_PRISMATIC = 2.0e5, 4.0e3  # N/m, N·s/m
SERVO_KP_REVOLUTE, SERVO_KV_REVOLUTE = 4.0e3, 150.0  # N·m/rad, N·m·s/rad

#: Conservative independent-joint box of the serial abstraction: the largest pitch
#: interval that keeps every actuator in ``STROKE`` for every roll in ±ROLL_SERIAL
#: (computed with the closed-loop mapping; ``tests/hybrid`` checks both properties).
ROLL_SERIAL = 0.10  # rad
PITCH_SERIAL = (-0.5180, 0.5750)  # rad


def _leg(side: str, s: float) -> tuple[list[Link], list[Joint], list[Loop]]:
    grey, blue, dark = (0.75, 0.75, 0.8, 1.0), (0.3, 0.45, 0.8, 1.0), (0.25, 0.25, 0.3, 1.0)
    links = [
        Link(
            f"{side}_hip_yaw_link",
            1.0,
            (0, 0, -0.03),
            (0.08, 0.08, 0.08),
            (Shape("sphere", (0.05,), rgba=grey),),
        ),
        Link(f"{side}_hip_roll_link", 1.0, (0, 0, 0), (0.08, 0.08, 0.08)),
        limb(f"{side}_thigh", 5.0, -0.18, 0.1, THIGH, 0.045, blue),
        limb(f"{side}_shank", 3.0, -0.17, 0.09, SHANK, 0.04, blue),
        Link(f"{side}_ankle_cross", 0.1, (0, 0, 0), (0.03, 0.03, 0.03)),
        Link(
            f"{side}_foot",
            1.2,
            (0.03, 0, -0.05),
            (0.22, 0.1, 0.04),
            (Shape("box", (0.22, 0.10, 0.03), (0.03, 0, SOLE_Z + 0.015), rgba=dark, collide=True),),
        ),
    ]
    # Mechanical stops of the universal joint (the ankle rows) lie beyond what the
    # actuators reach.
    origins = {
        "hip_yaw": (0, s * HIP_Y, -0.06),
        "knee": (0, 0, -THIGH),
        "ankle_pitch": (0, 0, -SHANK),
    }
    chain = (  # joint, child link, axis, limits (rad), velocity (rad/s), effort (N·m), actuated
        ("hip_yaw", "hip_yaw_link", (0, 0, 1), (-0.6, 0.6), 6.0, 150.0, True),
        ("hip_roll", "hip_roll_link", (1, 0, 0), (-0.5, 0.5), 6.0, 200.0, True),
        ("hip_pitch", "thigh", (0, 1, 0), (-2.0, 0.6), 6.0, 250.0, True),
        ("knee", "shank", (0, 1, 0), (0.0, 2.4), 6.0, 300.0, True),
        ("ankle_pitch", "ankle_cross", (0, 1, 0), (-1.2, 1.2), 20.0, 400.0, False),
        ("ankle_roll", "foot", (1, 0, 0), (-1.0, 1.0), 20.0, 400.0, False),
    )
    joints = serial_chain("pelvis", chain, origins, prefix=f"{side}_")
    loops = []
    for i, ey in ((1, LEVER_Y), (2, -LEVER_Y)):
        a = f"{side}_act{i}"
        links += [
            Link(f"{a}_cardan", 0.05, (0, 0, 0), (0.02, 0.02, 0.02)),
            Link(
                f"{a}_cylinder",
                0.35,
                (0, 0, 0.06),
                (0.03, 0.03, 0.15),
                (Shape("cylinder", (0.015, 0.15), (0, 0, 0.075), rgba=grey),),
            ),
            # The rod frame's z axis points down the actuator: +stroke extends it.
            Link(
                f"{a}_rod",
                0.15,
                (0, 0, 0.2),
                (0.015, 0.015, 0.15),
                (Shape("cylinder", (0.008, 0.16), (0, 0, ROD_LENGTH - 0.08), rgba=dark),),
            ),
        ]
        joints += [
            Joint(
                f"{a}_rx",
                "revolute",
                f"{side}_shank",
                f"{a}_cardan",
                (1, 0, 0),
                xyz=(LEVER_X, ey, -SHANK + ROD_TOP),
                rpy=(np.pi, 0.0, 0.0),
                lower=-0.8,
                upper=0.8,
                velocity=20.0,
                effort=100.0,
            ),
            Joint(
                f"{a}_ry",
                "revolute",
                f"{a}_cardan",
                f"{a}_cylinder",
                (0, 1, 0),
                lower=-0.8,
                upper=0.8,
                velocity=20.0,
                effort=100.0,
            ),
            Joint(
                f"{a}",
                "prismatic",
                f"{a}_cylinder",
                f"{a}_rod",
                (0, 0, 1),
                lower=STROKE[0],
                upper=STROKE[1],
                velocity=ACT_VELOCITY,
                effort=ACT_FORCE,
                actuated=True,
            ),
        ]
        loops.append(
            Loop(
                f"{a}_loop", f"{a}_rod", (0, 0, ROD_LENGTH), f"{side}_foot", (LEVER_X, ey, LEVER_Z)
            )
        )
    return links, joints, loops


def mechanism() -> Mechanism:
    """Return the description of ``hybrid_ankle_legs``."""
    links = [
        Link(
            "pelvis",
            30.0,
            (0, 0, 0.35),
            (0.25, 0.35, 0.5),
            (
                Shape("box", (0.16, 0.30, 0.10), (0, 0, 0), rgba=(0.5, 0.5, 0.55, 1.0)),
                Shape("box", (0.20, 0.32, 0.45), (0, 0, 0.28), rgba=(0.6, 0.6, 0.65, 1.0)),
            ),
        ),
    ]
    joints, loops = [], []
    for side, s in (("left", 1.0), ("right", -1.0)):
        lk, jt, lp = _leg(side, s)
        links += lk
        joints += jt
        loops += lp
    posture = {}
    for side in ("left", "right"):
        posture.update(
            {
                f"{side}_hip_pitch": -0.15,
                f"{side}_knee": 0.30,
                f"{side}_ankle_pitch": -0.15,
            }
        )
    serial_limits = {}
    for side in ("left", "right"):
        serial_limits[f"{side}_ankle_pitch"] = PITCH_SERIAL
        serial_limits[f"{side}_ankle_roll"] = (-ROLL_SERIAL, ROLL_SERIAL)
    # Joint-level servos as on RH5 (6.2.2), kv/kp = 20 ms (prismatic) and 37.5 ms
    # (revolute). As position servos alone they lag under the body's weight and the
    # MuJoCo squat (experiment hybrid-squat) tips over at the bottom; with the static
    # feed-forward of the actuation-space dynamics (PD + feed-forward, 6.2.2) the lag is
    # small and it stands (much stiffer servos without feed-forward did too).
    kp, kv = {}, {}
    for j in joints:
        if j.actuated:
            kp[j.name] = SERVO_KP_PRISMATIC if j.kind == "prismatic" else SERVO_KP_REVOLUTE
            kv[j.name] = SERVO_KV_PRISMATIC if j.kind == "prismatic" else SERVO_KV_REVOLUTE
    return Mechanism(
        name="hybrid_ankle_legs",
        description="two legs on a floating pelvis, RH5-like parallel ankles with two "
        "linear actuators each (thesis fig. 6.6)",
        root="pelvis",
        links=tuple(links),
        joints=tuple(joints),
        loops=tuple(loops),
        floating_base=True,
        frames={
            "world": "universe",
            "pelvis": "pelvis",
            "left_foot": "left_sole",
            "right_foot": "right_sole",
        },
        extra_frames={
            "left_sole": ("left_foot", (0.03, 0.0, SOLE_Z)),
            "right_sole": ("right_foot", (0.03, 0.0, SOLE_Z)),
        },
        contact_frames={"left_sole": (0.11, 0.05), "right_sole": (0.11, 0.05)},
        posture=posture,
        kp=kp,
        kv=kv,
        serial_limits=serial_limits,
    )
