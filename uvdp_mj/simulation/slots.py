"""The loop state's named slots, allocated by owner: each part of a run takes its block.

The compiled loop keeps its state in four flat arrays (``loop.LoopData``): ``I`` (int64 scalars),
``F`` (float64 scalars), ``V6`` (rows of 6, one per 6-vector) and ``VN`` (rows of n, one per
thruster vector). A slot is an index into one of them, a module-level integer so that numba
folds it into the compiled code. ``Slots.take`` hands out consecutive indices to one owner at a
time, in the order of ``loop.py``'s declarations (fixed in one module, so every process gets the
same numbers — the on-disk kernel cache depends on it). The same owners fill their slots at
build time (``uvdp_mj.simulation.assembly``, one function each): a new term declares its slot in
its owner's block and fills it in its owner's assembler.
"""

from __future__ import annotations


class Slots:
    """The named slots of one loop array, each with the part of the run that owns it."""

    def __init__(self, array: str):
        self.array = array
        self.size = 0
        self.owner: dict[str, str] = {}  # slot name → owner
        self.index: dict[str, int] = {}  # slot name → first index
        self.width: dict[str, int] = {}  # slot name → how many indices it spans

    def take(self, owner: str, names: str):
        """Consecutive indices for ``names`` ("A B:3 C": B is 3 wide), owned by ``owner``;
        one int for one name, else a tuple in the order given."""
        out = []
        for item in names.split():
            name, _, width = item.partition(":")
            if name in self.index:
                raise ValueError(f"{self.array}: slot {name} taken twice")
            self.index[name] = self.size
            self.owner[name] = owner
            self.width[name] = int(width or 1)
            out.append(self.size)
            self.size += int(width or 1)
        return out[0] if len(out) == 1 else tuple(out)

    def spans(self) -> dict[str, range]:
        """{slot name: the indices it spans} (the range and overlap test)."""
        return {n: range(i, i + self.width[n]) for n, i in self.index.items()}

    def by_owner(self) -> dict[str, list[str]]:
        """{owner: [slot names]} in allocation order (for the documentation and the tests)."""
        table: dict[str, list[str]] = {}
        for name, owner in self.owner.items():
            table.setdefault(owner, []).append(name)
        return table
