"""The package's layers: which sub-package sits on which, and where each module used to live.

The folders follow the imports (docs/explanation/layout.md): a module may import from its own
sub-package and from any layer *below* its own, never from one above or beside it. The test
``tests/test_layers.py`` parses every import of the package and fails on an upward one.

=========  ====================================================================================
rank       sub-package — what changes together
=========  ====================================================================================
0 core     errors, data (shipped models and scenarios), the numba cache folder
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

``MOVED`` maps each module's former path (``uvdp_mj.sim``, ``uvdp_mj.controller`` …, documented
before the layers had folders) to its place; ``uvdp_mj/__init__.py`` keeps the former paths
importable as aliases of the same module objects. Code inside the package uses the new paths.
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

MOVED: dict[str, str] = {
    "errors": "core.errors",
    "data": "core.data",
    "_jit_cache": "core._jit_cache",
    "kinematics": "physics.kinematics",
    "vehicle": "physics.vehicle",
    "vehicle_family": "studies.vehicle_family",
    "plant": "physics.plant",
    "thruster_models": "physics.thruster_models",
    "allocation": "physics.allocation",
    "ocean": "physics.ocean",
    "tether": "physics.tether",
    "controller": "control.controller",
    "tuned": "control.tuned",
    "reference": "control.reference",
    "scenario": "config.scenario",
    "keyref": "config.keyref",
    "limits": "config.limits",
    "loop": "simulation.loop",
    "sim": "simulation.sim",
    "store": "simulation.store",
    "result": "simulation.result",
    "metrics": "simulation.metrics",
    "testing": "simulation.testing",
    "study": "studies.study",
    "sweep": "studies.sweep",
    "bench": "studies.bench",
    "agent": "envs.agent",
    "env": "envs.env",
    "gym": "envs.gym",
    "vector": "envs.vector",
    "output": "interfaces.output",
    "figures": "interfaces.figures",
    "render": "interfaces.render",
    "rerun_sink": "interfaces.rerun_sink",
    "cli": "interfaces.cli",
}
