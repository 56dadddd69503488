# Live controller of the example session hybrid_ankle_legs_squat (hybrid_ankle_legs, root frame world).
robot: hybrid_ankle_legs
rate_hz: 250.0
tasks:
- name: world~pelvis
  type: cartesian
  root: world
  tip: pelvis
  weights: [0.0, 0.0, 1.0, 1.0, 1.0, 1.0]
  priority: 0
  activation: 1.0
  controller:
    type: pose
    velocity:
      kp: 4.0
      max_output: [0.5, 0.5, 0.5, 1.5, 1.5, 1.5]
    acceleration:
      kp: 100.0
      max_output: [5.0, 5.0, 5.0, 15.0, 15.0, 15.0]
    target: current
- name: avoid~pelvis
  type: cartesian
  root: world
  tip: pelvis
  weights: [10.0, 10.0, 10.0, 0.0, 0.0, 0.0]
  priority: 0
  activation: 1.0
  controller:
    type: field
    velocity: {kp: 1.0, influence_distance: 0.15, max_output: 0.5}
    acceleration: {kp: 1.0, influence_distance: 0.15, max_output: 0.5, damping: 8.0}
    target: current
- name: posture
  type: joint
  joints: actuated
  weights: 0.001
  priority: 0
  activation: 1.0
  controller:
    type: joint
    velocity: {kp: 1.0}
    acceleration: {kp: 1.0}
    target: default
- name: com
  type: com
  weights: [10.0, 10.0, 0.0]
  priority: 0
  activation: 1.0
  controller:
    type: com
    acceleration: {kp: 100.0}
    target: current
- name: limits
  type: joint
  joints: actuated
  weights: 20.0
  priority: 0
  activation: 1.0
  controller:
    type: joint_limits
    acceleration:
      kp: 1.0
      influence_distance: [0.15, 0.15, 0.15, 0.15, 0.00595, 0.00595, 0.15, 0.15, 0.15,
        0.15, 0.00595, 0.00595]
      kv: 20.0
    target: current
contacts: [left_sole, right_sole]
locked_joints: []
limits: {}
scene:
  type: actuation_tsid
  settings: {}
solver:
  type: qp
  settings: {}
loop: {}
