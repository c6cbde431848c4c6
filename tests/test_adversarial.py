"""Property-based adversarial scenarios: ``uvdp run`` on generated scenario files.

Each example starts from a valid small scenario (0.2 s, a handful of tables at every depth: dead
zone, disturbance, current, waves, sensors, thrusters, a fault, the pre-filter, a preset with
params, limits) and applies 1–3 mutations anywhere in the document: a value replaced by NaN, ±inf,
0, a huge or tiny or negative number, a wrong type (string, bool, table, datetime, …), a list of
the wrong length or with one bad element, a key removed, or an unknown key added. The file is run
through the CLI **in-process** (``uvdp_mj.interfaces.cli.main`` with argv; stderr captured). The contract
(DESIGN.md §6):

* exit 0, or exit 1 with a summary.json whose status says why (the run finished but diverged or
  missed a limit): the summary is strict JSON (no NaN/inf);
* or exit 2 with exactly one ``uvdp: error: <file>: <key>: <message>`` line (warnings aside),
  the message in TOML's words (no pydantic internals), nothing written;
* never an exception out of ``main`` (a crash: exit 1 with a traceback).

The physics-step cap (``uvdp_mj.config.limits.MAX_STEPS``) is lowered to 5 000 steps for the test, so a
mutated duration or timestep that is valid but long is refused by that check (exit 2, naming the
key) instead of running for hours.

Default run: ``MAX_EXAMPLES`` examples, derandomized (the same cases every run, < 60 s);
``pytest -m slow tests/test_adversarial.py`` runs ``SLOW_EXAMPLES`` random ones.
"""

from __future__ import annotations

import contextlib
import copy
import datetime as dt
import io
import json
import math
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uvdp_mj.config import limits
from uvdp_mj.config.keyref import keys as schema_keys
from uvdp_mj.interfaces.cli import main
from uvdp_mj.simulation import output_size

REPO = Path(__file__).resolve().parents[1]
MODEL = str(REPO / "models" / "rov6dof.xml")
MAX_EXAMPLES = 500
SLOW_EXAMPLES = 2000
#: examples of the extreme-number property in the default run (derandomized)
EXTREME_EXAMPLES = 100
#: the step cap during the test (the base scenario takes 200 steps)
TEST_MAX_STEPS = 5000

BASE_CONSTANT = {
    "scenario": {"name": "adv", "duration": 0.2, "seed": 1, "description": "adversarial base"},
    "sim": {"timestep": 0.001, "control_period": 0.002, "integrator": "Euler"},
    "vehicle": {
        "model": MODEL,
        "initial_pose": [0.0, 0.0, 0.0, 0.0, 0.0, 10.0],
        "initial_velocity": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        "overrides": {
            "mass_scale": 1.0,
            "added_mass_scale": 1.0,
            "damping_scale": 1.0,
            "buoyancy_scale": 1.0,
        },
    },  # fmt: skip
    "plant": {
        "deadzone": {"level": "dof", "lower": -300.0, "upper": 400.0},
        "disturbance": {"amplitude": [50, 50, 20, 10, 10, 20], "omega": 0.1, "phase": 0.0},
        "current": {"velocity": [0.1, 0.0, 0.0]},
        "waves": {"hs": 0.5, "tp": 6.0, "gamma": 3.3, "direction": 30.0, "components": 20},
        "sensors": {"position_std": 0.001, "attitude_std": 0.01, "velocity_std": 0.001},
        "thrusters": {"lag": True, "time_constant": 0.05},
        "faults": [{"thruster": 2, "at": 0.1, "kind": "efficiency", "value": 0.5}],
    },
    "reference": {
        "setpoint": [0.5, 0.2, 0.3, 0.0, 0.0, 5.0],
        "prefilter": {"zeta": 3.0, "omega": [2.0, 2.0, 2.0, 2.0, 2.0, 2.0]},
    },
    "controller": {"name": "pid", "preset": "default", "params": {"frame": "earth"}},
    # a sensor list for the navigation keys to land in (the truth observer: the loop unchanged)
    "navigation": {
        "observer": "truth",
        "sensors": [{"kind": "depth", "rate": 10.0, "noise": 0.01}],
    },
    "expect": {
        "final_pose_error_max": [10, 10, 10, 90, 90, 90],
        "max_abs_thrust_max": 1e6,
        "status": "ok",
    },  # fmt: skip
    "output": {"rerun": False, "plots": False, "decimation": 5, "z_tolerance": 0.01},
}

