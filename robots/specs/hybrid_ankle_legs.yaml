# Two legs with RH5-like parallel ankles, built by the project (robots/hybrid/ankle_legs.py):
# the mechanism holds the spanning tree, its loops, frames, contacts, posture and gains.
name: hybrid_ankle_legs
builder: hybrid_ankle_legs
floating_base: true
driven_frames: [left_foot, right_foot]
controller: {scene: actuation_tsid, solver: qp}
