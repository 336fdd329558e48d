"""The simulator core: sensor statistics, the channel's delay/drop/range, determinism."""

import numpy as np
import pytest

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.types import Found
from coopsearch_sim.core.world import MissionSim, MissionState


def mission(**sections):
    base = {
        'seed': 3,
        'steps': 30,
        'grid': {'width': 20, 'height': 20},
        'targets': {'count': 2, 'region_size': 5},
        'agents': {'count': 2},
    }
    for k, v in sections.items():
        base[k] = {**base.get(k, {}), **v} if isinstance(v, dict) else v
    return parse_mission(base)


def test_sensor_rates_match_gamma_and_epsilon():
    m = mission(sensor={'gamma': 0.8, 'epsilon': 0.2, 'footprint': 3})
    sim = MissionSim(m)
    is_t = np.zeros(400, bool)
    is_t[sim.truth] = True
    hits = {True: [], False: []}
    for _ in range(4000):
        r = sim._sense(1, np.arange(400))
        for flag in (True, False):
            hits[flag].append(r.outcomes[is_t == flag].mean())
    # 8000 target looks and ~1.6M empty looks: 4-sigma bounds
    assert abs(np.mean(hits[True]) - 0.8) < 4 * np.sqrt(0.16 / 8000)
    assert abs(np.mean(hits[False]) - 0.2) < 4 * np.sqrt(0.16 / (4000 * 398))


def test_same_seed_same_world_different_seed_different():
    a, b = MissionSim(mission()), MissionSim(mission())
    c = MissionSim(mission(seed=4))
    assert np.array_equal(a.truth, b.truth)
    for _ in range(10):
        a.advance({1: 1, 2: -1}, {}, [])
        b.advance({1: 1, 2: -1}, {}, [])
    assert a.record() == b.record()
    assert not (np.array_equal(a.truth, c.truth) and a.readings[1] == c.readings[1])


def test_found_declarations_are_scored_and_end_the_mission():
    sim = MissionSim(mission())
    t1, t2 = (int(q) for q in sim.truth)
    sim.advance(
        {}, {}, [Found(1, t1, 0.95, 0, 1), Found(1, t1 + 1, 0.95, 0, 2)]
    )  # first one counts
    assert sim.record().found_true == 1 and sim.state == MissionState.RUNNING
    sim.advance({}, {}, [Found(2, (t2 + 1) % 400, 0.91, 1, 2)])
    rec = sim.record()
    assert (rec.found_true, rec.found_false, rec.state) == (1, 1, MissionState.FINISHED)
    with pytest.raises(RuntimeError, match='over'):
        sim.advance({}, {}, [])


def test_step_limit_times_out_and_agents_stay_in_grid():
    sim = MissionSim(mission(steps=12))
    while not sim.done:
        sim.advance({1: 0, 2: 1}, {}, [])
    assert sim.state == MissionState.TIMED_OUT and sim.step == 12
    for i in sim.ids:
        assert sim.motion.inside(sim.x[i], sim.y[i])


def test_failed_agent_leaves_the_records():
    sim = MissionSim(mission())
    sim.fail_agent(2)
    sim.advance({1: 0}, {}, [])
    assert sim.record().agent_ids == (1,) and sim.record().live_agents == 1


def test_a_failed_agent_rejoins_at_the_next_step_where_it_failed():
    m = parse_mission({'agents': {'count': 2, 'speed': 1.0}, 'grid': {'width': 24, 'height': 24}})
    sim = MissionSim(m)
    sim.advance({}, {}, [])
    sim.fail_agent(2)
    where = (sim.x[2], sim.y[2], sim.h[2])
    with pytest.raises(ValueError, match='agent 1 has not failed'):
        sim.rejoin_agent(1)
    sim.advance({}, {}, [])
    assert sim.live_ids() == (1,) and 2 not in sim.readings
    assert sim.rejoin_agent(2) == 3
    assert sim.live_ids() == (1,)  # not before its step
    sim.advance({}, {}, [])
    assert sim.live_ids() == (1, 2) and (sim.x[2], sim.y[2], sim.h[2]) == where
    r = sim.readings[2]
    assert r.step == 3 and r.seq == 3  # its third reading: steps 0 and 1, then this one
    with pytest.raises(ValueError, match='agent_id must be one of'):
        sim.rejoin_agent(5)
