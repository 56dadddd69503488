# A 5-dof arm with a slider-crank elbow (RH5v2-like), built by the project
# (robots/hybrid/elbow_arm.py): the mechanism holds tree, loop, frames, posture and gains.
name: hybrid_elbow_arm
builder: hybrid_elbow_arm
driven_frames: [hand]
controller: {scene: actuation_velocity, solver: qp}
