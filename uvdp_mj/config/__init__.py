"""The scenario file: its typed schema and validation, the key reference generated from it,
and what a run can honour (step cap, output size).

Layering: uvdp_mj/_layers.py."""
