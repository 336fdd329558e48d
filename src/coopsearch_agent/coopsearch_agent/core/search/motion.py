"""Chapter 3 agent kinematics and the cells a footprint sweeps.

Agents move at constant speed and, at each decision step, turn by -phi, 0 or
+phi before flying straight for one step (thesis section 3.4.1.2: "that action
can be performed immediately and then the agent continues its mission in a
straight path until the next decision time step").  Headings are discretised
into ``n_headings`` equal sectors, heading index ``h`` meaning an angle of
``h * 2 pi / n_headings`` counter-clockwise from +x.

Grid conventions used throughout coopsearch: a grid of ``height`` rows and
``width`` columns, arrays shaped ``(height, width)``, cell (row i, col j)
covering ``x in [j, j+1)``, ``y in [i, i+1)`` in grid units, flat index
``q = i * width + j``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.mission.schema import Mission

#: Turns an agent can choose: clockwise by phi, straight, counter-clockwise by phi.
TURNS = (-1, 0, 1)

#: Direction cosines smaller than this are rounding noise and taken as zero.
DIRECTION_SNAP = 1e-12


@dataclass(frozen=True)
class MotionModel:
    """Constant-speed, limited-turn kinematics on a bounded grid.

    Parameters
    ----------
    width, height : int
        Grid size [cells].
    speed : float
        Distance per step [cells/step], > 0.
    n_headings : int
        Number of discrete headings, >= 3.
    turn_steps : int
        Heading indices turned by one action (phi = turn_steps * 2 pi / n_headings).
    footprint : int
        Side of the square sensor footprint [cells], >= 1.
    """

    width: int
    height: int
    speed: float
    n_headings: int
    turn_steps: int
    footprint: int

    def __post_init__(self):
        for name in ('width', 'height', 'footprint'):
            if int(getattr(self, name)) < 1:
                raise ValueError(f'{name} must be a positive integer, got {getattr(self, name)!r}')
        if not np.isfinite(self.speed) or self.speed <= 0:
            raise ValueError(f'speed must be a finite number > 0, got {self.speed!r}')
        if self.n_headings < 3:
            raise ValueError(f'n_headings must be >= 3, got {self.n_headings!r}')
        if not 1 <= self.turn_steps < self.n_headings:
            raise ValueError(f'turn_steps must be in [1, n_headings), got {self.turn_steps!r}')

    @property
    def phi(self) -> float:
        """Turning angle of one action [rad]."""
        return 2.0 * np.pi * self.turn_steps / self.n_headings

    @property
    def n_cells(self) -> int:
        return self.width * self.height

    def heading_angle(self, heading_index):
        """Angle [rad] of heading index (array-friendly)."""
        return np.asarray(heading_index) * (2.0 * np.pi / self.n_headings)

    def step(self, x, y, heading_index, turn):
        """Apply one action; array-friendly.

        Returns ``(x1, y1, h1)``: position after the move [cells] and the new heading
        index.  Positions are not clipped: check :meth:`inside`.
        """
        h1 = (np.asarray(heading_index) + np.asarray(turn) * self.turn_steps) % self.n_headings
        theta = self.heading_angle(h1)
        # snap the rounding noise of cos/sin at multiples of 90 degrees (cos(3 pi / 2) = -1.8e-16),
        # so an agent flying along a grid line stays on it
        c, s = np.cos(theta), np.sin(theta)
        c = np.where(np.abs(c) < DIRECTION_SNAP, 0.0, c)
        s = np.where(np.abs(s) < DIRECTION_SNAP, 0.0, s)
        return (
            np.asarray(x, dtype=float) + self.speed * c,
            np.asarray(y, dtype=float) + self.speed * s,
            h1,
        )

    def inside(self, x, y):
        """True where a position lies in the grid."""
        x = np.asarray(x)
        y = np.asarray(y)
        return (x >= 0.0) & (x < self.width) & (y >= 0.0) & (y < self.height)

    def clip(self, x, y):
        """Clamp a position into the grid (used by the simulator for a forced move)."""
        eps = 1e-9
        return (
            float(np.clip(x, 0.0, self.width - eps)),
            float(np.clip(y, 0.0, self.height - eps)),
        )

    def footprint_cells(self, x, y):
        """Flat indices of the square footprint centred at (x, y), clipped to the grid.

        Returns a sorted ``(N,) int64`` array (N <= footprint**2).
        """
        return self._cells_at(
            np.atleast_1d(np.asarray(x, dtype=float)), np.atleast_1d(np.asarray(y, dtype=float))
        )

    def swept_cells(self, x0, y0, x1, y1):
        """Cells the footprint covers while moving from (x0, y0) to (x1, y1).

        Exact for the snapped square footprint: the block is constant between
        the times its corner crosses a cell boundary, so it is evaluated once in
        each such interval and at the end point.  Cells of the start block are
        left out (they were read at the end of the previous step) unless the end
        block holds them again.  Returns a sorted ``(N,) int64`` array.
        """
        s = self.footprint
        ts = [np.array([0.0, 1.0])]
        for p0, p1 in ((x0, x1), (y0, y1)):
            a = p0 - s / 2.0 + 0.5  # the corner coordinate whose floor is the block's index
            d = p1 - p0
            if d != 0.0:
                lo, hi = sorted((a, a + d))
                ks = np.arange(np.floor(lo) + 1.0, np.ceil(hi))
                ts.append((ks - a) / d)
        t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
        mid = (t[:-1] + t[1:]) / 2.0
        xs = np.append(x0 + mid * (x1 - x0), x1)
        ys = np.append(y0 + mid * (y1 - y0), y1)
        swept = self._cells_at(xs, ys)
        start = self._cells_at(np.array([float(x0)]), np.array([float(y0)]))
        end = self._cells_at(np.array([float(x1)]), np.array([float(y1)]))
        return np.union1d(np.setdiff1d(swept, start, assume_unique=True), end)

    def _cells_at(self, xs, ys):
        s = self.footprint
        col0 = np.floor(xs - s / 2.0 + 0.5).astype(np.int64)
        row0 = np.floor(ys - s / 2.0 + 0.5).astype(np.int64)
        off = np.arange(s, dtype=np.int64)
        cols = (col0[:, None, None] + off[None, None, :]).repeat(s, axis=1)
        rows = (row0[:, None, None] + off[None, :, None]).repeat(s, axis=2)
        ok = (cols >= 0) & (cols < self.width) & (rows >= 0) & (rows < self.height)
        return np.unique(rows[ok] * self.width + cols[ok])


def motion_model(mission: Mission) -> MotionModel:
    """The kinematics of a mission's agents (every agent and the simulator use the same)."""
    a = mission.agents
    return MotionModel(
        width=mission.grid.width,
        height=mission.grid.height,
        speed=a.speed,
        n_headings=a.n_headings,
        turn_steps=mission.turn_steps,
        footprint=mission.sensor.footprint,
    )


def recall_step_limit(motion: MotionModel) -> int:
    """The most steps a recall lasts: a straight flight along the grid's diagonal plus two
    full turning circles (one to turn towards the start, one to spare for the approach).

    A bound, not an estimate: the greedy rule gets home far sooner from almost everywhere
    (``test_recall.py`` measures it), and the simulator ends a recall at this many steps
    whatever happened.  Returns an int >= 1 [steps].
    """
    diagonal = math.hypot(motion.width, motion.height)
    circle = math.ceil(motion.n_headings / motion.turn_steps)
    return int(math.ceil(diagonal / motion.speed)) + 2 * circle
