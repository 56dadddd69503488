# Two UR5 arms on a table: a dual-arm workcell composed of example-robot-data's UR5.
name: dual_ur5
description: two UR5 arms on a table (dual-arm workcell), 12 dof
composition:
  links:
    - {name: workcell}
    - name: table
      box: {size: [1.0, 1.4, 0.05], xyz: [0.35, 0.0, 0.725], mass: 30.0}
    - {name: base}
  joints:
    - {name: table_joint, parent: workcell, child: table}
    - {name: base_joint, parent: table, child: base, xyz: [0.0, 0.0, 0.75]}
  mounts:
    - urdf: {example_robot_data: ur_description/urdf/ur5_joint_limited_robot.urdf}
      prefix: left_
      parent: base
      joint: left_mount
      xyz: [0.0, 0.4, 0.0]
    - urdf: {example_robot_data: ur_description/urdf/ur5_joint_limited_robot.urdf}
      prefix: right_
      parent: base
      joint: right_mount
      xyz: [0.0, -0.4, 0.0]
floating_base: false
frames:
  world: universe
  base: base
  left_hand: left_tool0
  right_hand: right_tool0
driven_frames: [left_hand, right_hand]
# the hands in front of the table's middle, about 0.5 m apart (the UR5's tool sits
# 0.11 m to the side of its shoulder, hence the unequal pans)
posture:
  joints:
    left_shoulder_pan_joint: -0.4
    left_shoulder_lift_joint: -1.2
    left_elbow_joint: 1.5
    left_wrist_1_joint: -1.87
    left_wrist_2_joint: -1.5708
    left_wrist_3_joint: 0.0
    right_shoulder_pan_joint: 0.05
    right_shoulder_lift_joint: -1.2
    right_elbow_joint: 1.5
    right_wrist_1_joint: -1.87
    right_wrist_2_joint: -1.5708
    right_wrist_3_joint: 0.0
armature: 0.1
gains: {kp: 400.0, kv: 40.0}
controller: {scene: velocity_qp, solver: qp}
