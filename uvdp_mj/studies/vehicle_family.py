"""A family of vehicle models for checking that a controller's presets hold on *any* vehicle.

``family(out_dir)`` writes (or names) one MJCF per member and returns ``Member`` records; a preset
rule is checked by running the same scenarios (``scenario_text``) on every member. Members:

* ``rexrov_x{s}``: the RexROV (``models/rov6dof.xml``) geometrically scaled by s (default
  0.15, 0.4, 1, 2), by Froude similarity (lengths ∝ s, g and ρ unchanged, hence velocities
  ∝ s^½, times ∝ s^½, forces ∝ s³):

  ====================================  ===============  ===========================================
  quantity                              factor           why
  ====================================  ===============  ===========================================
  positions (sites, r_b, geoms)         s                geometric similarity
  mass, volume                          s³               same density
  inertia (rigid body)                  s⁵               mass × length²
  added mass M_A[i, j]                  s^(3 + a_i+a_j)  a = 1 on rotations (K, M, N), 0 on X, Y, Z:
                                                         kg, kg·m, kg·m² blocks
  linear damping D_l                    s^2.5 / s^4.5    force s³ = D_l·u, u ∝ s^½ (translation);
                                                         moment s⁴ = D_l·ω, ω ∝ s^−½ (rotation)
  quadratic damping D_q                 s² / s⁵          force s³ = D_q·u², u² ∝ s; moment s⁴ =
                                                         D_q·ω², ω² ∝ s^−1
  thrust limits, dead-zone widths       s³               forces (thrust ∝ ρ n² D⁴ at Froude rpm)
  thruster time constant                s^½              a time
  ====================================  ===============  ===========================================

  The physics step stays 1 ms (the fastest mode, rotational damping over inertia, speeds up only
  as s^−½: 2.6× at s = 0.15).
* ``bluerov2_heavy``: the shipped ``models/bluerov2_heavy.xml`` (8 T200 thrusters).
* ``hex10``: a 10 kg vehicle with 3 horizontal and 3 vertical linear thrusters (±25 N, dead-zone
  −0.5/+0.6 N, 0.05 s lag), generated here (``hex10_xml``): hydrodynamic coefficients of the
  BlueROV2's order, 1.5 cm BG, 0.3 % positively buoyant.

A shipped model joins with one entry in ``SHIPPED`` (e.g. ``"bluerov2": "bluerov2.xml"``).
``python tools/vehicle_family.py`` writes the family and prints every member's summary; run it on
your own MJCF with ``--model PATH`` (scaled like the RexROV with ``--scales``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from uvdp_mj.core.data import models_dir

#: the RexROV scales of the default family
SCALES = (0.15, 0.4, 1.0, 2.0)

#: shipped models that are members as they are: name → (file in models/, physics step s)
SHIPPED = {
    "bluerov2_heavy": ("bluerov2_heavy.xml", 0.0005),
    "bluerov2": ("bluerov2.xml", 0.0005),  # the standard BlueROV2: pitch passive (rank 5)
}


@dataclass(frozen=True)
class Member:
    """One vehicle of the family: its name, MJCF path, and the physics step it runs at (s)."""

    name: str
    model: Path
    timestep: float
    scale: float = 1.0  #: the geometric scale (1 for shipped and generated vehicles)


def _fmt(values) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def _nums(text: str) -> list[float]:
    return [float(v) for v in text.split()]


def _scale_attr(el: ET.Element, name: str, f: float) -> None:
    if name in el.attrib:
        el.set(name, _fmt(v * f for v in _nums(el.attrib[name])))


def scaled_xml(source: str | Path, s: float) -> str:
    """The MJCF text of ``source`` scaled geometrically by ``s`` (Froude; module docstring).

    Works on a model written like ``models/rov6dof.xml``: one free body with an explicit
    ``<inertial>`` (``fullinertia`` or ``diaginertia``), the ``<custom>`` numerics of
    ``uvdp_mj.physics.vehicle.NUMERICS``, thrusters as ``<motor>`` with ``ctrlrange`` and the linear
    thruster's user fields (dead-zone lower, upper, time constant).
    """
    if not s > 0:
        raise ValueError(f"scale must be > 0, got {s!r}")
    root = ET.parse(source).getroot()
    root.set("model", f"{root.get('model', 'vehicle')}_x{s:g}")
    for el in root.iter("inertial"):
        _scale_attr(el, "pos", s)
        _scale_attr(el, "mass", s**3)
        _scale_attr(el, "fullinertia", s**5)
        _scale_attr(el, "diaginertia", s**5)
    for tag in ("geom", "site", "body"):
        for el in root.iter(tag):
            for attr in ("pos", "size", "fromto"):
                _scale_attr(el, attr, s)
    for el in root.iter("numeric"):
        name, data = el.get("name"), _nums(el.get("data", ""))
        if name == "added_mass":
            rot = [0, 0, 0, 1, 1, 1]
            data = [v * s ** (3 + rot[k // 6] + rot[k % 6]) for k, v in enumerate(data)]
        elif name == "damping_linear":
            data = [v * s ** (2.5 if k < 3 else 4.5) for k, v in enumerate(data)]
        elif name == "damping_quadratic":
            data = [v * s ** (2.0 if k < 3 else 5.0) for k, v in enumerate(data)]
        elif name == "volume":
            data = [v * s**3 for v in data]
        elif name == "center_of_buoyancy":
            data = [v * s for v in data]
        el.set("data", _fmt(data))
    for el in root.iter("motor"):
        _scale_attr(el, "ctrlrange", s**3)
        if "user" in el.attrib:
            u = _nums(el.attrib["user"])
            model = u[3] if len(u) > 3 else 0.0
            if model != 0.0:
                raise ValueError("scaled_xml: only linear thrusters (user field 4 = 0) scale")
            for k in range(min(2, len(u))):
                u[k] *= s**3
            if len(u) > 2:
                u[2] *= math.sqrt(s)
            el.set("user", _fmt(u))
    ET.indent(root, space="  ")
    head = (
        f"<!-- generated by uvdp_mj.studies.vehicle_family.scaled_xml: {Path(source).name} scaled "
        f"geometrically by {s:g} (Froude rules in the module docstring) -->\n"
    )
    return head + ET.tostring(root, encoding="unicode") + "\n"


def hex10_xml() -> str:
    """A 10 kg vehicle with 3 horizontal + 3 vertical linear thrusters (module docstring).

    Horizontal thrusters on a 0.2 m circle at 0°, 120°, 240°, 5 cm below the CG, thrust axis
    turned 60° from the radial (so their forces span X, Y and their moments N); vertical thrusters
    on the same circle at 60°, 180°, 300°, thrust along +z (they span Z, K, M). Rank 6.
    """
    mass, r, zh = 10.0, 0.2, 0.05
    vol = 1.003 * mass / 1028.0
    sites, motors = [], []
    for k in range(3):
        a = math.radians(120.0 * k)
        b = a + math.radians(60.0 + 90.0)
        pos = (r * math.cos(a), r * math.sin(a), zh)
        axis = (math.cos(b), math.sin(b), 0.0)
        sites.append((f"h{k}", pos, axis))
    for k in range(3):
        a = math.radians(60.0 + 120.0 * k)
        sites.append((f"v{k}", (r * math.cos(a), r * math.sin(a), 0.0), (0.0, 0.0, 1.0)))
    site_xml = "\n".join(
        f'      <site name="{n}" class="thruster" pos="{_fmt(p)}" zaxis="{_fmt(z)}"/>'
        for n, p, z in sites
    )
    motors = "\n".join(
        f'    <motor name="{n}" class="thruster" site="{n}" gear="0 0 1 0 0 0" ctrlrange="-25 25"/>'
        for n, _, _ in sites
    )
    return f"""<!-- generated by uvdp_mj.studies.vehicle_family.hex10_xml: a 10 kg vehicle, 3 horizontal +
  3 vertical linear thrusters (+-25 N, dead-zone -0.5/+0.6 N, 0.05 s lag). NED/FRD, SI. -->
