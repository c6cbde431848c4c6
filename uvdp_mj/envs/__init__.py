"""The agent's view: dm_env, Gymnasium and vector environments over the compiled loop.

Layering: uvdp_mj/_layers.py."""
