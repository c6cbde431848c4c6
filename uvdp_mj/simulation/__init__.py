"""One run: the compiled closed loop, the build of a run from a scenario, its store
(Parquet), result (named arrays) and metrics.

Layering: uvdp_mj/_layers.py."""
