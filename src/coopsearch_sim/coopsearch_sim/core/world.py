"""The simulated world of one mission: kinematics, sensing, the channel, scoring, the clock.

The simulator node and the in-process runner both drive :class:`MissionSim`,
so the two produce the same trajectories for the same seed.  Random draws come
from generators seeded by the mission seed, one stream per purpose, in a fixed
order (agents by id, cells ascending), so a run is reproducible bit for bit.
An operator may end a mission early (:meth:`MissionSim.abort`) or call the team back
(:meth:`MissionSim.recall`, the flight home of :mod:`coopsearch_sim.core.recall`); neither
draws a random number, so the steps before them are those of an uninterrupted run.
"""

from __future__ import annotations

import collections
import enum
from dataclasses import dataclass

import numpy as np

from coopsearch_agent.core.belief.base import KNOWN_NUMBER, WHOLE_FOOTPRINT
from coopsearch_agent.core.belief.scenario import make_sensor
from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.search.motion import motion_model
from coopsearch_agent.core.types import Reading
from coopsearch_sim.core import emulation
from coopsearch_sim.core.channel import Channel
from coopsearch_sim.core.recall import arrived, fly_home, recall_step_limit
from coopsearch_sim.core.truth import Scoreboard, draw_truth, truth_labels

# SeedSequence spawn keys of the simulator's independent random streams
_STREAM_TRUTH, _STREAM_SENSOR, _STREAM_COMMS = 2, 3, 4


class MissionState(enum.IntEnum):
    """Mirrors coopsearch_msgs/MissionStatus STATE_*."""

    WAITING = 0
    RUNNING = 1
    FINISHED = 2
    TIMED_OUT = 3
    ABORTED = 4  # stopped by the operator (/mission/abort)
    RETURNING = 5  # recalled by the operator (/mission/recall): flying back to the starts
    RECALLED = 6  # the recall is over (core/recall.py: every agent landed, or its step limit)

    @property
    def final(self) -> bool:
        """Nothing happens after a status in this state (:data:`FINAL_STATES`)."""
        return self in FINAL_STATES


#: The states that end a mission: its last status has one of them, and no other status does.
FINAL_STATES = (
    MissionState.FINISHED,
    MissionState.TIMED_OUT,
    MissionState.ABORTED,
    MissionState.RECALLED,
)


@dataclass(frozen=True)
class StepRecord:
    """What happened at one step (one row of steps.csv, one MissionStatus message)."""

    step: int
    state: MissionState
    n_targets: int
    found_true: int
    found_false: int
    live_agents: int
    positives: int
    cells_sensed: int
    agent_ids: tuple
    x_m: tuple
    y_m: tuple
    heading_index: tuple


