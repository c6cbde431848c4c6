"""The scenario file's field vocabulary: the bounded types of its keys and how to read them back.

Every numeric key has a documented physical range (docs/SCENARIO.md, ``uvdp keys``): a value outside
it is bad input (exit 2). ``Real``/``Int``/``Vec`` build the annotated types, ``key`` a documented
``Field`` (meaning, unit, default); ``bounds_of``/``range_words``/``_unwrap`` read a type's bounds
back for the key reference (``keyref``) and the error lines (``errors``). Angles in a file are
degrees; ``pose_to_si`` converts them for the loop.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict, StrictInt, ValidationInfo
from pydantic_core import PydanticUndefined

# Every numeric key has a documented physical range (docs/SCENARIO.md, ``uvdp keys``): a value
# outside it is bad input (exit 2), so nothing downstream meets a number it cannot represent
# (e.g. Hs = 1e308 squared, a control period of 2**70 s as a C long). The bounds are generous for
# an underwater vehicle and small enough that every product the run forms stays finite.

#: the longest run (s): ≈ 116 days (the 24 h soak is 8.6e4 s)
MAX_DURATION = 1e7
#: the physics step's range (s)
MIN_TIMESTEP, MAX_TIMESTEP = 1e-5, 0.1
#: |position| (m) and |angle| (deg) of a pose, a set-point or a waypoint
MAX_POSE = 1e4
#: |speed| (m/s) of the vehicle and of the water
MAX_SPEED = 10.0
#: |angular rate| (deg/s) of the initial velocity
MAX_RATE = 1e3
#: |force| (N) and |moment| (N·m) of a dead-zone bound, a disturbance, a stuck thrust
MAX_FORCE = 1e6
#: a model-parameter scale (vehicle.overrides.*) lies in (0, MAX_SCALE]
MAX_SCALE = 100.0
#: the most items of a list-valued key (dead-zone bounds, faults, waypoints) and entries of a table
MAX_ITEMS = 10_000
MAX_WAYPOINTS = 100_000
#: the largest seed (numpy's SeedSequence takes any, the compiled loop an unsigned 64-bit key)
MAX_SEED = 2**63 - 1
#: the most samples of a sweep file (each one a run; the campaign is drawn up front)
MAX_SAMPLES = 10**6


def num_text(x: float) -> str:
    """A bound as the key reference writes it: ``0``, ``0.001``, ``1e-5``, ``1e7``, ``2**63 - 1``."""
    if isinstance(x, int) and x > 2**53:
        return f"2**{x.bit_length()} - 1" if x == 2 ** x.bit_length() - 1 else str(x)
    if abs(x) >= 1e4 and float(x).is_integer():
        mantissa, _, exp = f"{float(x):.6e}".partition("e")
        return f"{mantissa.rstrip('0').rstrip('.')}e{int(exp)}"
    text = f"{x:g}"
    return re.sub(r"e([+-])0*(\d)", lambda m: "e" + ("-" if m[1] == "-" else "") + m[2], text)


def Real(*, ge: float | None = None, gt: float | None = None, le: float | None = None,
         lt: float | None = None) -> Any:  # fmt: skip
    """A finite float within the given bounds; ints are accepted (TOML ``5`` for ``5.0``), bools
    and strings are not."""
    return Annotated[float, Strict(), Field(ge=ge, gt=gt, le=le, lt=lt, allow_inf_nan=False)]


def Int(*, ge: int | None = None, le: int | None = None) -> Any:
    """A TOML integer within the given bounds (not a float, not a bool)."""
    return Annotated[StrictInt, Field(ge=ge, le=le)]


def Vec(item: Any, n: int) -> Any:
    """A list of exactly ``n`` items of type ``item``."""
    return Annotated[tuple[item, ...], Field(min_length=n, max_length=n)]


def key(meaning: str, unit: str = "—", default: Any = PydanticUndefined, *,
        default_text: str | None = None, range_text: str | None = None, **kw: Any) -> Any:  # fmt: skip
    """A key of the scenario file: its one-line meaning, unit and (optional) default, as the key
    reference (``uvdp_mj.config.keyref``, docs/SCENARIO.md) shows them. ``default_text``: what the
    default means when it is not a value (e.g. "the model's"); ``range_text``: the range when it
    is not the type's bounds (per-component or relational ranges)."""
    extra = {"unit": unit}
    if default_text is not None:
        extra["default_text"] = default_text
    if range_text is not None:
        extra["range_text"] = range_text
    return Field(default, description=meaning, json_schema_extra=extra, **kw)


