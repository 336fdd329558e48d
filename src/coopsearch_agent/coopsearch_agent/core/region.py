"""A target's uncertainty region: one axis-aligned rectangle of cells, one orientation.

The mission file writes a region as ``[col0, row0, n_cols, n_rows]`` (x first, like every
pose in the stack); :class:`Region` keeps that order, so the schema, the priors, the
simulator's truth and the figures all read the same four numbers the same way.
"""

from __future__ import annotations

from typing import NamedTuple


class Region(NamedTuple):
    """Cells ``col0 <= j < col0 + n_cols``, ``row0 <= i < row0 + n_rows`` of a grid.

    A ``NamedTuple``, so it unpacks as ``c0, r0, nc, nr = region`` and dumps as a list.
    """

    col0: int
    row0: int
    n_cols: int
    n_rows: int

    @property
    def area(self) -> int:
        """Number of cells."""
        return self.n_cols * self.n_rows

    @property
    def slices(self) -> tuple[slice, slice]:
        """``(rows, cols)`` slices into an ``(H, W)`` map."""
        return (
            slice(self.row0, self.row0 + self.n_rows),
            slice(self.col0, self.col0 + self.n_cols),
        )

    def contains(self, col: int, row: int) -> bool:
        """True when cell ``(col, row)`` lies in the region."""
        return (
            self.col0 <= col < self.col0 + self.n_cols
            and self.row0 <= row < self.row0 + self.n_rows
        )

    def fits(self, width: int, height: int) -> bool:
        """True when the region has a positive size and lies inside a ``width x height`` grid."""
        return (
            self.col0 >= 0
            and self.row0 >= 0
            and self.n_cols >= 1
            and self.n_rows >= 1
            and self.col0 + self.n_cols <= width
            and self.row0 + self.n_rows <= height
        )

    def overlaps(self, other: Region) -> bool:
        """True when the two regions share a cell."""
        return not (
            self.col0 + self.n_cols <= other.col0
            or other.col0 + other.n_cols <= self.col0
            or self.row0 + self.n_rows <= other.row0
            or other.row0 + other.n_rows <= self.row0
        )
