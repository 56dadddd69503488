# One Franka Emika Panda arm (stands in for the KUKA iiwa of thesis fig. 1.1, 5.3).
name: panda
description: one 7-dof Franka Emika Panda arm with its parallel gripper
urdf: {example_robot_data: panda_description/urdf/panda.urdf}
floating_base: false
frames: {world: universe, base: panda_link0, hand: panda_hand_tcp}
driven_frames: [hand]
posture:
  joints:
    panda_joint1: 0.0
    panda_joint2: -0.785398
    panda_joint3: 0.0
    panda_joint4: -2.35619
    panda_joint5: 0.0
    panda_joint6: 1.5707
    panda_joint7: 0.785398
    panda_finger_joint1: 0.02
    panda_finger_joint2: 0.02
armature: 0.1
gains: {kp: 400.0, kv: 40.0}
controller: {scene: velocity_qp, solver: qp}
