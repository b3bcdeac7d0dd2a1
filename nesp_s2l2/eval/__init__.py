"""Evaluation: counted FLOPs, Pareto fronts and sweeps, world-pose and camera-motion
experiments, numerical-stability checks (see docs/evaluation.md)."""
