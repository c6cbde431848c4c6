"""Offsets of the navigation's flat rows and regions, handed out by an allocator.

The compiled navigation keeps its data in flat float64/int64 arrays (``loopkernels``' ``nf`` and
``ni``, the EKF's sensor and parameter rows, a sensor's spec and error rows). A column offset is a
module-level integer so that numba folds it into the kernels; ``Columns.take`` hands them out in
declaration order, so none is numbered by hand and two fields cannot overlap. ``Regions`` does
the same at run time for the regions whose sizes depend on the sensors (``NavBlock.build``).
(``uvdp_mj.simulation.slots`` is the loop's own allocator; navigation sits below it.)
"""

from __future__ import annotations


class Columns:
    """The named columns of one flat row (or block), in declaration order."""

    def __init__(self, row: str):
        self.row = row
        self.size = 0
        self.width: dict[str, int] = {}  # name → width
        self.index: dict[str, int] = {}  # name → first column

    def take(self, names: str):
        """Consecutive columns for ``names`` ("A B:3 C": B is 3 wide); one int for one name, else
        a tuple in the order given."""
        out = []
        for item in names.split():
            name, _, width = item.partition(":")
            if name in self.index:
                raise ValueError(f"{self.row}: column {name} taken twice")
            self.index[name] = self.size
            self.width[name] = int(width or 1)
            out.append(self.size)
            self.size += self.width[name]
        return out[0] if len(out) == 1 else tuple(out)


class Regions:
    """Run-time regions of one flat array: ``add(name, size)`` returns the region's offset."""

    def __init__(self, start: int = 0):
        self.size = start
        self.offset: dict[str, int] = {}

    def add(self, name: str, size: int) -> int:
        if name in self.offset:
            raise ValueError(f"region {name} added twice")
        self.offset[name] = self.size
        self.size += int(size)
        return self.offset[name]

    def __getitem__(self, name: str) -> int:
        return self.offset[name]
