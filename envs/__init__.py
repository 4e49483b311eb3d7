"""Vectorized Unitree G1 simulator on Newton (SolverMuJoCo / mujoco_warp)."""
