"""Controller plug-in protocol and registry (DESIGN.md §6).

A controller is a class with

* ``name`` (registry key) and ``Params`` (a frozen dataclass: every tunable, with unit and default);
* ``reset(vehicle, rng, control_period)``: receives the vehicle description (TAM, limits), one seeded
  ``numpy.random.Generator`` and the control period (s); (re)initialises the adaptive state;
* ``step(obs) -> np.ndarray``: one control step, returns a 6-vector τ (body frame, N and N·m) when
  ``command == "wrench"`` or an n-vector of thrusts (N) when ``command == "thrusts"``;
* ``internals() -> dict[str, np.ndarray]``: the exported adaptive state (fixed sizes, see
  ``internal_sizes``), recorded into the Result each control step;
* optionally ``attach(sim)`` / ``detach()``: called by ``sim.execute`` with the prepared
  Simulation before the first step and after the last (a bridge that publishes more than the
  Observation: the truth, the sensors' samples); ``step`` may raise ``ControllerLost``;
* optionally ``fast_kernel() -> FastKernel`` for the compiled closed loop: the built-ins are
  dispatched by a kind number in ``uvdp_mj.controllers.kernels``; a third-party controller returns
  ``kind=KIND_PLUGIN`` with its ``@njit`` kernel as ``function`` (called through a C function
  pointer, so the loop's cache stays valid; docs/WRITING_A_CONTROLLER.md §3). A controller
  without it runs in the Python loop; ``step`` stays the reference (``engine="python"``).

Naming a controller (``[controller] name``, ``--controllers``; ``get_controller_class``):

* a registered name: the built-ins and every entry point of the group ``uvdp_mj.controllers``
  (``name = "package.module:Class"`` in an installed package's metadata);
* ``"package.module:Class"``: imported like any Python module (installed or on ``PYTHONPATH``);
* ``"path/to/file.py:Class"``: a file, no packaging at all; relative to the scenario file in a
  scenario (to the working directory on the command line). The file is loaded once per process
  under a module name of its own (``uvdp_plugin_<stem>_<hash>``, in ``sys.modules``), with its
  folder on ``sys.path`` while it is imported (a sibling ``helpers.py`` can be imported).

A name with a ``:`` is a reference; the scenario stores it in its canonical form
(``canonical_name``: a file reference made absolute), so a spawned worker or a derived scenario
loads the same file. Every problem is a one-line ``UvdpInputError`` naming ``controller.name``:
not registered, no such module, file not found (with the resolved path), no such class, not a
``Controller`` subclass, or the import raised.

Presets (``[controller] preset = "NAME"``): a controller class may ship named parameter sets in
``presets`` (name → ``Preset``). A preset is a *rule*: a function of the ``ControllerContext`` (the
nominal vehicle description, the control period, the plant's dead-zone level) that returns
parameter values, so gains with units follow the vehicle and one name works on any vehicle.
``[controller.params]`` keys override the preset's values; ``resolve_auto`` then replaces values
such as ``compensator_at = "auto"`` that follow the plant. ``sim.build`` resolves them (the vehicle
is known there); ``summary.json`` records the preset and the resolved parameters.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import importlib
import importlib.util
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType
from typing import Any, ClassVar, get_type_hints

import numpy as np

from uvdp_mj.core.errors import UvdpInputError

ENTRY_POINT_GROUP = "uvdp_mj.controllers"

#: built-ins, so the registry works from a source checkout that is not pip-installed
_BUILTINS = {
    "drfnn": "uvdp_mj.controllers.drfnn:DRFNNController",
    "pid": "uvdp_mj.controllers.pid:PIDController",
    "smc": "uvdp_mj.controllers.smc:SMCController",
    "open_loop": "uvdp_mj.controllers.open_loop:OpenLoopController",
    "ctpid": "uvdp_mj.controllers.ctpid:CTPIDController",
    # an external ROS 2 node in the loop (the ros2 extra; rclpy is imported only when it is built)
    "ros2": "uvdp_mj.interfaces.ros2_bridge:ROS2Controller",
}

#: layout of the flat observation vector given to compiled kernels
OBS_ETA = slice(0, 6)
OBS_ETA_DOT = slice(6, 12)
OBS_NU = slice(12, 18)
OBS_REF = slice(18, 24)
OBS_REF_DOT = slice(24, 30)
OBS_REF_DDOT = slice(30, 36)
OBS_SIZE = 36

#: ``FastKernel.kind`` of a third-party kernel (``FastKernel.function``; the built-ins use 1–5)
KIND_PLUGIN = 100


class ControllerLost(RuntimeError):
    """Raised by a controller's ``step`` when it can no longer answer (e.g. the ``ros2`` bridge:
    the external node stopped answering, or sent a command of the wrong size or not finite). The
    run ends at that step with status ``controller_lost`` and this message as its reason; what
    was recorded up to it is kept (``uvdp_mj.simulation.sim.execute``)."""


@dataclass(frozen=True)
class Observation:
    """What a controller sees each control step (measured, i.e. with sensor noise if any).

    eta: η (m, rad; ψ continuous, not wrapped); eta_dot: η̇ (m/s, rad/s); nu: ν (body, m/s, rad/s);
    y_ref, y_ref_dot, y_ref_ddot: the shared pre-filter reference (eq. 6) in η-space;
    J: J(η) (6×6), so that η̇ = J ν.
    """

    t: float
    eta: np.ndarray
    eta_dot: np.ndarray
    nu: np.ndarray
    y_ref: np.ndarray
    y_ref_dot: np.ndarray
    y_ref_ddot: np.ndarray
    J: np.ndarray

    def flat(self) -> np.ndarray:
        """The flat layout (OBS_*) used by compiled kernels."""
        return np.concatenate(
            [self.eta, self.eta_dot, self.nu, self.y_ref, self.y_ref_dot, self.y_ref_ddot]
        )


@dataclass(frozen=True)
class FastKernel:
    """What the compiled loop needs to run a controller's kernel.

    kind: the dispatch number in ``uvdp_mj.controllers.kernels`` (``KIND_PLUGIN`` for a third-party
    kernel); params/state: flat float64 arrays (state is mutated in place by the kernel); n_cmd:
    6 or n_thrusters; internal_sizes: name → size, in the order the kernel writes them into its
    flat ``internals`` output; function: with ``KIND_PLUGIN``, the numba ``@njit`` kernel
    ``(t, obs, J, params, state, cmd, internals)`` (obs: the OBS_* layout, J: 6×6).
    """

    kind: int
    params: np.ndarray
    state: np.ndarray
    n_cmd: int
    internal_sizes: dict[str, int]
    function: Any = None


@dataclass(frozen=True)
class ControllerContext:
    """What a preset rule may read (everything in SI).

    vehicle: the nominal ``VehicleDescription`` (the model file, never the perturbed plant);
    control_period: s; deadzone_level: the plant's ``"dof" | "thruster" | "none"``;
    sensor_noise: the sensor specification a designer knows, (position m, attitude deg, velocity
    m/s and deg/s) standard deviations (``[plant.sensors]``; zeros = noise-free);
    thruster_lag: the thrusters' lag / rotor time constant the plant applies, s (``[plant.thrusters]
    lag``'s time constant); None: the vehicle's own rotor dynamics
    (``uvdp_mj.controllers.common.rotor_time_constant``);
    estimate_std: with ``[navigation]`` and an observer other than the truth, the standard
    deviations (position m, attitude deg, velocity m/s and deg/s) of the estimate the controller
    is fed, from the observer's sensors' declared noise (``assembly.declared_estimate_std``);
    None without one;
    disturbance_time_scale: the time scale of the declared disturbance, s: the Gauss–Markov
    current's correlation time, the waves' peak period (the shortest); 0 = steady or none.
    """

    vehicle: Any
    control_period: float
    deadzone_level: str = "none"
    sensor_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thruster_lag: float | None = None
    estimate_std: tuple[float, float, float] | None = None
    disturbance_time_scale: float = 0.0

    def noise(self) -> tuple[float, float, float]:
        """The noise the controller's observation carries: per component the larger of
        ``sensor_noise`` and ``estimate_std`` (position m, attitude deg, velocity m/s, deg/s)."""
        est = self.estimate_std or (0.0, 0.0, 0.0)
        return tuple(float(max(a, b)) for a, b in zip(self.sensor_noise, est, strict=True))


@dataclass(frozen=True)
class Search:
    """One dimension of a controller's tuning space (``uvdp tune``), declared on a Params field.

    The sampled value is a *multiplier* of the field's starting value (the preset's, else the
    dataclass default), so one space fits every vehicle the way the preset rules do. param: the
    Params field; index: the elements of a per-DOF tuple it scales (None: all / the scalar);
    low, high: bounds of the multiplier; log: sample log-uniformly.
    """

    param: str
    low: float
    high: float
    log: bool = True
    index: tuple[int, ...] | None = None


def apply_scale(cls: type, values: dict[str, Any], scale: dict[str, float]) -> dict[str, Any]:
    """``values`` with each ``scale`` label's field multiplied (``cls.search_space``)."""
    out = dict(values)
    defaults = {f.name: f.default for f in dataclasses.fields(cls.Params)}
    for label, mult in scale.items():
        if label not in cls.search_space:
            known = ", ".join(sorted(cls.search_space)) or "none"
            raise UvdpInputError(f"scale.{label}: not in {cls.name}'s search space ({known})")
        sp = cls.search_space[label]
        v = out.get(sp.param, defaults.get(sp.param))
        if isinstance(v, bool) or v is None:
            raise UvdpInputError(f"scale.{label}: {sp.param} is not numeric")
        if np.isscalar(v):
            if sp.index is not None:
                v = np.full(6, float(v))  # a scalar given per DOF: expand, then scale elements
            else:
                out[sp.param] = float(v) * mult
                continue
        arr = np.array(v, dtype=float)
        idx = list(range(arr.size)) if sp.index is None else list(sp.index)
        arr[idx] *= mult
        out[sp.param] = tuple(float(x) for x in arr)
    return out