#: a finite float (no bounds: only for values bounded by a validator)
Float = Real()
PosFloat = Real(gt=0)
NonNegFloat = Real(ge=0)
NonPosFloat = Real(le=0)
Duration = Real(gt=0, le=MAX_DURATION)  # s
Time = Real(ge=0, le=MAX_DURATION)  # s, a time within a run
TimeConstant = Real(gt=0, le=MAX_DURATION)  # s
Coord = Real(ge=-MAX_POSE, le=MAX_POSE)  # m or deg
Angle = Real(ge=-MAX_POSE, le=MAX_POSE)  # deg
Speed = Real(ge=0, le=MAX_SPEED)  # m/s
Velocity = Real(ge=-MAX_SPEED, le=MAX_SPEED)  # m/s
Force = Real(ge=-MAX_FORCE, le=MAX_FORCE)  # N, N·m
Scale = Real(gt=0, le=MAX_SCALE)
Vec3 = Vec(Float, 3)
Vec6 = Vec(Float, 6)
PosVec6 = Vec(PosFloat, 6)
NonNegVec6 = Vec(NonNegFloat, 6)
Pose6 = Vec(Coord, 6)
Vel3 = Vec(Velocity, 3)
Row7 = Vec(Real(ge=-MAX_DURATION, le=MAX_DURATION), 7)  # [t, η]: bounded per column by a validator

ZEROS3 = (0.0, 0.0, 0.0)
ZEROS6 = (0.0,) * 6


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=False)


def _existing_file(v: Path, info: ValidationInfo, what: str) -> Path:
    """A path relative to the file being read (context "base_dir"), which must exist."""
    base = (info.context or {}).get("base_dir")
    p = Path(v).expanduser()
    if not p.is_absolute() and base is not None:
        p = Path(base) / p
    try:
        p = p.resolve()
        found = p.is_file()
    except OSError as exc:  # e.g. a name longer than the file system allows (ENAMETOOLONG)
        raise ValueError(f"{what} cannot be read: {exc.strerror or exc}") from None
    if not found:
        raise ValueError(f"{what} not found: {p}")
    return p


def _check_pitch(theta: float, where: str = "") -> None:
    # ZYX Euler angles are singular at θ = ±90° (T(Θ), Fossen eq. 2.41); beyond, the pose is
    # another (φ ± 180°, 180° − θ, ψ ± 180°): a run would start, or aim, somewhere else
    if not -90.0 < theta < 90.0:
        raise ValueError(f"{where}pitch θ = {theta:g}° must lie strictly within (−90°, 90°)")


def pose_to_si(values: Any) -> np.ndarray:
    """A pose-like 6-vector (or rows of them) in m and deg → m and rad (last three columns)."""
    a = np.array(values, dtype=float)
    a[..., 3:6] = np.deg2rad(a[..., 3:6])
    return a


def _unwrap(ann: Any) -> tuple[Any, list]:
    """(the bare type, its metadata) of a possibly nested ``Annotated``."""
    import typing

    meta: list = []
    while typing.get_origin(ann) is Annotated:
        base, *extra = typing.get_args(ann)
        for m in extra:
            meta.extend(getattr(m, "metadata", None) or [m])  # a FieldInfo holds constraints
        ann = base
    return ann, meta


def _union_members(ann: Any) -> list | None:
    import types
    import typing

    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        return list(typing.get_args(ann))
    return None


def bounds_of(meta: list) -> tuple[tuple[float, bool] | None, tuple[float, bool] | None]:
    """((low, inclusive) | None, (high, inclusive) | None) of a type's constraints."""
    from annotated_types import Ge, Gt, Le, Lt

    lo = hi = None
    for m in meta:
        if isinstance(m, Gt):
            lo = (m.gt, False)
        elif isinstance(m, Ge):
            lo = (m.ge, True)
        elif isinstance(m, Lt):
            hi = (m.lt, False)
        elif isinstance(m, Le):
            hi = (m.le, True)
    return lo, hi


def range_words(meta: list) -> str:
    """A type's bounds as an interval (``[0, 30]``, ``(0, 1e7]``) or one side (``≥ 0``)."""
    lo, hi = bounds_of(meta)
    if lo is not None and hi is not None:
        return (f"{'[' if lo[1] else '('}{num_text(lo[0])}, "
                f"{num_text(hi[0])}{']' if hi[1] else ')'}")  # fmt: skip
    if lo is not None:
        return f"{'≥' if lo[1] else '>'} {num_text(lo[0])}"
    if hi is not None:
        return f"{'≤' if hi[1] else '<'} {num_text(hi[0])}"
    return ""


def _length(meta: list) -> tuple[int | None, int | None]:
    from annotated_types import MaxLen, MinLen

    lo = next((m.min_length for m in meta if isinstance(m, MinLen)), None)
    hi = next((m.max_length for m in meta if isinstance(m, MaxLen)), None)
    return lo, hi
