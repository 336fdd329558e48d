"""``coopsearch run``: a whole mission in one process, with the same cores as the nodes.

No DDS: the runner calls :class:`AgentCore` and :class:`MissionSim` in the
order the lockstep nodes do, so for the same seed a distributed lockstep run
and an in-process run give the same trajectories and metrics.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time

from coopsearch_agent.core.mission.schema import Mission
from coopsearch_agent.core.search.agent import AgentCore, decision_share
from coopsearch_sim.core.world import MissionSim, StepRecord


@dataclasses.dataclass
class RunResult:
    mission: Mission
    records: list
    truth: list
    trajectories: dict
    agents: dict
    found: list
    wall_time_s: float
    decision_times_s: list


def start_mission(mission: Mission) -> tuple[MissionSim, dict]:
    """The world and the team at step 0: the simulator of ``mission`` and one
    :class:`AgentCore` per agent, ``{agent_id: core}``, built from the simulator's resolved
    mission as the nodes build theirs."""
    sim = MissionSim(mission)
    return sim, {i: AgentCore(sim.mission, i) for i in sim.ids}


def decide_all(sim: MissionSim, agents: dict) -> dict:
    """Every live agent's decision at the simulator's current step, ``{agent_id: Decision}``
    in id order: each fuses its inbox and its own reading, then plans, as its node does.

    With ``planner.decision_order: sequential`` each agent's inbox also holds the decisions
    of this step (:func:`~coopsearch_agent.core.search.agent.decision_share`) that its
    predecessors' relays (:meth:`MissionSim.relay_decision`) delivered, as the simulator node
    sends them.
    """
    decisions, now = {}, {}
    for i in sim.live_ids():
        inbox = sim.inbox.get(i, []) + now.pop(i, [])
        decisions[i] = d = agents[i].decide(
            sim.step, sim.x[i], sim.y[i], sim.h[i], [sim.readings[i]], inbox
        )
        if sim.sequential:
            told = decision_share(d.share)
            for j in sim.relay_decision(i, told):
                now.setdefault(j, []).append(told)
    return decisions


def advance_all(sim: MissionSim, decisions: dict) -> StepRecord:
    """Apply ``decisions`` (``{agent_id: Decision}``, in id order): their turns, their shares
    and what they declared found; advance the simulator one step and return its record."""
    turns, shares, found = {}, {}, []
    for i, d in decisions.items():
        turns[i], shares[i] = d.turn, d.share
        found.extend(d.newly_found)
    sim.advance(turns, shares, found)
    return sim.record()


def run_mission(mission: Mission, progress=None, observer=None) -> RunResult:
    """Run one mission to its end.

    ``progress(record)`` is called after every step, ``observer(sim, agents)`` too (for
    experiments that measure more than the step records).  One step is :func:`decide_all`
    then :func:`advance_all` (the PettingZoo environment, :mod:`coopsearch_tools.env`, takes
    the same two).
    """
    t0 = time.perf_counter()
    sim, agents = start_mission(mission)
    records = [sim.record()]
    decision_times = []
    if progress:
        progress(records[-1])
    if observer:
        observer(sim, agents)
    while not sim.done:
        decisions = decide_all(sim, agents)
        decision_times.extend(d.decision_time_s for d in decisions.values())
        records.append(advance_all(sim, decisions))
        if progress:
            progress(records[-1])
        if observer:
            observer(sim, agents)
    return mission_result(sim, agents, records, time.perf_counter() - t0, decision_times)


def mission_result(
    sim: MissionSim, agents: dict, records: list, wall_time_s: float, decision_times_s: list
) -> RunResult:
    """What :func:`write_run` writes of a mission that ran to its end in ``sim``."""
    return RunResult(
        mission=sim.mission,
        records=records,
        truth=[int(q) for q in sim.truth],
        trajectories={i: list(p) for i, p in sim.trajectories.items()},
        agents=agents,
        found=sim.score.as_list(),
        wall_time_s=wall_time_s,
        decision_times_s=decision_times_s,
    )


def write_run(result: RunResult, out: pathlib.Path, config_text: str) -> None:
    """Write config.yaml, steps.csv, metrics.json and summary.png for an in-process run."""
    import numpy as np

    from coopsearch_tools.outputs import mission_summary, summary_png, write_outputs

    m = result.mission
    out.mkdir(parents=True, exist_ok=True)
    (out / 'config.yaml').write_text(config_text)
    summary = mission_summary(result.records, result.truth, m.grid.width)
    dt = np.asarray(result.decision_times_s) if result.decision_times_s else np.zeros(1)
    extra = {
        'mode': 'run',
        'mission': m.name,
        'seed': m.seed,
        'found': result.found,
        'wall_time_s': result.wall_time_s,
        'decision_time_mean_s': float(dt.mean()),
        'decision_time_max_s': float(dt.max()),
    }
    write_outputs(out, result.records, m.agents.count, summary, extra)
    a1 = result.agents[1]
    names = list(a1.maps.names)
    layers = a1.maps.probabilities()
    if a1.uncertainty is not None:
        names.append('uncertainty')
        layers = np.concatenate([layers, a1.uncertainty.reshape((1,) + a1.maps.shape)])
    res = m.grid.resolution_m
    traj = {i: [(x * res, y * res) for x, y in pts] for i, pts in result.trajectories.items()}
    summary_png(
        out / 'summary.png',
        m,
        layers,
        names,
        result.truth,
        traj,
        result.found,
        f'{m.name} (run, seed {m.seed}): {summary["found_true"]}/{summary["n_targets"]} found '
        f'in {summary["steps"]} steps',
    )