BASE_GAUSS_MARKOV = copy.deepcopy(BASE_CONSTANT)
BASE_GAUSS_MARKOV["plant"]["current"] = {
    "speed": 0.2, "speed_std": 0.05, "speed_time_constant": 20.0, "speed_min": 0.0,
    "speed_max": 0.5, "direction": 45.0, "direction_std": 5.0, "direction_time_constant": 30.0,
    "direction_min": 0.0, "direction_max": 90.0, "bounds": "saturate",
}  # fmt: skip
BASE_GAUSS_MARKOV["plant"]["deadzone"] = {"level": "thruster", "lower": -20.0, "upper": 20.0}
BASE_GAUSS_MARKOV["plant"]["faults"] = [{"thruster": "thruster_5", "at": 0.05, "kind": "off"}]
del BASE_GAUSS_MARKOV["reference"]["setpoint"]
BASE_GAUSS_MARKOV["reference"]["waypoints"] = [[0, 0, 0, 0, 0, 0, 0], [0.1, 0.5, 0, 0.2, 0, 0, 10]]
BASE_GAUSS_MARKOV["controller"] = {"name": "smc"}
BASE_GAUSS_MARKOV["expect"] = {"status": "ok", "iae_max": [100, 100, 100, 1000, 1000, 1000]}
BASES = (BASE_CONSTANT, BASE_GAUSS_MARKOV)

#: values that break numbers, types and shapes
NUMBERS = (math.nan, math.inf, -math.inf, 0, 0.0, -0.0, -1, -1.5, 1e300, -1e300, 5e-324, 1e-300,
           2**63 - 1, -(2**63), 1e15, 0.5)  # fmt: skip
OTHERS = (True, False, "", "x", "nan", "1.0", [], {}, {"a": 1}, [[1.0]], [math.nan] * 6,
          [1.0] * 7, [0.0] * 3, [1, "x"], dt.datetime(2026, 1, 1, 12, 0), dt.date(2026, 1, 1),
          dt.time(12, 0), "../../etc/passwd", "é" * 200)  # fmt: skip
ADVERSARIAL = NUMBERS + OTHERS
#: factors of the "scale" mutation (a number, or every number of a list)
SCALES = (0, -1, 1e-9, 0.5, 2, 10, 1e9)
#: what the one error line may not say (pydantic's words and class names, not the file's)
INTERNALS = re.compile(
    r"Input should|valid tuple|valid dictionary|valid list|pydantic|Config\b|[A-Z][a-z]+Config"
    r"|instance of|Field required|constrained-|function-|Traceback"
)
#: exit code → examples, over the session (``pytest -s`` prints it at the end of the module)
TALLY: dict[int, int] = {}
#: the extreme-number tests' outcomes ("exit N" → cases)
EXTREME_TALLY: dict[str, int] = {}
ERROR_LINE = re.compile(r"^uvdp: error: (?P<file>\S+): (?P<key>[^:]+): (?P<msg>.+)$")


