"""The packed parameter vector of the tether's kernels (``uvdp_mj.physics.tether``), in a module
without numba: the loop state's schema (``uvdp_mj.simulation.state``) sizes its tether block from
it, and the drawing side (``simulation.store`` → ``result`` → ``state``) must not import numba."""

P_L0, P_EA, P_CAX, P_MU, P_RHO, P_D, P_CDN, P_CDT, P_CAN, P_CAT, P_G, P_NSUB = range(12)
P_SIZE = 12
