"""The package's layers: which sub-package sits on which, and where each module used to live.

The folders follow the imports (docs/explanation/layout.md): a module may import from its own
sub-package and from any layer *below* its own, never from one above or beside it. The test
``tests/test_layers.py`` parses every import of the package and fails on an upward one.

=========  ====================================================================================
rank       sub-package — what changes together
=========  ====================================================================================
0 core     errors, staging (an output directory written atomically), data (shipped models and
           scenarios), the numba cache folder
1 physics  Fossen's kinematics, the vehicle model, plant kernels, thrusters, allocation, ocean,
           the tether
2 navigation  sensors and observers (EKF, passive), their loop kernels
3 control  the controller plug-in API (Controller, the registry), presets (tuned), reference
           trajectories
4 controllers  the built-in controllers (``uvdp_mj.controllers``: the repository's controllers/)
5 config   the scenario schema and its key reference, what a run can honour (limits)
6 simulation  the compiled loop, the build of a run, its store, result and metrics
7 studies  suites, tuning, sweeps, the vehicle family, the benchmark
7 envs     dm_env, Gymnasium and vector environments (beside studies: neither imports the other)
8 interfaces  outputs, figures, the rerun recording, the command line
=========  ====================================================================================

"""

LAYERS: dict[str, int] = {
    "core": 0,
    "physics": 1,
    "navigation": 2,
    "control": 3,
    "controllers": 4,
    "config": 5,
    "simulation": 6,
    "studies": 7,
    "envs": 7,
    "interfaces": 8,
}