<mujoco model="hex10">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0005" gravity="0 0 9.81" integrator="Euler" density="0" viscosity="0"/>
  <size nuser_actuator="3"/>
  <default>
    <default class="hex10">
      <site group="4" size="0.01"/>
      <default class="thruster">
        <site size="0.015" rgba="1 0.3 0 1"/>
        <motor user="-0.5 0.6 0.05"/>
      </default>
    </default>
  </default>
  <custom>
    <numeric name="added_mass" size="36" data="
      5 0 0 0 0 0
      0 6 0 0 0 0
      0 0 12 0 0 0
      0 0 0 0.12 0 0
      0 0 0 0 0.12 0
      0 0 0 0 0 0.15"/>
    <numeric name="damping_linear" size="6" data="8 9 14 0.4 0.4 0.3"/>
    <numeric name="damping_quadratic" size="6" data="80 100 120 0.8 0.8 0.6"/>
    <numeric name="volume" size="1" data="{vol:.10g}"/>
    <numeric name="fluid_density" size="1" data="1028"/>
    <numeric name="center_of_buoyancy" size="3" data="0 0 -0.015"/>
  </custom>
  <worldbody>
    <body name="hex10" childclass="hex10">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{mass:g}" diaginertia="0.16 0.16 0.25"/>
      <geom name="hull" type="cylinder" size="0.22 0.08" group="2" contype="0" conaffinity="0"/>
      <geom name="hull_collision" type="box" size="0.22 0.22 0.1" group="3"/>
      <site name="imu" pos="0 0 0"/>
{site_xml}
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>
"""


def family(
    out_dir: str | Path,
    scales=SCALES,
    shipped=tuple(SHIPPED),
    hex10: bool = True,
    source: str | Path | None = None,
) -> list[Member]:
    """Write the family's generated MJCFs into ``out_dir`` and return every member.

    scales: the RexROV scales (or of ``source``, an MJCF written like ``models/rov6dof.xml``);
    shipped: names of ``SHIPPED`` models to include as they are; hex10: include the 10 kg vehicle.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    src = Path(source) if source is not None else models_dir() / "rov6dof.xml"
    stem = "rexrov" if source is None else src.stem
    members = []
    for s in scales:
        path = out / f"{stem}_x{s:g}.xml"
        path.write_text(scaled_xml(src, float(s)))
        members.append(Member(f"{stem}_x{s:g}", path, 0.001, float(s)))
    for name in shipped:
        file, dt = SHIPPED[name]
        members.append(Member(name, models_dir() / file, dt))
    if hex10:
        path = out / "hex10.xml"
        path.write_text(hex10_xml())
        members.append(Member("hex10", path, 0.0005))
    return members


