# Two legs with RH5-like parallel ankles, built by the project (robots/hybrid/ankle_legs.py):
# the mechanism holds the spanning tree, its loops, frames, contacts, posture and gains.
name: hybrid_ankle_legs
builder: hybrid_ankle_legs
floating_base: true
# The feet stand on the floor (contacts): the gizmo drives the pelvis, which squats. Its
# height and orientation: across, the CoM over the feet places it.
driven_frames: [pelvis]
driven_tasks:
  pelvis: {weights: [0.0, 0.0, 1.0, 1.0, 1.0, 1.0]}
controller: {scene: actuation_tsid, solver: qp}
