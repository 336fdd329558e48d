"""The chapter 6 recall (core/vorsearch_recall.py): teams flown home from random mid-mission
states of their own law (the agents' cores, as the runner drives them), within the bound, never
above the chapter's |u| bound, never a pair at 2 r_o or closer, the same on every run; the
world's survey (no scan) and halt."""

import numpy as np
import pytest
import yaml
from system_helpers import ROOT

from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.vorsearch.agent import VorSearchAgentCore
from coopsearch_sim.core.vorsearch_recall import WHEELED_REFUSAL, VorSearchRecall, home_law
from coopsearch_sim.core.vorsearch_world import STREAM_CONFLICT, pair_distances
from coopsearch_sim.vorsearch_mission import vorsearch_setup

DEMO = yaml.safe_load((ROOT / 'missions' / 'ch6_demo.yaml').read_text())


def mission(seed, **vorsearch):
    raw = {**DEMO, 'seed': seed, 'vorsearch': {**DEMO['vorsearch'], **vorsearch}}
    return parse_mission(raw)


def flown_world(m, steps):
    """The mission's world after ``steps`` steps of its agents' own law (spec 3.3)."""
    s = vorsearch_setup(m)
    w = s.world()
    cores = [
        VorSearchAgentCore(
            i, s.params, s.phi0, np.random.default_rng([s.seed, STREAM_CONFLICT, i])
        )
        for i in s.ids
    ]
    n = len(s.ids)
    for _ in range(steps):
        w.sense()
        p, v = w.positions, w.velocities
        outs = [
            a.step(p[k], v[k], {s.ids[j]: p[j] for j in range(n) if j != k})
            for k, a in enumerate(cores)
        ]
        w.advance(np.stack([o.command for o in outs]))
    return s, w


@pytest.mark.parametrize(
    'seed,steps,extra',
    [
        pytest.param(0, 60, {}, id='demo-seed0'),
        pytest.param(1, 150, {}, id='demo-seed1'),
        pytest.param(2, 90, {'starts': 'corner'}, id='corner-starts-1.1m'),
        pytest.param(3, 120, {'scenario': 'gaussians', 'n_centres': 1}, id='gaussian'),
        pytest.param(4, 40, {'width_m': 4.0, 'height_m': 4.0, 'total': 1600.0}, id='4m'),
        pytest.param(5, 200, {}, id='demo-seed5'),
    ],
)
def test_a_team_flies_home_within_the_bound_apart_and_under_u_max(seed, steps, extra):
    s, w = flown_world(mission(seed, **extra), steps)
    prm = s.params
    law = home_law(prm)
    phi = w.phi.copy()
    r = VorSearchRecall(w, s.positions)
    first, last = w.step, r.last_step
    closest = np.inf
    while not r.over:
        v = w.velocities.copy()
        clamps = r.step()
        du = np.hypot(*(w.velocities - v).T) / prm.dt_s
        assert (du <= law.u_max * (1 + 1e-9)).all()
        assert clamps == 0  # the governor keeps them off the walls too
        closest = min(closest, pair_distances(w.positions).min())
    assert first < w.step <= last and r.away() == ()
    d = np.hypot(*(w.positions - s.positions).T)
    assert (d <= prm.grid.h_m).all() and (w.velocities == 0).all()  # within a cell, at rest
    assert closest > 2 * prm.r_o_m  # no pair ever collided
    assert (w.phi == phi).all()  # nothing was sensed on the way home


def test_the_bound_is_chapter_6s():
    s, _ = flown_world(mission(0), 0)
    law = home_law(s.params)
    assert (law.u_max, law.tol_m, law.tol_mps) == (0.5, 0.1, 0.01)  # L2361, cell_m, v_tol
    assert law.cruise_mps == pytest.approx(0.25)


def test_without_the_governor_two_agents_crossing_would_collide():
    """Two agents swapping places head on: the governor keeps them apart (the law alone
    would run them through each other)."""
    s, w = flown_world(mission(0, width_m=6.0, height_m=3.0, total=1800.0), 0)
    w.positions = np.array([[1.0, 1.5], [5.0, 1.5], [3.0, 0.2]])
    homes = np.array([[5.0, 1.5001], [1.0, 1.5], [3.0, 0.2]])
    r = VorSearchRecall(w, homes)
    closest = np.inf
    while not r.over:
        r.step()
        closest = min(closest, np.hypot(*(w.positions[0] - w.positions[1])))
    assert closest > 2 * s.params.r_o_m
    assert r.away() == ()  # they slid round each other


def test_a_recall_is_the_same_on_every_run():
    def flown():
        s, w = flown_world(mission(6), 80)
        r = VorSearchRecall(w, s.positions)
        while not r.over:
            r.step()
        return w.step, w.positions.tobytes()

    assert flown() == flown()


def test_at_home_a_recall_is_over_at_once():
    s, w = flown_world(mission(0), 0)
    r = VorSearchRecall(w, s.positions)
    assert r.over and r.away() == ()
    with pytest.raises(RuntimeError, match='the recall is over'):
        r.step()


def test_survey_measures_without_a_scan_and_halt_stops_the_chosen_agents():
    s, w = flown_world(mission(0), 30)
    phi = w.phi.copy()
    scan = w.survey()
    assert (w.phi == phi).all() and scan.step == w.step
    assert scan.min_distance == pair_distances(w.positions).min()
    w.halt(np.array([True, False, False]))
    assert (w.velocities[0] == 0).all() and (w.velocities[1:] != 0).any()
    with pytest.raises(ValueError, match=r'which must be a \(3,\) bool array'):
        w.halt([1, 0, 0])


def test_wheeled_robots_and_bad_homes_are_refused():
    m = mission(0, kinds=['unicycle', 'double_integrator', 'double_integrator'])
    s = vorsearch_setup(m)
    with pytest.raises(ValueError, match='wheeled robots'):
        VorSearchRecall(s.world(), s.positions)
    assert 'wheeled robots' in WHEELED_REFUSAL
    s, w = flown_world(mission(0), 0)
    with pytest.raises(ValueError, match=r'homes must be finite with shape \(3, 2\)'):
        VorSearchRecall(w, s.positions[:2])