@dataclass(frozen=True)
class Preset:
    """A named parameter set: ``rule(context)`` → {field: value}; ``doc``: one line for ``uvdp list``
    (the rule itself is documented in its docstring)."""

    doc: str
    rule: Callable[[ControllerContext], dict[str, Any]]


class Controller:
    """Base class; see the module docstring for the protocol."""

    name: ClassVar[str] = ""
    Params: ClassVar[type] = object
    presets: ClassVar[dict[str, Preset]] = {}
    #: the tuning space (label → Search); ``uvdp tune`` samples multipliers of the start values
    search_space: ClassVar[dict[str, Search]] = {}
    command: str = "wrench"
    preset: str | None = None  #: the preset this instance's parameters came from (set by build)
    #: optional ``(context, values) -> values``: the bound the class's preset rules keep (e.g. the
    #: sampled-loop bandwidth bound of pid and smc), applied again after multipliers — in a
    #: ``tuned`` preset, a ``tuned:PATH`` file and each ``uvdp tune`` trial alike
    bound: ClassVar[Any] = None

    @classmethod
    def resolve(
        cls,
        preset: str | None,
        params: dict[str, Any],
        context: ControllerContext,
        scale: dict[str, float] | None = None,
    ) -> dict[str, Any]:
        """The parameter table of a run: the preset's values, overridden by ``params``, then
        multiplied by ``scale`` (a point of ``search_space``, see ``uvdp tune``), with the
        plant-dependent values (``resolve_auto``) filled in."""
        values: dict[str, Any] = {}
        if preset is not None:
            values = dict(cls.get_preset(preset).rule(context))
        values.update(params)
        if scale:
            values = apply_scale(cls, values, scale)
            if cls.bound is not None:
                values = cls.bound(context, values)
        return cls.resolve_auto(values, context)

    @classmethod
    def get_preset(cls, preset: str) -> Preset:
        """The preset named ``preset``; an input error naming ``controller.preset`` if unknown.
        ``tuned:PATH``: the multipliers ``uvdp tune`` wrote to PATH (``uvdp_mj.control.tuned``)."""
        if preset.startswith("tuned:"):
            from uvdp_mj.control import tuned

            return tuned.preset(cls, preset)
        if preset not in cls.presets:
            known = ", ".join(sorted(cls.presets)) or "none"
            raise UvdpInputError(
                f"controller.preset: '{cls.name}' has no preset '{preset}' (presets: {known})"
            )
        return cls.presets[preset]

    @classmethod
    def resolve_auto(cls, values: dict[str, Any], context: ControllerContext) -> dict[str, Any]:
        """Replace parameter values that follow the plant (none by default)."""
        return values

    @classmethod
    def check_keys(cls, config: dict[str, Any]) -> None:
        """Unknown keys and wrong types of a ``[controller.params]`` table (no construction)."""
        fields = {f.name for f in dataclasses.fields(cls.Params)}
        unknown = sorted(set(config) - fields)
        if unknown:
            raise UvdpInputError(
                f"controller.params.{unknown[0]}: unknown parameter of '{cls.name}' "
                f"(known: {', '.join(sorted(fields))})"
            )
        hints = get_type_hints(cls.Params)
        for k, v in config.items():
            _checked(k, hints.get(k, Any), v)

    def __init__(self, params: Any = None, **overrides: Any) -> None:
        if params is None:
            params = self.Params()
        if overrides:
            params = dataclasses.replace(params, **overrides)
        self.params = params

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> Controller:
        """Build from a ``[controller.params]`` table; unknown keys are errors."""
        cls.check_keys(config)
        fields = {f.name for f in dataclasses.fields(cls.Params)}
        hints = get_type_hints(cls.Params)
        values = {k: _checked(k, hints.get(k, Any), v) for k, v in config.items()}
        try:
            return cls(cls.Params(**values))
        except (TypeError, ValueError) as exc:
            # the Params checks say "field: problem"; make that the key path
            field = str(exc).split(":", 1)[0]
            sep = "." if field in fields else ": "
            raise UvdpInputError(f"controller.params{sep}{exc}") from None

    # -- protocol ---------------------------------------------------------------------------------
    def reset(self, vehicle, rng: np.random.Generator, control_period: float) -> None:
        raise NotImplementedError

    def step(self, obs: Observation) -> np.ndarray:
        raise NotImplementedError

    def internal_sizes(self) -> dict[str, int]:
        return {}

    def internals(self) -> dict[str, np.ndarray]:
        return {}

    def fast_kernel(self) -> FastKernel | None:
        return None

    def load_fast_state(self, state: np.ndarray) -> None:
        """Copy the compiled loop's final flat state back into this object (optional)."""

    @property
    def lam(self) -> float:
        """λ of z = ė + λe (eq. 7) used for the recorded z; 1.0 unless the controller defines one."""
        return float(getattr(self.params, "lam", 1.0))


