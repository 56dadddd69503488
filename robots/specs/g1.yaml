# Unitree G1 (stands in for the RH5 humanoid of thesis 4.6 and 6.3).
name: g1
description: Unitree G1 humanoid, 29 dof, floating base
urdf: {example_robot_data: g1_description/urdf/g1_29dof_rev_1_0.urdf}
floating_base: true
frames:
  world: universe
  pelvis: pelvis
  torso: torso_link
  left_foot: left_sole
  right_foot: right_sole
  left_hand: left_rubber_hand
  right_hand: right_rubber_hand
driven_frames: [left_hand, right_hand]
# centre of the four contact spheres' bottoms, in the ankle-roll frame
offset_frames:
  left_sole: {link: left_ankle_roll_link, xyz: [0.035, 0.0, -0.035]}
  right_sole: {link: right_ankle_roll_link, xyz: [0.035, 0.0, -0.035]}
contacts:
  left_sole: {half_size: [0.085, 0.03]}
  right_sole: {half_size: [0.085, 0.03]}
posture:
  joints:
    left_hip_pitch_joint: -0.15
    left_knee_joint: 0.35
    left_ankle_pitch_joint: -0.20
    right_hip_pitch_joint: -0.15
    right_knee_joint: 0.35
    right_ankle_pitch_joint: -0.20
    left_shoulder_pitch_joint: 0.2
    left_shoulder_roll_joint: 0.25
    left_elbow_joint: 0.9
    right_shoulder_pitch_joint: 0.2
    right_shoulder_roll_joint: -0.25
    right_elbow_joint: 0.9
  rest_on: [left_sole, right_sole]
  clearance: 0.0005
armature: 0.02
gains:
  kp: 60.0
  kv: 2.0
  groups:
    - {joints_containing: [hip, knee, ankle, waist], kp: 250.0, kv: 8.0}
controller: {scene: acceleration_tsid, solver: qp}
