"""The chapter 4 world: bases, clock, links, plants and the true coverage cost."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from coopsearch_agent.core.coverage import density
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_sim.core import plant
from coopsearch_sim.core.coverage_world import CoverageWorld, perimeter_bases


def mission(**coverage):
    return parse_mission(
        {
            'seed': 4,
            'grid': {'width': 20, 'height': 16, 'resolution_m': 5.0},
            'targets': {'count': 2, 'region_size': 5},
            'agents': {'count': 2, 'speed': 2.0, 'phi_deg': 15, 'n_headings': 24},
            'sensor': {'footprint': 2},
            'record': {'belief_every': 1},
            'coverage': {
                'service_count': 3,
                'search_start_s': 2.0,
                'decision_period_s': 1.0,
                'duration_s': 6.0,
                'sigma_m': 15.0,
                **coverage,
            },
        }
    )


def test_perimeter_bases_are_evenly_spaced_on_the_border():
    pts = perimeter_bases(7, 100.0, 60.0)
    on_border = (pts[:, 0] == 0) | (pts[:, 0] == 100) | (pts[:, 1] == 0) | (pts[:, 1] == 60)
    assert on_border.all()
    # arc length along the border, counter-clockwise from the south-west corner
    x, y = pts[:, 0], pts[:, 1]
    s = np.where(y == 0, x, np.where(x == 100, 100 + y, np.where(y == 60, 260 - x, 320 - y)))
    assert_allclose(np.diff(s), 320.0 / 7, rtol=1e-12)
    assert_allclose(s[0], 320.0 / 14, rtol=1e-12)


def test_ids_follow_the_search_agents_and_the_clock_has_search_ticks():
    w = CoverageWorld(mission())
    assert w.ids == (3, 4, 5) and w.search.ids == (1, 2)
    due = []
    while not w.done:
        due.append(w.search_due)
        if w.search_due:
            w.search.advance({}, {}, [])
        w.advance({}, {})
    ticks = np.flatnonzero(due)
    assert_array_equal(ticks, [20, 30, 40, 50])  # 2 s, then every 1 s, before 6 s
    assert w.tick == 60 and w.t_s == pytest.approx(6.0)


def test_double_integrators_and_unicycles_integrate_exactly():
    w = CoverageWorld(mission(kinds=['double_integrator', 'unicycle', 'unicycle']))
    p0, th0 = w.pos.copy(), w.theta.copy()
    u = np.array([0.3, -0.1])
    cmds = np.array([[0.5, 0.2], [0.4, -0.1]])  # two substeps of 0.05 s
    w.advance({3: u}, {4: cmds})  # 5 gets no command: it stays
    p, v = plant.double_integrator_step(p0[:1], np.zeros((1, 2)), u[None], 0.1)
    assert_array_equal(w.pos[0], p[0])
    assert_array_equal(w.vel[0], v[0])
    x, y, th = p0[1, 0], p0[1, 1], th0[1]
    for vv, ww in cmds:
        x, y, th = plant.unicycle_step(x, y, th, vv, ww, 0.05)
    assert_array_equal(w.pos[1], [x, y])
    assert w.theta[1] == th
    assert w.odometry(4)[3:] == (0.4, 0.0)  # last substep's speed, body frame
    assert_array_equal(w.pos[2], p0[2])


def test_links_follow_the_smaller_range():
    w = CoverageWorld(mission(bases=[[0, 0], [30, 40], [100, 0]], range_m=60.0))
    assert w.heard(3)[0] == (4,) and w.heard(4)[0] == (3,) and w.heard(5)[0] == ()
    assert_array_equal(w.heard(3)[1], [[30.0, 40.0]])
    hetero = CoverageWorld(mission(range_min_m=40.0, range_max_m=80.0))
    again = CoverageWorld(mission(range_min_m=40.0, range_max_m=80.0))
    assert np.all((hetero.ranges >= 40) & (hetero.ranges <= 80))
    assert_array_equal(hetero.ranges, again.ranges)  # drawn from the seed
    assert np.all(np.isinf(CoverageWorld(mission()).ranges))


def test_true_cost_is_the_exact_density_over_the_true_partition():
    w = CoverageWorld(mission())
    centres = density.grid_centres_m((16, 20), 5.0)
    rows, cols = np.divmod(np.asarray(w.search.truth), 20)
    targets = np.stack([(cols + 0.5) * 5.0, (rows + 0.5) * 5.0], axis=1)
    d2t = ((centres[:, None, :] - targets[None]) ** 2).sum(-1)
    phi = (np.exp(-d2t / (2 * 15.0**2)) / (15.0 * np.sqrt(2 * np.pi))).sum(axis=1)
    d2 = ((centres[:, None, :] - w.pos[None]) ** 2).sum(-1)
    want = 0.5 * (d2.min(axis=1) * phi).sum() * 25.0
    assert_allclose(w.cost_exact(), want, rtol=1e-10)
    assert w.record().cost_exact == w.cost_exact()