# -- a small TOML writer (every value the generator makes) -------------------------------------
def _key(k: str) -> str:
    return json.dumps(k, ensure_ascii=False)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dt.datetime | dt.date | dt.time):
        return v.isoformat()
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def to_toml(doc: dict) -> str:
    lines = [f"{_key(k)} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"[{_key(k)}]")
            lines += [f"{_key(kk)} = {_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


# -- mutations -----------------------------------------------------------------------------------
def paths(node, prefix=()) -> list[tuple]:
    """Every location of a document: tables, values and list items (as key/index tuples)."""
    out = []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        p = (*prefix, k)
        out.append(p)
        if isinstance(v, dict | list):
            out += paths(v, p)
    return out


def tables(node, prefix=()) -> list[tuple]:
    out = [prefix] if isinstance(node, dict) else []
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for k, v in items:
        if isinstance(v, dict | list):
            out += tables(v, (*prefix, k))
    return out


def at(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def shape_mutants(v) -> list:
    """Wrong lengths and one bad element of a list; a list of a scalar."""
    if isinstance(v, list):
        out = [v[:-1], [*v, v[-1] if v else 0], [], [v], v * 2]
        out += [[*v[:i], bad, *v[i + 1 :]] for i in range(len(v)) for bad in (math.nan, "x")][:4]
        return out
    return [[v], [v] * 6]


@st.composite
def mutated(draw):
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    done = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(("set", "set", "set", "scale", "shape", "delete", "unknown")))
        if kind == "unknown":
            where = draw(st.sampled_from(tables(doc)))
            name = draw(st.sampled_from(("bogus", "Duration", "timestep ", "lower", "__class__")))
            at(doc, where)[name] = copy.deepcopy(draw(st.sampled_from(ADVERSARIAL)))
            done.append((kind, (*where, name)))
            continue
        where = draw(st.sampled_from(paths(doc)))
        parent, last = at(doc, where[:-1]), where[-1]
        if kind == "delete":
            del parent[last]
        elif kind == "scale":  # a plausible value: the scenario may stay valid (and then runs)
            v = parent[last]
            factor = draw(st.sampled_from(SCALES))
            parent[last] = (
                [x * factor if isinstance(x, int | float) else x for x in v]
                if isinstance(v, list)
                else v * factor
                if isinstance(v, int | float) and not isinstance(v, bool)
                else v
            )
        elif kind == "shape":
            parent[last] = copy.deepcopy(draw(st.sampled_from(shape_mutants(parent[last]))))
        else:
            parent[last] = copy.deepcopy(draw(st.sampled_from(ADVERSARIAL)))
        done.append((kind, where))
    return doc, done


# -- the property ----------------------------------------------------------------------------------
def run_in_process(path: Path, out: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(["run", str(path), "--out", str(out), "--no-plots", "--no-rerun"])
        except SystemExit as exc:  # argparse's --help/--version only; anything else is a bug
            rc = exc.code if isinstance(exc.code, int) else 1
    return rc, err.getvalue()


def check_one(folder: Path, doc: dict, done: list, tally: dict) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scn.toml"
    path.write_text(to_toml(doc), encoding="utf-8")
    out = folder / "run"
    rc, err = run_in_process(path, out)
    case = f"mutations {done}\n{path.read_text()}\nstderr: {err}"
    lines = [ln for ln in err.splitlines() if not ln.startswith("uvdp: warning: ")]
    # a progress or compile note is not an error line
    lines = [ln for ln in lines if not ln.startswith("uvdp: compiling")]
    assert "Traceback" not in err, case
    TALLY[rc] = TALLY.get(rc, 0) + 1
    if rc == 2:
        tally["exit 2"] = tally.get("exit 2", 0) + 1
        assert len(lines) == 1, case
        m = ERROR_LINE.match(lines[0])
        assert m, case
        assert m["file"] == str(path), case
        assert not INTERNALS.search(lines[0]), case
        assert not out.exists(), case
    else:
        assert rc in (0, 1), case
        tally[f"exit {rc}"] = tally.get(f"exit {rc}", 0) + 1
        summary = json.loads(
            (out / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(c + case)
        )
        assert summary["passed"] is (rc == 0), case
        if rc == 1:
            assert summary["status"] in ("diverged", "expectation_failed"), case
    leftovers = [p.name for p in folder.iterdir() if p.name.startswith(".")]
    assert not leftovers, case


@pytest.fixture
def low_step_cap(monkeypatch):
    monkeypatch.setattr(limits, "MAX_STEPS", TEST_MAX_STEPS)


def test_the_base_scenarios_run(tmp_path, low_step_cap):
    for k, base in enumerate(BASES):
        tally: dict = {}
        check_one(tmp_path / f"base{k}", copy.deepcopy(base), [], tally)
        assert tally == {"exit 0": 1}, k


@settings(max_examples=MAX_EXAMPLES, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(case=mutated())
def test_adversarial_scenarios_exit_0_or_2_with_one_line(case, tmp_path_factory, low_step_cap):
    doc, done = case
    check_one(tmp_path_factory.mktemp("adv"), doc, done, {})


@pytest.mark.slow
@settings(max_examples=SLOW_EXAMPLES, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(case=mutated())
def test_adversarial_scenarios_many(case, tmp_path_factory, low_step_cap, request):
    if "slow" not in (request.config.option.markexpr or ""):
        pytest.skip("run with -m slow")
    doc, done = case
    check_one(tmp_path_factory.mktemp("adv"), doc, done, {})


@pytest.fixture(scope="module", autouse=True)
def _report_tally():
    yield
    print(f"\nadversarial scenarios by exit code: {dict(sorted(TALLY.items()))}")
    print(f"extreme numbers by exit code: {dict(sorted(EXTREME_TALLY.items()))}")


# -- every key of the schema at extreme numbers (issue 24, item 9) ------------------------------
#: every leaf key of the scenario schema, as the key reference lists it (``uvdp_mj.config.keyref``; a list
#: of tables at its item 0): a key added to the schema is fuzzed without editing this test
SCHEMA_KEYS = tuple(k.key.replace("[i]", "[0]") for k in schema_keys())
#: numbers no physical key takes: the largest/smallest floats, subnormals, nan, ±inf, integers
#: beyond 64 bits (2**70 = 1180591620717411303424 crashed sim.build), one beyond any float
EXTREMES = (1e308, -1e308, 1.7976931348623157e308, 1e-320, -1e-320, 5e-324, math.nan, math.inf,
            -math.inf, 2**63, -(2**63) - 1, 2**64, 2**70, -(2**70), 10**400, -0.0)  # fmt: skip


def controller_param_keys(name: str) -> list[str]:
    """``controller.params.<field>`` for every field of a controller's parameter dataclass."""
    import dataclasses

    from uvdp_mj.control.controller import get_controller_class

    return [
        f"controller.params.{f.name}" for f in dataclasses.fields(get_controller_class(name).Params)
    ]


def _key_parts(key: str) -> list:
    return [int(p[1:-1]) if p.startswith("[") else p for p in re.findall(r"\[\d+\]|[^.\[\]]+", key)]


def _has(doc: dict, key: str) -> bool:
    cur = doc
    for p in _key_parts(key):
        try:
            cur = cur[p]
        except (KeyError, IndexError, TypeError):
            return False
    return True


def set_key(doc: dict, key: str, value, element: int | None = None) -> dict:
    """``doc`` with ``key`` set to ``value`` (tables created), or with item ``element`` of the
    key's list (every row's item, for a list of rows) set to it."""
    parts = _key_parts(key)
    cur = doc
    for p in parts[:-1]:
        cur = cur[p] if isinstance(p, int) else cur.setdefault(p, {})
    last = parts[-1]
    old = cur.get(last)
    if element is not None and isinstance(old, list) and old:
        if all(isinstance(r, list) and r for r in old):  # rows: one column of every row
            cur[last] = [[*r[: element % len(r)], value, *r[element % len(r) + 1 :]] for r in old]
        else:
            j = element % len(old)
            cur[last] = [*old[:j], value, *old[j + 1 :]]
    else:
        cur[last] = value
    return doc


def base_for(key: str) -> dict:
    """A copy of the first base scenario that has ``key`` (else the first base)."""
    return copy.deepcopy(next((b for b in BASES if _has(b, key)), BASES[0]))


def test_the_schema_keys_are_all_fuzzed():
    assert len(SCHEMA_KEYS) >= 65
    for key in ("sim.control_period", "plant.waves.hs", "plant.faults[0].at", "output.decimation"):
        assert key in SCHEMA_KEYS
    # a key either base lacks is added by set_key (and then validated with the rest)
    missing = [k for k in SCHEMA_KEYS if not any(_has(b, k) for b in BASES)]
    doc = set_key(copy.deepcopy(BASE_CONSTANT), "plant.waves.water_depth", 1e308)
    assert doc["plant"]["waves"]["water_depth"] == 1e308 and "plant.waves.water_depth" in missing


def test_the_held_out_crashes_exit_2(tmp_path, low_step_cap):
    """issue 24: an OverflowError in sim.build and in ocean.jonswap, now one line naming the key."""
    for k, (key, value) in enumerate([("sim.control_period", 1180591620717411303424),
                                      ("plant.waves.hs", 1e308)]):  # fmt: skip
        tally: dict = {}
        check_one(tmp_path / f"c{k}", set_key(base_for(key), key, value), [("set", key)], tally)
        assert tally == {"exit 2": 1}, key


def run_library(folder: Path, doc: dict, done: list, tally: dict) -> None:
    """The library entry of ``uvdp run`` without its files: load (and the output-size check),
    build, execute, summarise. The contract: a one-line ``UvdpInputError`` naming the file (exit
    2), or a finished run whose summary is strict JSON with a status (exit 0 or 1)."""
    import warnings

    from uvdp_mj.config.scenario import load_scenario
    from uvdp_mj.core.errors import UvdpInputError
    from uvdp_mj.interfaces.output import build_summary
    from uvdp_mj.simulation import sim

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scn.toml"
    path.write_text(to_toml(doc), encoding="utf-8")
    case = f"mutations {done}\n{path.read_text()}"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scn = load_scenario(path)
            output_size.check_output_fits(scn, folder / "run", str(path))
            result = sim.execute(sim.build(scn))
            summary = build_summary(result, scn)
    except UvdpInputError as exc:
        line = str(exc)
        assert "\n" not in line and re.match(r"^[^:]+: [^:]+: .+$", line), (line, case)
        assert not INTERNALS.search(line), (line, case)
        tally["exit 2"] = tally.get("exit 2", 0) + 1
        return
    json.dumps(summary, allow_nan=False)  # strict JSON
    assert summary["status"] in ("ok", "diverged", "expectation_failed"), case
    rc = 0 if summary["passed"] else 1
    tally[f"exit {rc}"] = tally.get(f"exit {rc}", 0) + 1


def test_every_key_at_every_extreme_number(tmp_path, low_step_cap):
    """Each schema key set to each extreme number (the whole value, and the first item of a
    list), through the library entry of ``uvdp run``: bad input in one line, or a finished run
    with a strict-JSON summary; never another exception."""
    tally: dict = {}
    n = 0
    for key in SCHEMA_KEYS:
        for value in EXTREMES:
            for element in (None, 0):
                doc = base_for(key)
                current = at(doc, _key_parts(key)) if _has(doc, key) else None
                if element is not None and not isinstance(current, list):
                    continue  # an item only of a list
                doc = set_key(doc, key, value, element)
                run_library(tmp_path / f"e{n}", doc, [(key, value, element)], tally)
                n += 1
    # the controllers' own parameters (each base's controller class, its Params fields)
    for base in BASES:
        for key in controller_param_keys(base["controller"]["name"]):
            for value in EXTREMES:
                doc = set_key(copy.deepcopy(base), key, value)
                run_library(tmp_path / f"e{n}", doc, [(key, value)], tally)
                n += 1
    for k, v in tally.items():
        EXTREME_TALLY[k] = EXTREME_TALLY.get(k, 0) + v
    assert n >= (len(SCHEMA_KEYS) + 10) * len(EXTREMES)
    assert tally.get("exit 2", 0) > 0.8 * n, tally  # almost all are refused


@st.composite
def extreme_case(draw):
    key = draw(st.sampled_from(SCHEMA_KEYS))
    doc = copy.deepcopy(draw(st.sampled_from(BASES))) if draw(st.booleans()) else base_for(key)
    done = []
    for _ in range(draw(st.integers(1, 2))):
        value = draw(st.sampled_from(EXTREMES + NUMBERS))
        element = draw(st.sampled_from((None, 0, 1, 5, 6)))
        set_key(doc, key, copy.deepcopy(value), element)
        done.append((key, value, element))
        key = draw(st.sampled_from(SCHEMA_KEYS))
    return doc, done


@settings(max_examples=EXTREME_EXAMPLES, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(case=extreme_case())
def test_schema_keys_at_extreme_numbers(case, tmp_path_factory, low_step_cap):
    doc, done = case
    check_one(tmp_path_factory.mktemp("ext"), doc, done, EXTREME_TALLY)


@pytest.mark.slow
@settings(max_examples=SLOW_EXAMPLES, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(case=extreme_case())
def test_schema_keys_at_extreme_numbers_many(case, tmp_path_factory, low_step_cap, request):
    if "slow" not in (request.config.option.markexpr or ""):
        pytest.skip("run with -m slow")
    doc, done = case
    check_one(tmp_path_factory.mktemp("ext"), doc, done, EXTREME_TALLY)


# -- sweep files: the same mutations, validated (load_sweep and the campaign's draw) ------------
SWEEP_BASE = {
    "base": "base.toml",
    "name": "adv_sweep",
    "samples": 4,
    "seed": 0,
    "set": {"scenario.duration": 0.2, "expect": {}},
    "parameters": {
        "vehicle.overrides.mass_scale": {"uniform": [0.8, 1.2]},
        "plant.disturbance.omega": {"loguniform": [0.01, 0.5]},
        "plant.sensors.position_std": {"normal": [0.001, 0.0001]},
        "controller.name": {"choice": ["pid", "smc"]},
        "plant.current.velocity": [{"uniform": [-0.1, 0.1]}, 0.0, {"normal": [0, 0.01]}],
        "vehicle.overrides.buoyancy_scale": {"same_as": "vehicle.overrides.mass_scale"},
    },
}


@st.composite
def mutated_sweep(draw):
    doc = copy.deepcopy(SWEEP_BASE)
    done = []
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(("set", "set", "shape", "delete", "unknown")))
        if kind == "unknown":
            where = draw(st.sampled_from(tables(doc)))
            at(doc, where)["bogus"] = copy.deepcopy(draw(st.sampled_from(ADVERSARIAL)))
            done.append((kind, (*where, "bogus")))
            continue
        where = draw(st.sampled_from(paths(doc)))
        parent, last = at(doc, where[:-1]), where[-1]
        if kind == "delete":
            del parent[last]
        elif kind == "shape":
            parent[last] = copy.deepcopy(draw(st.sampled_from(shape_mutants(parent[last]))))
        else:
            parent[last] = copy.deepcopy(draw(st.sampled_from(ADVERSARIAL + EXTREMES)))
        done.append((kind, where))
    return doc, done


@settings(max_examples=300, derandomize=True, deadline=None, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(case=mutated_sweep())
def test_adversarial_sweep_files_validate_or_fail_in_one_line(case, tmp_path_factory):
    from uvdp_mj.config.scenario import load_sweep
    from uvdp_mj.core.errors import UvdpInputError

    doc, done = case
    folder = tmp_path_factory.mktemp("advsweep")
    (folder / "base.toml").write_text(to_toml(BASE_CONSTANT), encoding="utf-8")
    path = folder / "sweep.toml"
    path.write_text(to_toml(doc), encoding="utf-8")
    what = f"mutations {done}\n{path.read_text()}"
    try:
        cfg = load_sweep(path)
        cfg.draw()  # the campaign draws (a valid file always does)
    except UvdpInputError as exc:
        line = str(exc)
        assert "\n" not in line, what
        assert line.startswith(f"{path}: "), (line, what)
        assert re.match(r"^\S+: [^:]+: .+$", line), (line, what)
        assert not INTERNALS.search(line), (line, what)
