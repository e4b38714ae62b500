"""Kinematics of a serial chain: forward kinematics of every frame, the geometric Jacobian, transforms."""
