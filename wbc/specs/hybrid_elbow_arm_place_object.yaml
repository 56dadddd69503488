# Live controller of the example session hybrid_elbow_arm_place_object (hybrid_elbow_arm, root frame base).
robot: hybrid_elbow_arm
rate_hz: 250.0
tasks:
- name: base~hand
  type: cartesian
  root: base
  tip: hand
  ref_frame: hand
  weights: [1.0, 1.0, 1.0, 0.0, 1.0, 1.0]
  priority: 0
  activation: 1.0
  controller:
    type: pose
    velocity:
      kp: 4.0
      max_output: [0.5, 0.5, 0.5, 1.5, 1.5, 1.5]
    acceleration:
      kp: 16.0
      max_output: [5.0, 5.0, 5.0, 15.0, 15.0, 15.0]
    target: current
- name: avoid~hand
  type: cartesian
  root: base
  tip: hand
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
contacts: []
locked_joints: []
limits: {}
scene:
  type: actuation_velocity
  settings: {}
solver:
  type: qp
  settings: {}
loop: {}
