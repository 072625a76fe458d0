"""Nonlinear model predictive control of the damper currents (thesis Sections 6.6, 7.3)."""
