"""Navigation: sensor models (``sensors``), observers (``observers``) and offline replay.

Data flow (DESIGN.md §9): the true state (η, ν, ν̇) at the physics rate → each sensor's samples at its
own ``rate``, each with a time of validity ``t_valid`` and the time the observer may use it
``t_avail`` (latency; the USBL adds its two-way acoustic travel time) → an observer (``passive`` or
``ekf``) → η̂, ν̂ and the 1σ of both (``estimate_std``, 12).

Python::

    from uvdp_mj.navigation import parse_sensors, generate, run_observer
    specs = parse_sensors(table, duration=60.0, seabed=Seabed(depth=120.0))
    meas = generate(specs, t, eta, nu, nu_dot, np.random.default_rng(0), seabed)
    est = run_observer(t, eta, nu, nu_dot, specs, "ekf", seed=0, seabed=seabed, vehicle=desc)

In the compiled loop (``loopstate.NavBlock`` builds two flat arrays; ``loopkernels.nav_sample``
after each physics step's ν̇, ``loopkernels.nav_deliver`` on control steps; see loopstate's
docstring for the calls and the rules)::

    blk = NavBlock.build(specs, "ekf", params, desc, h, duration, rng_nav, seabed=seabed,
                         control_period=Tc)
"""

from uvdp_mj.core import _jit_cache  # noqa: F401  (before any numba kernel is defined)
from uvdp_mj.navigation.sensors import (
    KINDS,
    Measurements,
    Seabed,
    SensorSpec,
    generate,
    parse_sensor,
    parse_sensors,
)

__all__ = [
    "KINDS",
    "Measurements",
    "Seabed",
    "SensorSpec",
    "generate",
    "parse_sensor",
    "parse_sensors",
    "run_observer",
]


def run_observer(*args, **kwargs):
    """Offline replay of an observer on a recorded true trajectory (see observers.run_observer)."""
    from uvdp_mj.navigation.observers import run_observer as _run

    return _run(*args, **kwargs)
