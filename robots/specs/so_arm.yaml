# SO-100, the 5-dof arm (and gripper) of the LeRobot community (example-robot-data's so100).
name: so_arm
description: SO-100 arm (LeRobot), 5 dof and a gripper jaw
urdf: {example_robot_data: so_arm_description/urdf/so100.urdf}
floating_base: false
frames: {world: universe, base: so_base, hand: so_tcp}
driven_frames: [hand]
# Five joints cannot turn the hand about all three axes: the pan joint turns it about the
# vertical with the arm's plane, the flex joints pitch it in that plane, the wrist rolls it
# about its approach axis (the tcp's y). The turn about the tcp's x axis (across the
# approach axis, in the arm's plane) is left free, so the hand reaches its position.
driven_tasks:
  hand: {weights: [1.0, 1.0, 1.0, 0.0, 1.0, 1.0], ref_frame: tip}
# the URDF names a link and a joint "gripper" (and "base"): unique frames for the tasks
offset_frames:
  so_base: {link: base}
  so_tcp: {link: gripper, xyz: [0.0, -0.09, 0.0]}
posture:
  joints:
    shoulder_pan: 0.0
    shoulder_lift: 1.0
    elbow_flex: -1.2
    wrist_flex: 0.3
    wrist_roll: 0.0
    gripper: 0.2
# a 0.6 kg arm: light servos, small rotors
armature: 0.005
gains: {kp: 20.0, kv: 0.6}
controller: {scene: velocity_qp, solver: qp}
