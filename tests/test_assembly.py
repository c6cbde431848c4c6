"""The loop's state by owner: every slot has one owner, and every owner an assembler in build.

The slots are read from ``loop.SLOTS`` (what the kernels index) and ``sim.build``'s calls are
read from its source with ``ast``, independently of the allocator's own bookkeeping.
"""

from __future__ import annotations

import ast
import inspect

import pytest

from uvdp_mj.simulation import assembly, loop, sim
from uvdp_mj.simulation.slots import Slots


def _build_calls() -> list[str]:
    tree = ast.parse(inspect.getsource(sim.build))
    return [
        n.func.attr
        for n in ast.walk(tree)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.value.id == "A"
    ]


@pytest.mark.parametrize("array", sorted(loop.SLOTS))
def test_slots_are_distinct_and_fill_their_array(array):
    """No two names share an index, and the declared size is exactly what was taken."""
    s = loop.SLOTS[array]
    prefix = {"I": "I_", "F": "F_", "V6": "V_", "VN": "N_"}[array]
    taken = []
    for name, i in s.index.items():
        assert getattr(loop, prefix + name) == i, f"{prefix}{name} is not the allocated index"
        taken.append(i)
    assert len(set(taken)) == len(taken)
    assert getattr(loop, prefix + "SIZE") == s.size >= max(taken) + 1


def test_every_owner_has_an_assembler_called_by_build():
    calls = _build_calls()
    assert calls[0] == "begin" and calls[-1] == "finish"
    owners = {o for s in loop.SLOTS.values() for o in s.by_owner()}
    missing = sorted(o for o in owners if o not in calls or not hasattr(assembly, o))
    assert not missing, f"owners without an assembler in sim.build: {missing}"


def test_build_is_a_list_of_calls():
    """sim.build's body is its docstring, the assembler calls and the return: nothing else."""
    fn = ast.parse(inspect.getsource(sim.build)).body[0]
    stmts = fn.body[1:]  # after the docstring
    assert all(
        isinstance(s, (ast.Expr, ast.Assign, ast.Return)) and isinstance(s.value, ast.Call)
        for s in stmts
    )
    assert len(stmts) <= 20


def test_slots_refuse_a_name_twice_and_count_widths():
    s = Slots("X")
    assert s.take("a", "P Q:3 R") == (0, 1, 4)
    assert s.take("b", "S") == 5 and s.size == 6
    assert s.by_owner() == {"a": ["P", "Q", "R"], "b": ["S"]}
    with pytest.raises(ValueError, match="taken twice"):
        s.take("c", "Q")


def test_assembled_arrays_have_the_declared_shapes():
    import uvdp_mj

    scn = uvdp_mj.load_scenario(
        "scenarios/paper_case.toml", ["scenario.duration=0.01", "expect={}"]
    )
    s = sim.build(scn)
    Ld = s.loop
    assert Ld.I.shape == (loop.I_SIZE,) and Ld.V6.shape == (loop.V_SIZE, 6)
    assert Ld.VN.shape == (loop.N_SIZE, s.vehicle.n_thrusters)
    assert Ld.F.shape[0] >= loop.F_SIZE and Ld.I[loop.I_OCEAN] == loop.F_SIZE
    # the run's own slots, as the scenario says
    assert Ld.I[loop.I_NSTEPS] == round(0.01 / scn.sim.timestep)
    assert Ld.I[loop.I_CTRL_EVERY] == round(scn.sim.control_period / scn.sim.timestep)
    assert Ld.F[loop.F_DT] == scn.sim.timestep
