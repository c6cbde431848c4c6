"""The controller plug-in API (``Controller``, ``ControllerContext``, the registry), presets
(``tuned:``) and reference trajectories. The built-in controllers are ``uvdp_mj.controllers``.

Layering: uvdp_mj/_layers.py."""
