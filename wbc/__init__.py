"""Whole-body control library: controllers, tasks, scenes, solvers, robot model, control loop."""
