# A 5-dof arm with a slider-crank elbow (RH5v2-like), built by the project
# (robots/hybrid/elbow_arm.py): the mechanism holds tree, loop, frames, posture and gains.
name: hybrid_elbow_arm
builder: hybrid_elbow_arm
driven_frames: [hand]
# five joints: the hand's position and two of its rotations; it turns freely about its
# own x axis (near vertical in the default posture) as the shoulder swings it sideways
driven_tasks:
  hand: {weights: [1.0, 1.0, 1.0, 0.0, 1.0, 1.0], ref_frame: tip}
controller: {scene: actuation_velocity, solver: qp}
