"""Whole-body control library: controllers, tasks, scenes, solvers, robot model, control loop.

The four building blocks of ARC-OPT (thesis 6.2.1), one concept per module:

* ``wbc.robot_model.RobotModel`` — pinocchio kinematics/dynamics, updated once per cycle;
  relative poses, twists and Jacobians of (root, tip) chains in any ``ref_frame``.
* ``wbc.controllers`` — robot-agnostic feedback laws (Cartesian/joint PD, joint-limit
  avoidance, radial/planar potential fields).
* ``wbc.tasks`` — task configurations (``CartesianTask``, ``JointTask``) with per-cycle
  weights, activation and reference.
* ``wbc.scenes`` / ``wbc.solvers`` — build the (hierarchical) QP of a cycle
  (``wbc.problem.Problem``) and solve it (``hls``, ``qp``).

``wbc.bindings`` connect controllers to tasks; ``wbc.loop.ControlLoop`` runs it all on
the MuJoCo simulation of ``wbc.sim``. Hot arithmetic is compiled in ``wbc.kernels``.
Submodules are imported explicitly (``from wbc.scenes import VelocityQPScene``).
"""