#: the two family cases: name → (setpoint [x y z m, φ θ ψ deg], description)
CASES = {
    "beam_current": ([0, 0, 0, 0, 0, 0], "station keeping in a 0.2 m/s beam current"),
    "heading_offset": ([1, 0, 0, 0, 0, 45], "45° heading step and 1 m offset, same current"),
}


def scenario_text(
    member: Member,
    case: str,
    controller: str,
    preset: str,
    duration: float = 60.0,
    control_period: float = 0.001,
    current: float = 0.2,
    deadzone: str = "none",
) -> str:
    """A scenario (TOML) of ``case`` (``CASES``) for ``member``: the current flows east (beam-on at
    heading 0), no disturbance, noise-free; ``deadzone`` = "none" (default: the presets' bandwidth
    and integral rules are the question; a T200's dead-band is inverted by the loop) or
    "thruster" (each thruster's own dead-zone from the model, left to the controller)."""
    setpoint, desc = CASES[case]
    return f"""[scenario]
name = "family_{member.name}_{case}"
duration = {duration!r}
seed = 0
description = "vehicle family: {desc}"

[sim]
timestep = {member.timestep!r}
control_period = {control_period!r}

[vehicle]
model = "{Path(member.model).as_posix()}"

[plant.deadzone]
level = "{deadzone}"

[plant.current]
velocity = [0.0, {current!r}, 0.0]

[reference]
setpoint = {setpoint!r}
prefilter = {{ zeta = 1.0, omega = 0.5 }}

[controller]
name = "{controller}"
preset = "{preset}"

[output]
rerun = false
plots = false
decimation = 10
"""


#: the preset grid of the family check: (controller, preset)
PRESETS = (
    ("pid", "default"),
    ("pid", "tuned"),
    ("smc", "default"),
    ("smc", "tuned"),
    ("ctpid", "default"),
    ("drfnn", "robust"),
)


def run_case(
    member: Member,
    case: str,
    controller: str,
    preset: str,
    out_dir: str | Path,
    duration: float = 60.0,
    transient: float | None = None,
    sets=(),
    deadzone: str = "none",
) -> dict:
    """Run one family case and measure it: final |position error| (m, the largest DOF), final
    |attitude error| (deg), thrust total variation (N, every physics step: the loop's
    accumulator), and the share of the time after ``transient`` (default: the second half) that
    any thruster sits at a limit (|u| within 0.1 % of its limit), and the status."""
    import warnings

    import numpy as np

    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.simulation.sim import run

    path = Path(out_dir) / f"{member.name}_{case}_{controller}_{preset}.toml"
    text = scenario_text(member, case, controller, preset, duration, deadzone=deadzone)
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scn = load_scenario(path, ["output.decimation=1", *sets])
        res = run(scn)
    from uvdp_mj.physics.vehicle import describe, load_model

    v = describe(load_model(member.model), str(member.model))
    lo = np.array([t.min_thrust for t in v.thrusters])
    hi = np.array([t.max_thrust for t in v.thrusters])
    t0 = duration / 2 if transient is None else transient
    after = res.t >= t0
    u = res.thrust[after]
    at_limit = np.any((u >= hi * (1 - 1e-3)) | (u <= lo * (1 - 1e-3)), axis=1)
    # the bar is on the actuated DOFs; a passive one (the standard BlueROV2's pitch) settles
    # where its righting moment balances the thrusters' coupling, reported apart
    act = np.asarray(v.actuated_mask, bool) if hasattr(v, "actuated_mask") else np.ones(6, bool)
    e_all = np.abs(res.e[-1])
    e = np.where(act, e_all, 0.0)
    passive = np.where(act, 0.0, e_all)
    return {
        "member": member.name,
        "case": case,
        "controller": f"{controller}:{preset}",
        "status": res.status,
        "pos_err": float(e[:3].max()),
        "att_err": float(np.degrees(e[3:].max())),
        "passive_err_deg": float(np.degrees(passive[3:].max())),
        "tv": float(res.accum["thrust_tv"]),
        "sat_share": float(at_limit.mean()) if at_limit.size else 0.0,
        "wall": float(res.wall_time),
    }
