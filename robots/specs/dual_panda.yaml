# Two Panda arms on a table: the dual-arm workcell of thesis chapters 4 and 5 (iMRK).
name: dual_panda
description: two Panda arms on a table (dual-arm workcell), 14 arm dof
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
    - urdf: {example_robot_data: panda_description/urdf/panda.urdf}
      prefix: left_
      parent: base
      joint: left_mount
      xyz: [0.0, 0.35, 0.0]
    - urdf: {example_robot_data: panda_description/urdf/panda.urdf}
      prefix: right_
      parent: base
      joint: right_mount
      xyz: [0.0, -0.35, 0.0]
floating_base: false
frames:
  world: universe
  base: base
  left_hand: left_panda_hand_tcp
  right_hand: right_panda_hand_tcp
driven_frames: [left_hand, right_hand]
posture:
  joints:
    left_panda_joint1: -0.35
    left_panda_joint2: -0.785398
    left_panda_joint3: 0.0
    left_panda_joint4: -2.35619
    left_panda_joint5: 0.0
    left_panda_joint6: 1.5707
    left_panda_joint7: 0.785398
    left_panda_finger_joint1: 0.02
    left_panda_finger_joint2: 0.02
    right_panda_joint1: 0.35
    right_panda_joint2: -0.785398
    right_panda_joint3: 0.0
    right_panda_joint4: -2.35619
    right_panda_joint5: 0.0
    right_panda_joint6: 1.5707
    right_panda_joint7: 0.785398
    right_panda_finger_joint1: 0.02
    right_panda_finger_joint2: 0.02
armature: 0.1
gains: {kp: 400.0, kv: 40.0}
controller: {scene: velocity_qp, solver: qp}
