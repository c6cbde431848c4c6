"""What a person sees: the run's outputs (summary, figures, rerun recording) and the
command line ``uvdp``.

Layering: uvdp_mj/_layers.py."""
