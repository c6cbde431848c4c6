"""The foundation: errors (``UvdpInputError``), an output directory written atomically
(``staging``), the shipped data (models, scenarios), the numba cache folder. Imports nothing of
uvdp_mj.

Layering: uvdp_mj/_layers.py."""