class MissionSim:
    """The whole simulated world of one mission, advanced one step at a time.

    ``trajectory_window``: how many of each agent's last positions :attr:`trajectories` keeps
    (None: the whole mission, for the in-process runner's outputs; the simulator node, which
    may run for as long as the robots fly, keeps the last one only: its memory stays flat).
    """

    def __init__(self, mission: Mission, trajectory_window: int | None = None):
        if trajectory_window is not None and (
            isinstance(trajectory_window, bool)
            or not isinstance(trajectory_window, int)
            or trajectory_window < 1
        ):
            raise ValueError(
                f'trajectory_window must be None or an int >= 1, got {trajectory_window!r}'
            )
        self.mission = m = resolve(mission)
        self.motion = motion_model(m)
        self.ids = tuple(range(1, m.agents.count + 1))
        self.truth = draw_truth(m, np.random.default_rng([m.seed, _STREAM_TRUTH]))
        self.labels = truth_labels(m, self.truth)
        self.sensor = make_sensor(m)
        self.whole_footprint = m.belief.scenario in WHOLE_FOOTPRINT
        self.known_number = m.belief.scenario in KNOWN_NUMBER
        self._sensor_rng = np.random.default_rng([m.seed, _STREAM_SENSOR])
        res = m.grid.resolution_m
        self.channel = Channel(
            m.agents.count,
            m.comms.delay,
            m.comms.drop,
            m.comms.range_m / res,
            np.random.default_rng([m.seed, _STREAM_COMMS]),
            m.comms.outages,
        )
        self.x = {i: float(s[0]) for i, s in zip(self.ids, m.agents.start)}
        self.y = {i: float(s[1]) for i, s in zip(self.ids, m.agents.start)}
        self.h = {i: int(s[2]) for i, s in zip(self.ids, m.agents.start)}
        self.home = {i: (self.x[i], self.y[i]) for i in self.ids}  # the starts [cells]
        #: the step each agent joins at (agents.join_steps; 0 for all by default)
        self.join_step = {
            i: int(k) for i, k in zip(self.ids, m.agents.join_steps or [0] * len(self.ids))
        }
        self.live = {i: self.join_step[i] == 0 for i in self.ids}
        self.seq = {i: 0 for i in self.ids}
        self.step = 0
        self.state = MissionState.RUNNING
        self.score = Scoreboard(self.truth, self.known_number)
        self.time_to_find_all: int | None = None
        self.trajectories = {
            i: collections.deque([(self.x[i], self.y[i])], maxlen=trajectory_window)
            for i in self.ids
        }
        self.readings = {
            i: self._sense(i, self.motion.footprint_cells(self.x[i], self.y[i]))
            for i in self.ids
            if self.live[i]
        }
        self.inbox: dict[int, list] = {}
        self._landed: dict[int, bool] = {}  # agent -> landed, from a recall on
        self._recall_end: int | None = None  # the step a recall ends at the latest

    # ---- sensing -------------------------------------------------------------------------
    def _sense(self, agent_id: int, cells: np.ndarray) -> Reading:
        xy = (self.x[agent_id], self.y[agent_id])
        if cells.size == 0:
            outcomes = np.zeros(1 if self.whole_footprint else 0, dtype=np.int64)
        elif self.whole_footprint:
            outcomes = np.array(
                [
                    emulation.emulate_footprint_outcome(
                        self.sensor, self.labels, cells, self._sensor_rng, xy
                    )
                ],
                dtype=np.int64,
            )
        else:
            outcomes = np.asarray(
                emulation.emulate_cell_outcomes(
                    self.sensor, self.labels, cells, self._sensor_rng, xy
                ),
                dtype=np.int64,
            )
        self.seq[agent_id] += 1
        return Reading(
            agent_id=agent_id,
            step=self.step,
            seq=self.seq[agent_id],
            x=xy[0],
            y=xy[1],
            heading_index=self.h[agent_id],
            cells=cells,
            outcomes=outcomes,
            whole=self.whole_footprint,
        )

    # ---- one step ------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.state.final

    def live_ids(self) -> tuple:
        return tuple(i for i in self.ids if self.live[i])

    def fail_agent(self, agent_id: int) -> None:
        """Take an agent out of the mission (it stopped answering)."""
        self.live[agent_id] = False

    def rejoin_agent(self, agent_id: int) -> int:
        """Bring a failed agent back (its process restarted): it joins at the next step, where
        it was when it failed, with a first reading there, as a late joiner does.  Returns
        that step.  Raises ValueError for an agent that is live or not yet due to join."""
        if agent_id not in self.live:
            raise ValueError(f'agent_id must be one of {list(self.ids)}, got {agent_id!r}')
        if self.live[agent_id] or self.join_step[agent_id] > self.step:
            raise ValueError(f'agent {agent_id} has not failed: it cannot rejoin')
        self.join_step[agent_id] = self.step + 1
        return self.step + 1

    def advance(self, turns: dict, shares: dict, found: list) -> None:
        """Apply the live agents' turns for the current step and move to the next.

        ``turns``: {agent_id: -1|0|+1} (missing = straight); ``shares``: {agent_id:
        payload} handed to the channel; ``found``: Found declarations of this step.
        """
        if self.done:
            raise RuntimeError('the mission is over')
        if self.state is MissionState.RETURNING:
            raise RuntimeError('the mission was recalled: the team flies home (return_step)')
        positions = {i: (self.x[i], self.y[i]) for i in self.live_ids()}
        for i in sorted(shares):
            if i in positions:
                self.channel.send(self.step, i, shares[i], positions)
        self.score.declare(found)
        moves = {}
        for i in self.live_ids():
            turn = int(turns.get(i, 0))
            if turn not in (-1, 0, 1):
                turn = 0
            x1, y1, h1 = self.motion.step(self.x[i], self.y[i], self.h[i], turn)
            x1, y1 = self.motion.clip(float(x1), float(y1))
            moves[i] = (x1, y1, int(h1))
        self.step += 1
        for i, (x1, y1, h1) in moves.items():
            cells = self.motion.swept_cells(self.x[i], self.y[i], x1, y1)
            self.x[i], self.y[i], self.h[i] = x1, y1, h1
            self.trajectories[i].append((x1, y1))
            self.readings[i] = self._sense(i, cells)
        for i in self.ids:
            if not self.live[i]:
                self.readings.pop(i, None)
        for i in self.ids:  # late joiners come in at their start pose, with a first reading
            if self.join_step[i] == self.step:
                self.live[i] = True
                self.readings[i] = self._sense(
                    i, self.motion.footprint_cells(self.x[i], self.y[i])
                )
        self.inbox = self.channel.deliver(self.step)
        if self.truly_found == len(self.truth) and self.time_to_find_all is None:
            self.time_to_find_all = self.step
        done = self.score.complete
        if done:
            self.state = MissionState.FINISHED
        elif self.step >= self.mission.steps or not self.live_ids():
            self.state = MissionState.TIMED_OUT

    @property
    def sequential(self) -> bool:
        """Agents decide in id order within a step (``planner.decision_order``)."""
        return self.mission.planner.decision_order == 'sequential'

    def relay_decision(self, sender: int, payload) -> list:
        """The live agents after ``sender`` in id order that its decision of this step reaches
        now (``planner.decision_order: sequential``), by the channel's loss and range at the
        step's positions; the draws follow the receivers' order."""
        positions = {i: (self.x[i], self.y[i]) for i in self.live_ids()}
        if sender not in positions:
            return []
        return self.channel.relay_now(
            sender, payload, positions, [j for j in positions if j > sender], self.step
        )

    # ---- mission control (the operator's abort and recall) --------------------------------
    def abort(self) -> None:
        """End the mission now, at the current step: the agents stay where they are and the
        step's record (positions, readings, score) is kept, in state ``ABORTED``."""
        if self.done:
            raise RuntimeError(f'the mission is over ({self.state.name})')
        self.state = MissionState.ABORTED

    def recall(self) -> int:
        """Replace the planners by the flight home (:mod:`coopsearch_sim.core.recall`) from
        the current step on; returns the step by which the recall ends at the latest.

        The state becomes ``RETURNING``, or at once ``RECALLED`` if every live agent is already
        within one step of its start.  Then :meth:`return_step` advances the mission; the
        agents' turns, shares and declarations no longer apply."""
        if self.done:
            raise RuntimeError(f'the mission is over ({self.state.name})')
        if self.state is MissionState.RETURNING:
            raise RuntimeError('the mission is already returning')
        ids = self.live_ids()
        self.state = MissionState.RETURNING
        self._recall_end = self.step + recall_step_limit(self.motion)
        x, y, _, hx, hy = self._poses(ids)
        self._landed = dict(zip(ids, arrived(self.motion, x, y, hx, hy).tolist()))
        self._end_recall()
        return self._recall_end

    def _poses(self, ids) -> tuple:
        """``(x, y, heading_index, start_x, start_y)``, (N,) arrays of ``ids`` [cells]."""
        return (
            np.array([self.x[i] for i in ids], dtype=float),
            np.array([self.y[i] for i in ids], dtype=float),
            np.array([self.h[i] for i in ids], dtype=np.int64),
            np.array([self.home[i][0] for i in ids], dtype=float),
            np.array([self.home[i][1] for i in ids], dtype=float),
        )

    def return_step(self) -> None:
        """One step of the flight home (:func:`coopsearch_sim.core.recall.fly_home`): no
        sensing (a reading of no cells: the search is over) and no messages relayed; ends the
        mission (``RECALLED``) once every live agent has landed or at the recall's step
        limit."""
        if self.state is not MissionState.RETURNING:
            raise RuntimeError(f'the mission is not returning ({self.state.name})')
        ids = self.live_ids()
        x, y, h, hx, hy = self._poses(ids)
        landed = np.array([self._landed[i] for i in ids], dtype=bool)
        x1, y1, h1, landed1 = fly_home(self.motion, x, y, h, hx, hy, landed)
        self.step += 1
        for k, i in enumerate(ids):
            self.x[i], self.y[i], self.h[i] = float(x1[k]), float(y1[k]), int(h1[k])
            self._landed[i] = bool(landed1[k])
            self.trajectories[i].append((self.x[i], self.y[i]))
            self.readings[i] = Reading(
                agent_id=i,
                step=self.step,
                seq=self.seq[i],
                x=self.x[i],
                y=self.y[i],
                heading_index=self.h[i],
                cells=np.zeros(0, dtype=np.int64),
                outcomes=np.zeros(0, dtype=np.int64),
                whole=self.whole_footprint,
            )
        self.inbox = {}
        self._end_recall()

    def _end_recall(self) -> None:
        if all(self._landed.values()) or self.step >= self._recall_end:
            self.state = MissionState.RECALLED

    def away(self) -> tuple:
        """The live agents a recall has not brought within one step of their start."""
        return tuple(i for i in self.live_ids() if not self._landed.get(i, False))

    @property
    def truly_found(self) -> int:
        return self.score.found_true

    def record(self) -> StepRecord:
        res = self.mission.grid.resolution_m
        ids = self.live_ids()
        return StepRecord(
            step=self.step,
            state=self.state,
            n_targets=len(self.truth),
            found_true=self.score.found_true,
            found_false=self.score.found_false,
            live_agents=len(ids),
            positives=int(sum(int(self.readings[i].outcomes.sum()) for i in ids)),
            cells_sensed=int(sum(self.readings[i].cells.size for i in ids)),
            agent_ids=ids,
            x_m=tuple(self.x[i] * res for i in ids),
            y_m=tuple(self.y[i] * res for i in ids),
            heading_index=tuple(self.h[i] for i in ids),
        )
