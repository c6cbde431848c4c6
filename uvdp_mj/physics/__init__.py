"""The vehicle and its world (Fossen 2021): kinematics J(η), the vehicle model (M_A, C_A, D,
g(η)), the plant kernels, thruster models and allocation, the ocean (waves, currents), the tether.

Layering: uvdp_mj/_layers.py."""