def _as_tuples(v: Any) -> Any:
    return tuple(_as_tuples(x) for x in v) if isinstance(v, list) else v


def _checked(key: str, hint: Any, value: Any) -> Any:
    """One ``[controller.params]`` value against its dataclass annotation, strictly (pydantic: no
    "400" → 400.0, no true → 1.0, no 10.0 → 10 rules; TOML arrays are the annotated tuples)."""
    from pydantic import ConfigDict, TypeAdapter, ValidationError

    try:
        return TypeAdapter(hint, config=ConfigDict(strict=True)).validate_python(_as_tuples(value))
    except ValidationError as exc:
        err = exc.errors()[0]
        where = "".join(f"[{i}]" for i in err["loc"] if isinstance(i, int))
        msg = err["msg"].replace("a valid tuple", "an array [...]")  # TOML's word for it
        raise UvdpInputError(f"controller.params.{key}{where}: {msg} (got {value!r})") from None


def registry() -> dict[str, str]:
    """name → "module:Class" of every registered controller (built-ins and entry points)."""
    found = dict(_BUILTINS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        found[ep.name] = ep.value
    return found


_MODULE_PATH = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")
_IDENTIFIER = re.compile(r"[A-Za-z_]\w*")


def is_reference(name: str) -> bool:
    """True for ``"package.module:Class"`` / ``"path/to/file.py:Class"`` (not a registered name)."""
    return ":" in name


def _split_reference(name: str) -> tuple[str, str, bool]:
    """(target, class name, is_file) of a reference; ValueError when it is neither form."""
    target, _, attr = name.rpartition(":")
    is_file = target.endswith(".py") or "/" in target or os.sep in target
    if (
        not target
        or not _IDENTIFIER.fullmatch(attr)
        or not (is_file or _MODULE_PATH.fullmatch(target))
    ):
        raise ValueError(
            f"'{name}' is not a registered name, 'package.module:Class' or 'path/to/file.py:Class'"
        )
    return target, attr, is_file


def canonical_name(name: str, base_dir: str | Path | None = None) -> str:
    """``name`` with a file reference made absolute (relative to ``base_dir``, default the working
    directory) and checked to exist; registered names and module references unchanged.

    Raises ValueError (the message without the key: callers add ``controller.name``)."""
    if not is_reference(name):
        return name
    target, attr, is_file = _split_reference(name)
    if not is_file:
        return name
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    path = (base / Path(target).expanduser()).resolve()
    if not path.is_file():
        where = "" if Path(target).is_absolute() else f" (relative to {base})"
        raise ValueError(f"'{name}': file not found: {path}{where}")
    return f"{path}:{attr}"


def _load_file(path: Path) -> ModuleType:
    """The module of a plug-in file, executed once per process (cached by absolute path)."""
    key = str(path)
    if key in _FILE_MODULES:
        return _FILE_MODULES[key]
    stem = re.sub(r"\W", "_", path.stem)
    modname = f"uvdp_plugin_{stem}_{hashlib.sha1(key.encode()).hexdigest()[:10]}"
    spec = importlib.util.spec_from_file_location(modname, path)
    if spec is None or spec.loader is None:
        raise ValueError(f"{path}: not a Python source file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[modname] = module  # dataclasses and get_type_hints look the module up by name
    folder = str(path.parent)
    sys.path.insert(0, folder)
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(modname, None)
        raise
    finally:
        with contextlib.suppress(ValueError):
            sys.path.remove(folder)
    _FILE_MODULES[key] = module
    return module


_FILE_MODULES: dict[str, ModuleType] = {}


def _load_reference(name: str, base_dir: str | Path | None) -> type[Controller]:
    """The class a reference names; ValueError with what was tried."""
    ref = canonical_name(name, base_dir)
    target, attr, is_file = _split_reference(ref)
    where = target if is_file else f"module '{target}'"
    try:
        module = _load_file(Path(target)) if is_file else importlib.import_module(target)
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if not is_file and (target == missing or target.startswith(missing + ".")):
            hint = ""
            if "." not in target:
                hint = f"; not a registered controller either ({', '.join(sorted(registry()))})"
            raise ValueError(
                f"'{name}': no module named '{missing}' (imported as 'package.module:Class' "
                f"from sys.path; a file is named 'path/to/file.py:Class'){hint}"
            ) from None
        raise ValueError(f"'{name}': importing {where} raised ModuleNotFoundError: {exc}") from None
    except Exception as exc:
        raise ValueError(
            f"'{name}': importing {where} raised {type(exc).__name__}: {exc}"
        ) from None
    if not hasattr(module, attr):
        found = sorted(
            k
            for k, v in vars(module).items()
            if isinstance(v, type) and issubclass(v, Controller) and v is not Controller
        )
        have = f"Controller classes there: {', '.join(found)}" if found else "it has none"
        raise ValueError(f"'{name}': {where} has no class '{attr}' ({have})")
    cls = getattr(module, attr)
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        what = "a class of its own" if isinstance(cls, type) else f"a {type(cls).__name__}"
        raise ValueError(
            f"'{name}': {attr} in {where} is not a subclass of uvdp_mj.control.controller.Controller "
            f"({what}; see docs/WRITING_A_CONTROLLER.md)"
        )
    if not dataclasses.is_dataclass(cls.Params):
        raise ValueError(f"'{name}': {attr}.Params must be a (frozen) dataclass")
    return cls


def get_controller_class(name: str, base_dir: str | Path | None = None) -> type[Controller]:
    """The controller class ``name`` names: a registered name, ``"package.module:Class"`` or
    ``"path/to/file.py:Class"`` (relative to ``base_dir``, default the working directory; see the
    module docstring). An unusable reference is a ``UvdpInputError`` naming ``controller.name``."""
    if is_reference(name):
        try:
            return _load_reference(name, base_dir)
        except ValueError as exc:
            raise UvdpInputError(f"controller.name: {exc}") from None
    reg = registry()
    if name not in reg:
        raise UvdpInputError(
            f"controller.name: unknown controller '{name}' (registered: {', '.join(sorted(reg))}; "
            "or name a class: 'package.module:Class', 'path/to/file.py:Class')"
        )
    module, _, attr = reg[name].partition(":")
    return getattr(importlib.import_module(module), attr)
