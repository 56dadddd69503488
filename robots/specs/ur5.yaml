# Universal Robots UR5, 6 dof (example-robot-data's ur_description).
name: ur5
description: Universal Robots UR5 arm, 6 dof
urdf: {example_robot_data: ur_description/urdf/ur5_joint_limited_robot.urdf}
floating_base: false
frames: {world: universe, base: base_link, hand: tool0}
driven_frames: [hand]
posture:
  joints:
    shoulder_pan_joint: 0.0
    shoulder_lift_joint: -1.2
    elbow_joint: 1.5
    wrist_1_joint: -1.87
    wrist_2_joint: -1.5708
    wrist_3_joint: 0.0
armature: 0.1
gains: {kp: 400.0, kv: 40.0}
controller: {scene: velocity_qp, solver: qp}
