"""A chapter 2-3 search mission as a PettingZoo ``ParallelEnv``, over the cores `coopsearch run`
drives.

One PettingZoo agent per robot (``agent_1`` .. ``agent_N``).  Each step is the runner's step
(:func:`coopsearch_tools.runner.decide_all`, then :func:`~coopsearch_tools.runner.advance_all`)
with the turns the policy chose: every agent's :class:`AgentCore` still fuses its readings and
its teammates' shares, detects and declares targets, and plans; only the turn it executes comes
from the policy.  A policy that returns the planner's own choice (``infos[agent]
['planner_action']``) runs the mission exactly as `coopsearch run` does, ``steps.csv`` byte for
byte (:mod:`coopsearch_tools.env_example`).

Observation of an agent (a ``gymnasium.spaces.Dict``), after it fused the step's input:

``position``  ``(2,)`` float64, its ``(x, y)`` [cells] in the grid frame (x along the columns).
``heading``   its heading index in ``[0, n_headings)``, ``Discrete(n_headings)``.
``belief``    ``(L, H, W)`` float64 in [0, 1], its own probability maps, one layer per map of
              the scenario (``belief.layer_names``: ``target_1`` .. [, ``virtual``], or one per
              target type when the number of targets is unknown).
``uncertainty`` ``(H, W)`` float64 in [0, 1], its uncertainty map zeta (3.3.1); only when the
              mission's objective is ``uncertainty``.
``teammates`` ``(N, 5)`` float64, row ``j - 1`` the last share it holds from agent ``j``:
              ``(heard, x [cells], y [cells], heading index, age [steps])`` with ``heard`` 1
              and ``age`` = the current step minus the share's step, or a row of zeros while
              nothing was heard (always its own row).
``step``      the mission step, ``Discrete(steps + 1)``.

Action: ``Discrete(3)``, the turn ``action - 1``: -1 turns by ``phi_deg`` clockwise, 0 flies
straight, +1 turns counter-clockwise (the heading's angle is ``index * 360 / n_headings``
degrees from the x axis, in the grid frame), then the agent moves ``speed``.  When an agent does
not follow its planner, the share it sends this step carries the turn it executes and the
position that turn reaches (the simulator clips a move that would leave the grid) instead of the
planner's plan, so its teammates predict it correctly.

Reward of an agent at a step: ``found + value_weight * value``.

* ``found``: the targets the simulator's scoreboard counted as truly found from this agent's
  declarations of the step (1 each; the first declarer of a target gets it, a false declaration
  gets 0: ERRATA 5).  The declarations are its core's, on its belief threshold.
* ``value``: the search value the agent's move swept, the sum over the cells its step read
  (the footprint swept from its pose to the next, :meth:`MotionModel.swept_cells`) of its
  planner's value layers as it held them when it chose the turn (``AgentCore.value_layers``:
  the maps of the targets still searched, the virtual target's map counting unexplored terrain,
  or the uncertainty map).  It is the planner's one-step objective before the sensor's
  after-look factor; two agents sweeping one cell are both paid.

``infos[agent]``: ``planner_action`` (its planner's choice for this step, as an action), ``step``,
and after a step the reward's parts ``reward_found`` and ``reward_value``.

An episode terminates when the mission finishes (every target declared with a known number
of targets, every target truly found with an unknown number: the simulator's rule) and is
truncated at the mission's step cap; every agent ends with the mission.  The last observation
includes the last step's readings; what an agent would declare from them is not scored.

Seeding: ``reset(seed=s)`` runs the mission with seed ``s`` (its regions, start poses, truth,
sensor noise and channel all come from that seed's generators, as in `coopsearch run`); every
later ``reset()`` without a seed runs the next seed, ``s + 1``, as an experiment's runs do.  The
first ``reset()`` without any seed runs the mission's own.  Pass the mission as loaded (not
resolved) so that each seed draws its own regions and starts.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from coopsearch_agent.core.belief.scenario import layer_names
from coopsearch_agent.core.mission.schema import Mission, replace
from coopsearch_sim.core.world import MissionState
from coopsearch_tools import runner

#: Largest mission seed (``seed`` is a 32-bit unsigned integer in the schema).
MAX_SEED = 2**32 - 1

#: Columns of the ``teammates`` observation.
TEAMMATE_COLUMNS = ('heard', 'x', 'y', 'heading_index', 'age')


def agent_name(agent_id: int) -> str:
    """The PettingZoo name of agent ``agent_id`` (1-based): ``agent_<id>``."""
    return f'agent_{agent_id}'


class SearchEnv(ParallelEnv):
    """A chapter 2-3 search mission, one PettingZoo agent per robot (see the module's text).

    Parameters
    ----------
    mission : Mission
        A search mission (no ``coverage`` service team, ``hex`` or ``vorsearch`` section).
    value_weight : float
        Weight of the swept search value in the reward, ``>= 0`` (0: found targets only).
    """

    metadata = {'name': 'coopsearch_search_v0', 'render_modes': []}

    def __init__(self, mission: Mission, *, value_weight: float = 1.0):
        if not isinstance(mission, Mission):
            raise ValueError(f'mission: must be a Mission, got {type(mission).__name__}')
        if mission.hex.enabled or mission.vorsearch.enabled or mission.coverage.service_count:
            raise ValueError(
                'mission: must be a chapter 2-3 search mission (no coverage service team, hex '
                'or vorsearch section)'
            )
        value_weight = float(value_weight)
        if not (math.isfinite(value_weight) and value_weight >= 0):
            raise ValueError(f'value_weight: must be finite and >= 0, got {value_weight!r}')
        self.mission = mission
        self.value_weight = value_weight
        n = mission.agents.count
        self.possible_agents = [agent_name(i) for i in range(1, n + 1)]
        self.agents: list[str] = []
        self._ids = {agent_name(i): i for i in range(1, n + 1)}
        observation, action = self._spaces(mission)
        self.observation_spaces = {a: observation for a in self.possible_agents}
        self.action_spaces = {a: action for a in self.possible_agents}
        self._seed: int | None = None  # the running episode's mission seed
        #: The running episode's simulator and cores (``{agent_id: AgentCore}``).
        self.sim = None
        self.cores: dict = {}
        #: Each live agent's decision for the current step (``{agent_id: Decision}``).
        self.decisions: dict = {}
        #: The episode's step records (``steps.csv``'s rows), from step 0.
        self.records: list = []
        #: Planning time of every decision the episode executed [s].
        self.decision_times_s: list = []

    @classmethod
    def from_file(cls, path, **kwargs) -> SearchEnv:
        """The environment of the mission file ``path`` (validated; MissionError names a bad
        key)."""
        from coopsearch_agent.mission_io import load_mission

        return cls(load_mission(path), **kwargs)

    @staticmethod
    def _spaces(m: Mission) -> tuple[spaces.Dict, spaces.Discrete]:
        w, h, n = m.grid.width, m.grid.height, m.agents.count
        n_h = m.agents.n_headings
        f64 = np.float64
        obs = {
            'position': spaces.Box(0.0, np.array([w, h], dtype=f64), shape=(2,), dtype=f64),
            'heading': spaces.Discrete(n_h),
            'belief': spaces.Box(0.0, 1.0, shape=(len(layer_names(m)), h, w), dtype=f64),
        }
        if m.belief.objective == 'uncertainty':
            obs['uncertainty'] = spaces.Box(0.0, 1.0, shape=(h, w), dtype=f64)
        high = np.broadcast_to(np.array([1, w, h, n_h - 1, m.steps], dtype=f64), (n, 5))
        obs['teammates'] = spaces.Box(0.0, high, shape=(n, 5), dtype=f64)
        obs['step'] = spaces.Discrete(m.steps + 1)
        return spaces.Dict(obs), spaces.Discrete(3)

    def observation_space(self, agent: str) -> spaces.Dict:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[agent]

    # ---- an episode --------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode: the mission with seed ``seed`` (else the next seed, see the
        module's text).  ``options`` is accepted for the API and unused.  Returns
        ``(observations, infos)``."""
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
                raise ValueError(f'seed: must be an integer in [0, {MAX_SEED}], got {seed!r}')
            if not 0 <= seed <= MAX_SEED:
                raise ValueError(f'seed: must be an integer in [0, {MAX_SEED}], got {seed}')
            self._seed = int(seed)
        elif self._seed is None:
            self._seed = self.mission.seed
        else:
            self._seed = (self._seed + 1) % (MAX_SEED + 1)
        self.sim, self.cores = runner.start_mission(replace(self.mission, seed=self._seed))
        self.records = [self.sim.record()]
        self.decision_times_s = []
        self.agents = list(self.possible_agents)
        self.decisions = runner.decide_all(self.sim, self.cores)
        return (
            {a: self._observe(self._ids[a]) for a in self.agents},
            {a: self._info(self._ids[a]) for a in self.agents},
        )

    def step(self, actions: dict):
        """Every live agent's action ``{agent: 0 | 1 | 2}`` (turn -1, 0, +1): one mission step.

        Returns ``(observations, rewards, terminations, truncations, infos)`` for the agents
        that were live; after the last step :attr:`agents` is empty.

        Raises
        ------
        RuntimeError
            Before :meth:`reset`, or after the episode ended.
        ValueError
            If an action is missing, names an agent that is not live, or is not 0, 1 or 2
            (nothing changes then).
        """
        if not self.agents:
            raise RuntimeError('no episode is running: call reset()')
        turns = self._check_actions(actions)
        sim = self.sim
        # the value each agent's move will sweep, from the layers it chose its turn on
        values = {i: self.cores[i].value_layers().sum(axis=0).ravel() for i in turns}
        decisions = {i: self._follow(i, d, turns[i]) for i, d in self.decisions.items()}
        declared = set(sim.score.declared)
        self.decision_times_s.extend(d.decision_time_s for d in decisions.values())
        self.records.append(runner.advance_all(sim, decisions))
        found = dict.fromkeys(turns, 0)
        for t in sim.score.declared.keys() - declared:
            f, truly = sim.score.declared[t]
            found[f.agent_id] += int(truly)
        live = self.agents
        terminated = sim.state is MissionState.FINISHED
        truncated = sim.done and not terminated
        self.decisions = runner.decide_all(sim, self.cores)
        rewards, infos = {}, {}
        for a in live:
            i = self._ids[a]
            value = float(values[i][sim.readings[i].cells].sum())
            rewards[a] = found[i] + self.value_weight * value
            infos[a] = {**self._info(i), 'reward_found': found[i], 'reward_value': value}
        observations = {a: self._observe(self._ids[a]) for a in live}
        self.agents = [] if sim.done else list(live)
        return (
            observations,
            rewards,
            dict.fromkeys(live, terminated),
            dict.fromkeys(live, truncated),
            infos,
        )

    def render(self) -> None:
        """No render mode (``metadata['render_modes']`` is empty): `coopsearch render` animates
        a recorded mission."""
        return None

    def close(self) -> None:
        pass

    # ---- helpers -----------------------------------------------------------------------------
    def _check_actions(self, actions) -> dict:
        """``{agent_id: turn}`` of a whole, valid action dict, else ValueError."""
        if not isinstance(actions, dict):
            raise ValueError(f'actions: must be a dict {{agent: action}}, got {actions!r}')
        extra = sorted(set(actions) - set(self.agents), key=str)
        if extra:
            raise ValueError(f'actions: {extra} are not live agents; live: {self.agents}')
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise ValueError(f'actions: no action for {missing}')
        turns = {}
        for a in self.agents:
            action = np.asarray(actions[a])  # an int, a numpy integer or a 0-d integer array
            if action.ndim != 0 or action.dtype.kind not in 'iu' or not 0 <= action <= 2:
                raise ValueError(
                    f'actions[{a!r}]: must be 0, 1 or 2 (turn -1, 0, +1), got {actions[a]!r}'
                )
            turns[self._ids[a]] = int(action) - 1
        return turns

    def _follow(self, i: int, d, turn: int):
        """Decision ``d`` of agent ``i`` with the policy's ``turn``: unchanged when the planner
        chose that turn, else announcing the turn executed and where it leads."""
        if turn == d.turn:
            return d
        sim = self.sim
        x1, y1, _ = sim.motion.step(sim.x[i], sim.y[i], sim.h[i], turn)
        reach = (sim.motion.clip(float(x1), float(y1)),)  # where the simulator will put it
        share = dataclasses.replace(d.share, plan=(turn,), intent=reach)
        # expected_gain: the planner's value of a plan that is not run
        return dataclasses.replace(
            d, turn=turn, plan=(turn,), plan_positions=reach, expected_gain=math.nan, share=share
        )

    def _observe(self, i: int) -> dict:
        sim, core = self.sim, self.cores[i]
        m = sim.mission
        h, w = m.grid.height, m.grid.width
        mates = np.zeros((m.agents.count, len(TEAMMATE_COLUMNS)))
        for j, s in core.teammates.items():
            mates[j - 1] = (1.0, s.x, s.y, s.heading_index, sim.step - s.step)
        obs = {
            'position': np.array([sim.x[i], sim.y[i]], dtype=np.float64),
            'heading': int(sim.h[i]),
            # clip: probabilities may overshoot [0, 1] by a rounding error
            'belief': np.clip(core.maps.probabilities(), 0.0, 1.0).reshape(-1, h, w),
        }
        if core.uncertainty is not None:
            obs['uncertainty'] = np.clip(core.uncertainty, 0.0, 1.0).reshape(h, w)
        obs['teammates'] = mates
        obs['step'] = int(sim.step)
        return obs

    def _info(self, i: int) -> dict:
        return {'planner_action': self.decisions[i].turn + 1, 'step': int(self.sim.step)}
