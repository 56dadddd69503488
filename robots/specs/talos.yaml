# PAL Robotics Talos humanoid, reduced model (32 dof), standing on torque-level TSID.
name: talos
description: PAL Robotics Talos humanoid (reduced), 32 dof, floating base
urdf: {example_robot_data: talos_data/robots/talos_reduced.urdf}
floating_base: true
frames:
  world: universe
  pelvis: base_link
  torso: torso_2_link
  left_foot: left_sole_link
  right_foot: right_sole_link
  left_hand: gripper_left_base_link
  right_hand: gripper_right_base_link
driven_frames: [left_hand, right_hand]
contacts:
  left_sole_link: {half_size: [0.09, 0.06]}
  right_sole_link: {half_size: [0.09, 0.06]}
# "half_sitting" of example-robot-data's talos.srdf
posture:
  joints:
    arm_left_1_joint: 0.25847
    arm_left_2_joint: 0.173046
    arm_left_3_joint: -0.0002
    arm_left_4_joint: -0.525366
    arm_left_7_joint: 0.1
    arm_right_1_joint: -0.25847
    arm_right_2_joint: -0.173046
    arm_right_3_joint: 0.0002
    arm_right_4_joint: -0.525366
    arm_right_7_joint: 0.1
    leg_left_3_joint: -0.411354
    leg_left_4_joint: 0.859395
    leg_left_5_joint: -0.448041
    leg_left_6_joint: -0.001708
    leg_right_3_joint: -0.411354
    leg_right_4_joint: 0.859395
    leg_right_5_joint: -0.448041
    leg_right_6_joint: -0.001708
    torso_2_joint: 0.006761
  rest_on: [left_sole_link, right_sole_link]
armature: 0.1
gains:
  kp: 300.0
  kv: 10.0
  groups:
    - {joints_containing: [leg, torso], kp: 3000.0, kv: 60.0}
    - {joints_containing: [gripper, head], kp: 30.0, kv: 1.0}
# a 90 kg robot on torque-level TSID: the posture holds legs and torso firmly, the arms
# follow the hands as lightly as the studio's default
controller:
  scene: acceleration_tsid
  solver: qp
  posture_kp: 100.0
  posture_weights:
    - {joints_containing: [leg, torso], weight: 1.0}
