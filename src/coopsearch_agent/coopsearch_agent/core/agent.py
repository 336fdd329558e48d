"""One search agent's decision core: fuse readings, detect found targets, plan.

The agent node and the in-process runner both drive this class, so a
distributed run and an in-process run with the same inputs take the same
decisions.  Malformed input is dropped and counted, never applied.
"""
from __future__ import annotations

import time
from collections import Counter

import numpy as np

from coopsearch_agent.core.belief import KnownTargetMaps, found_targets, uniform_region_prior
from coopsearch_agent.core.mission import Mission
from coopsearch_agent.core.motion import TURNS, MotionModel
from coopsearch_agent.core.types import Decision, Found, Reading, Share


def motion_model(mission: Mission) -> MotionModel:
    a = mission.agents
    return MotionModel(width=mission.grid.width, height=mission.grid.height, speed=a.speed,
                       n_headings=a.n_headings, turn_steps=mission.turn_steps,
                       footprint=mission.sensor.footprint)


def build_priors(mission: Mission) -> np.ndarray:
    """Prior maps ``(n_maps, H, W)``: one per real target, then the virtual target."""
    shape = (mission.grid.height, mission.grid.width)
    t = mission.targets
    maps = [uniform_region_prior(shape, region, t.prior_mass) for region in t.regions]
    if t.virtual:
        maps.append(np.full(shape, t.virtual_mass / (shape[0] * shape[1])))
    return np.array(maps).reshape((len(maps),) + shape)


def greedy_plan(motion: MotionModel, value: np.ndarray, x: float, y: float, h: int):
    """The myopic baseline: the turn whose swept cells hold the most value.

    Infeasible moves (leaving the grid) are never chosen; if all are, the one
    ending closest to the grid centre is.  Ties go to the first of TURNS.
    Returns ``(turn, gain, (x1, y1))``.
    """
    flat = value.ravel()
    best = None
    for turn in TURNS:
        x1, y1, _ = motion.step(x, y, h, turn)
        if not motion.inside(x1, y1):
            continue
        gain = float(flat[motion.swept_cells(x, y, float(x1), float(y1))].sum())
        if best is None or gain > best[1]:
            best = (turn, gain, (float(x1), float(y1)))
    if best is None:
        cx, cy = motion.width / 2.0, motion.height / 2.0
        ends = [motion.step(x, y, h, t)[:2] for t in TURNS]
        i = int(np.argmin([np.hypot(ex - cx, ey - cy) for ex, ey in ends]))
        best = (TURNS[i], 0.0, (float(ends[i][0]), float(ends[i][1])))
    return best


class AgentCore:
    """The decision core of agent ``agent_id`` (1-based) for one mission."""

    def __init__(self, mission: Mission, agent_id: int):
        if not 1 <= agent_id <= mission.agents.count:
            raise ValueError(f'agent_id must be in [1, {mission.agents.count}], got {agent_id!r}')
        self.mission = mission
        self.agent_id = agent_id
        self.motion = motion_model(mission)
        self.maps = KnownTargetMaps(build_priors(mission), mission.sensor.gamma, mission.sensor.epsilon)
        self.n_real = mission.targets.count
        self.searching = np.ones(self.maps.n_maps, dtype=bool)
        self.found: dict[int, Found] = {}
        self.last_seq: dict[int, int] = {}
        self.teammates: dict[int, Share] = {}
        self.dropped: Counter = Counter()
        self.applied = 0

    # ---- input ---------------------------------------------------------------------------
    def check_reading(self, r: Reading) -> str | None:
        """Why a reading must be dropped, or None if it is acceptable."""
        if not 1 <= r.agent_id <= self.mission.agents.count:
            return 'unknown agent id'
        if not (np.isfinite(r.x) and np.isfinite(r.y)):
            return 'non-finite sensor pose'
        if r.seq <= self.last_seq.get(r.agent_id, -1):
            return 'duplicate or stale sequence number'
        try:
            self.maps.validate(r.cells, r.outcomes)
        except ValueError:
            return 'cells outside the grid or bad outcomes'
        return None

    def apply_reading(self, r: Reading) -> bool:
        """Fuse one reading (own or a teammate's) into the maps; False if dropped."""
        reason = self.check_reading(r)
        if reason is not None:
            self.dropped[reason] += 1
            return False
        self.maps.update(r.cells, r.outcomes, active=self.searching)
        self.last_seq[r.agent_id] = r.seq
        self.applied += 1
        return True

    def apply_share(self, s: Share) -> None:
        """Fuse a teammate's share: its readings, its found targets, its state."""
        if not 1 <= s.agent_id <= self.mission.agents.count or s.agent_id == self.agent_id:
            self.dropped['unknown or own agent id in share'] += 1
            return
        if not (np.isfinite(s.x) and np.isfinite(s.y)):
            self.dropped['non-finite teammate pose'] += 1
            return
        for r in sorted(s.readings, key=lambda r: (r.step, r.agent_id, r.seq)):
            self.apply_reading(r)
        for f in s.found:
            if 1 <= f.target_id <= self.n_real and f.target_id not in self.found:
                self.found[f.target_id] = f
                self.searching[f.target_id - 1] = False
        prev = self.teammates.get(s.agent_id)
        if prev is None or s.step >= prev.step:
            self.teammates[s.agent_id] = s

    # ---- one step ------------------------------------------------------------------------
    def decide(self, step: int, x: float, y: float, heading_index: int,
               own: list[Reading], inbox: list[Share]) -> Decision:
        """Fuse this step's input and choose the next action.

        ``inbox`` is applied in (step, agent_id) order and before the own
        readings, so every process that sees the same input holds the same map.
        """
        t0 = time.perf_counter()
        for s in sorted(inbox, key=lambda s: (s.step, s.agent_id)):
            self.apply_share(s)
        for r in own:
            self.apply_reading(r)
        newly = []
        real = self.searching.copy()
        if self.mission.targets.virtual:
            real[-1] = False            # the virtual target is never declared
        for m, cell, p in found_targets(self.maps, self.mission.belief.threshold, real):
            f = Found(target_id=m + 1, cell=cell, probability=p, step=step, agent_id=self.agent_id)
            self.found[f.target_id] = f
            self.searching[m] = False
            newly.append(f)
        value = self.value_map()
        turn, gain, end = greedy_plan(self.motion, value, x, y, heading_index)
        share = Share(agent_id=self.agent_id, step=step, x=x, y=y, heading_index=heading_index,
                      readings=tuple(own), found=tuple(sorted(self.found.values(), key=lambda f: f.target_id)),
                      intent=(end,))
        return Decision(step=step, turn=turn, plan=(turn,), plan_positions=(end,), expected_gain=gain,
                        newly_found=tuple(newly), share=share, decision_time_s=time.perf_counter() - t0)

    def value_map(self) -> np.ndarray:
        """Search value per cell ``(H, W)``: the summed maps of the targets still searched."""
        return self.maps.probabilities()[self.searching].sum(axis=0)
