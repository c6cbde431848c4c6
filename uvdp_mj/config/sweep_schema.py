"""The sweep file's schema (``uvdp sweep``): a base scenario, distributions over its keys, and the
campaign drawn from them (``SweepConfig.draw``); docs/SWEEPS.md. The runs, the journal and the
aggregation are ``uvdp_mj.studies.sweep``.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    Discriminator,
    Field,
    StrictStr,
    Tag,
    ValidationError,
    ValidationInfo,
    field_validator,
)

from uvdp_mj.config.errors import format_validation_error
from uvdp_mj.config.fields import MAX_SAMPLES, MAX_SEED, Float, Int, _existing_file, _Model
from uvdp_mj.config.overrides import apply_overrides, flatten_set
from uvdp_mj.config.tomlio import read_toml
from uvdp_mj.core.errors import UvdpInputError

Pair = Annotated[tuple[Float, ...], Field(min_length=2, max_length=2)]


class Uniform(_Model):
    """{ uniform = [low, high] }"""

    uniform: Pair

    @field_validator("uniform")
    @classmethod
    def _ordered(cls, v):
        if not v[0] < v[1]:
            raise ValueError(f"needs low < high (got {list(v)})")
        if not math.isfinite(v[1] - v[0]):  # numpy draws from low + (high − low)·u
            raise ValueError(f"needs a finite width high − low (got {list(v)})")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list:
        return [float(x) for x in rng.uniform(self.uniform[0], self.uniform[1], n)]


class LogUniform(_Model):
    """{ loguniform = [low, high] }, 0 < low < high"""

    loguniform: Pair

    @field_validator("loguniform")
    @classmethod
    def _ordered(cls, v):
        if not 0 < v[0] < v[1]:
            raise ValueError(f"needs 0 < low < high (got {list(v)})")
        return v

    def sample(self, rng: np.random.Generator, n: int) -> list:
        lo, hi = np.log(self.loguniform[0]), np.log(self.loguniform[1])
        return [float(x) for x in np.exp(rng.uniform(lo, hi, n))]


class Normal(_Model):
    """{ normal = [mean, std] }, std ≥ 0"""

    normal: Pair

    @field_validator("normal")
    @classmethod
    def _std(cls, v):
        if v[1] < 0:
            raise ValueError(f"needs std >= 0 (got {v[1]})")
        return (v[0], abs(v[1]))  # -0.0 is ≥ 0, but numpy refuses it as a scale

    def sample(self, rng: np.random.Generator, n: int) -> list:
        return [float(x) for x in rng.normal(self.normal[0], self.normal[1], n)]


class Choice(_Model):
    """{ choice = [a, b, …] } (any TOML values; uniform over the list)"""

    choice: Annotated[list[Any], Field(min_length=1)]

    def sample(self, rng: np.random.Generator, n: int) -> list:
        return [self.choice[int(i)] for i in rng.integers(0, len(self.choice), n)]


class SameAs(_Model):
    """{ same_as = "other.dotted.key" }: the value sampled for another parameter (e.g. a
    buoyancy scale that follows the mass scale, so the vehicle stays trimmed)."""

    same_as: StrictStr


def _distribution_kind(v: Any) -> str | None:
    if isinstance(v, list | tuple):
        return "vector"
    if isinstance(v, dict):
        kinds = [k for k in ("uniform", "loguniform", "normal", "choice", "same_as") if k in v]
        return kinds[0] if len(kinds) == 1 else None
    if isinstance(v, BaseModel):  # serialising: a model's one field is its tag
        return next(iter(type(v).model_fields))
    return getattr(v, "kind", None)


_DIST_HELP = (
    "expected one of { uniform = [lo, hi] }, { loguniform = [lo, hi] }, { normal = [mean, std] }, "
    "{ choice = [...] }"
)


def _component_kind(v: Any) -> str | None:
    if isinstance(v, int | float) and not isinstance(v, bool):
        return "fixed"
    return _distribution_kind(v) if isinstance(v, dict | BaseModel) else None


Component = Annotated[
    Annotated[Uniform, Tag("uniform")]
    | Annotated[LogUniform, Tag("loguniform")]
    | Annotated[Normal, Tag("normal")]
    | Annotated[Choice, Tag("choice")]
    | Annotated[Float, Tag("fixed")],
    Discriminator(
        _component_kind,
        custom_error_type="distribution",
        custom_error_message=_DIST_HELP + " or a number (a fixed component)",
    ),
]


class Vector(_Model):
    """[d0, d1, …]: one distribution (or a fixed number) per component of a list-valued key,
    e.g. ``"plant.current.velocity" = [{ uniform = [-0.3, 0.3] }, { normal = [0, 0.1] }, 0.0]``;
    component j is drawn from its own stream."""

    vector: Annotated[list[Component], Field(min_length=1)]

    def sample_vector(self, seed: int, i: int, key: int) -> list:
        out = []
        for j, d in enumerate(self.vector):
            if isinstance(d, float | int):
                out.append(float(d))
                continue
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i, key, j)))
            out.append(d.sample(rng, 1)[0])
        return out


def _as_vector(v: Any) -> Any:
    return {"vector": list(v)} if isinstance(v, list | tuple) else v


Distribution = Annotated[
    Annotated[Uniform, Tag("uniform")]
    | Annotated[LogUniform, Tag("loguniform")]
    | Annotated[Normal, Tag("normal")]
    | Annotated[Choice, Tag("choice")]
    | Annotated[Vector, BeforeValidator(_as_vector), Tag("vector")]
    | Annotated[SameAs, Tag("same_as")],
    Discriminator(
        _distribution_kind,
        custom_error_type="distribution",
        custom_error_message=_DIST_HELP + ", a list of them (one per component) or "
        '{ same_as = "another.parameter" }',
    ),
]


class SweepConfig(_Model):
    """A Monte-Carlo campaign (``uvdp sweep``): a base scenario and distributions over its keys.

    ========== ======================================= ===============================
    key        type                                    default
    ========== ======================================= ===============================
    base       path to a scenario (rel. to this file)  required
    name       str                                     the sweep file's stem
    samples    int in [1, 1e6]                         required
    seed       int in [0, 2**63 - 1]                   0
    parameters { "dotted.key" = distribution }         {}
    set        { "dotted.key" = value } (base overrides) {}
    ========== ======================================= ===============================

    Distributions: ``{ uniform = [low, high] }``, ``{ loguniform = [low, high] }``,
    ``{ normal = [mean, std] }``, ``{ choice = [v1, v2, …] }``, or a list of them (a number for
    a fixed component) for a list-valued key: one distribution per component. Sample i gets
    scenario.seed from ``SeedSequence(seed)`` (unless ``scenario.seed`` is itself a parameter);
    each (sample, key[, component]) value has its own stream, so the same file gives the same
    campaign. ``[set]``: fixed overrides of the base scenario, applied to every sample before
    the sampled keys (a table is merged key by key; ``{}`` empties one, e.g. ``expect = {}``);
    a key may not be both set and sampled. docs/SWEEPS.md.
    """

    base: Path
    name: Annotated[StrictStr, Field(pattern=r"^[A-Za-z0-9_.\-]+$")] | None = None
    samples: Int(ge=1, le=MAX_SAMPLES)
    seed: Int(ge=0, le=MAX_SEED) = 0
    parameters: dict[str, Distribution] = {}
    set: dict[str, Any] = {}

    @field_validator("set", mode="before")
    @classmethod
    def _flat(cls, v: Any) -> Any:
        return flatten_set(v) if isinstance(v, dict) else v

    @field_validator("base")
    @classmethod
    def _resolve_base(cls, v: Path, info: ValidationInfo) -> Path:
        return _existing_file(v, info, "base scenario")

    def draw(self) -> list[dict[str, Any]]:
        """The campaign: one ``{dotted key: value}`` override mapping per sample."""
        # each (sample, parameter) has its own stream, keyed by the sample index and the key's
        # name: sample i is the same whatever `samples` is and whatever the order of the keys
        out = []
        for i in range(self.samples):
            seq = np.random.SeedSequence(self.seed, spawn_key=(i,))
            ov: dict[str, Any] = {"scenario.seed": int(seq.generate_state(1)[0]), **self.set}
            for k, d in self.parameters.items():
                key = zlib.crc32(k.encode())
                if isinstance(d, Vector):
                    ov[k] = d.sample_vector(self.seed, i, key)
                    continue
                if isinstance(d, SameAs):
                    continue
                rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(i, key)))
                ov[k] = d.sample(rng, 1)[0]
            for k, d in self.parameters.items():
                if isinstance(d, SameAs):
                    ov[k] = ov[d.same_as]
            out.append(ov)
        return out


_Sampled = Uniform | LogUniform | Normal | Choice | Vector


def load_sweep(
    path: str | Path, overrides: list[str] | dict[str, Any] | None = None
) -> SweepConfig:
    """Read and validate a sweep file. ``--set`` overrides its keys, TOML-style dotted keys
    (``samples=20``, ``parameters."vehicle.overrides.mass_scale"={ normal = [1, 0.1] }``);
    ``set.<scenario key>=VALUE`` (``set.scenario.duration=20``) overrides a key of the base
    scenario in every sample (the ``[set]`` table)."""
    data = read_toml(path)
    try:
        apply_overrides(data, overrides, flat=("set",))
    except UvdpInputError as exc:
        raise UvdpInputError(f"{path}: {exc}") from None
    context = {"base_dir": Path(path).resolve().parent}
    try:
        cfg = SweepConfig.model_validate(data, context=context)
    except ValidationError as exc:
        raise UvdpInputError(format_validation_error(exc, data, str(path), SweepConfig)) from None
    for k, d in cfg.parameters.items():
        if isinstance(d, SameAs) and not isinstance(cfg.parameters.get(d.same_as), _Sampled):
            raise UvdpInputError(
                f'{path}: parameters."{k}": same_as: "{d.same_as}" is not a sampled parameter '
                f"of this file (one of: {', '.join(cfg.parameters)})"
            )
    both = [k for k in cfg.set if k in cfg.parameters]
    if both:
        raise UvdpInputError(f'{path}: set."{both[0]}": is sampled too (parameters."{both[0]}")')
    if cfg.name is None:
        cfg = cfg.model_copy(update={"name": Path(path).stem})
    return cfg
