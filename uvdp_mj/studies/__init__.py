"""Many runs: benchmark suites, equal-budget tuning, sweeps (local or on Dask), ``uvdp bench``.

Layering: uvdp_mj/_layers.py."""
