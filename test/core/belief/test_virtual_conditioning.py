"""The virtual target's map as the planner sees it: conditioned on the virtual target not being
at a declared real target's cell (core/belief/scenario.py, ``condition_virtual``)."""

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal
from test_scenarios_in_missions import REPO

from coopsearch_agent.core.belief.scenario import Belief, condition_virtual
from coopsearch_agent.core.mission.schema import parse_mission
from coopsearch_agent.core.mission.world import resolve
from coopsearch_agent.core.types import Found, Reading
from coopsearch_tools.runner import run_mission


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.2, 1.0), st.integers(1, 6))
def test_conditioning_is_bayes_rule_on_the_absent_state_too(seed, mass, n_declared):
    """With the "absent" state (mass ``1 - sum p``) the map is a distribution over the cells
    and absence; conditioning on "not in D" by brute force (drop D, renormalise the rest,
    absence included) gives the map, and the absent state keeps its share."""
    rng = np.random.default_rng(seed)
    p = rng.random((4, 5)) ** 3
    p *= mass / p.sum()
    declared = np.zeros((4, 5), dtype=bool)
    declared.flat[rng.choice(20, n_declared, replace=False)] = True
    outcomes = np.append(p.ravel(), 1.0 - p.sum())  # cells, then absent
    keep = np.append(~declared.ravel(), True)
    want = np.where(keep, outcomes, 0.0) / outcomes[keep].sum()
    got = condition_virtual(p, declared, 1.0 - p.sum())
    assert_allclose(got.ravel(), want[:-1], rtol=1e-12, atol=1e-15)
    assert_allclose(1.0 - got.sum(), want[-1], rtol=1e-9, atol=1e-12)
    assert np.all(got[declared] == 0.0)


def test_conditioning_edges():
    p = np.array([[0.5, 0.5]])
    none_declared = np.array([[False, False]])
    assert_array_equal(condition_virtual(p, none_declared, 0.0), p)
    assert_array_equal(condition_virtual(p, np.array([[True, True]]), 0.0), [[0.0, 0.0]])
    assert_allclose(condition_virtual(p, np.array([[True, False]]), 0.0), [[0.0, 1.0]])
    # all on D but the target may not exist: nothing to look for, still zeros
    assert_array_equal(condition_virtual(p * 0.5, np.array([[True, True]]), 0.5), [[0.0, 0.0]])


def test_conditioning_after_a_conclusive_look_keeps_the_rest_of_the_map():
    """p(D) rounds to 1 after a conclusive look; the map off D is tiny but exact, and the
    conditional is that map renormalised (1 - p(D) would be 0 or noise)."""
    p = np.array([[1.0 - 3e-17, 1e-17, 2e-17]])
    assert 1.0 - p[0, 0] == 0.0 or abs((1.0 - p[0, 0]) - 3e-17) > 1e-17  # the lost digits
    got = condition_virtual(p, np.array([[True, False, False]]), 0.0)
    assert_allclose(got, [[0.0, 1.0 / 3.0, 2.0 / 3.0]], rtol=1e-12)


def _mission():
    raw = yaml.safe_load((REPO / 'missions' / 'ch3_probabilistic.yaml').read_text())
    raw['planner']['cooperation'] = 'none'
    return resolve(parse_mission(raw))


def test_a_declaration_conditions_the_virtual_layer_own_and_shared():
    """Agent 1 declares target 1 at its cell; a teammate's declaration of target 2 arrives in a
    share: both cells leave the virtual layer, which is otherwise the raw virtual map scaled
    by ``1 / (1 - p(D))``; the real maps still searched are untouched."""
    mission = _mission()
    belief = Belief(mission)
    c0, r0, nc, nr = mission.targets.regions[0]
    w, h = mission.grid.width, mission.grid.height
    # a 2 x 2 footprint on a corner of region 1 with its other three cells outside the region
    # so the hits point at the corner cell for target 1
    dr, rc = (-1, r0) if r0 >= 1 else (1, r0 + nr - 1)
    dc, cc = (-1, c0) if c0 >= 1 else (1, c0 + nc - 1)
    cells = np.sort([rc * w + cc, rc * w + cc + dc, (rc + dr) * w + cc, (rc + dr) * w + cc + dc])
    assert 0 <= rc + dr < h and 0 <= cc + dc < w
    outcomes = np.ones(1 if belief.whole_footprint else 4, dtype=np.int64)
    for seq in range(1, 9):  # positive looks until target 1 passes the threshold
        belief.apply(
            Reading(
                1, seq - 1, seq, c0 + 3.0, r0 + 3.0, 0, cells, outcomes, belief.whole_footprint
            )
        )
        found = belief.detect(seq - 1, 1)
        if found:
            break
    assert [f.target_id for f in found] == [1]
    q1 = found[0].cell
    other = Found(2, 7, 0.95, 3, 2)
    belief.mark_found(other)
    raw = belief.probabilities()
    layers = belief.value_layers()
    assert layers.shape[0] == mission.targets.count - 2 + 1  # targets 3, 4 and the virtual one
    assert_array_equal(layers[:-1], raw[2:4])
    virtual = layers[-1].ravel()
    assert virtual[q1] == 0.0 and virtual[7] == 0.0
    assert raw[-1].ravel()[q1] > 0.1  # the looks at target 1 did feed the virtual map
    scale = 1.0 / (1.0 - raw[-1].ravel()[[q1, 7]].sum())
    rest = np.setdiff1d(np.arange(virtual.size), [q1, 7])
    assert_allclose(virtual[rest], raw[-1].ravel()[rest] * scale, rtol=1e-12)


@pytest.mark.parametrize('seed', [3, 13])
def test_the_planner_no_longer_sees_virtual_mass_on_found_cells(seed):
    """Over a Table 3-1 mission: once a real target is declared, most of the raw virtual map's
    mass sits on the found cells (the latch), and none of the planner's virtual layer does."""
    raw = yaml.safe_load((REPO / 'missions' / 'ch3_probabilistic.yaml').read_text())
    raw.update(seed=seed, steps=120)
    raw['planner']['cooperation'] = 'none'
    shares = []

    def observe(sim, agents):
        maps = agents[1].maps
        if maps.declared.any():
            d = maps.declared
            v_raw = maps.probabilities()[-1].ravel()
            v_plan = maps.value_layers()[-1].ravel()
            shares.append((v_raw[d].sum() / v_raw.sum(), v_plan[d].sum()))

    run_mission(parse_mission(raw), observer=observe)
    assert len(shares) > 10
    assert np.mean([s[0] for s in shares]) > 0.2
    assert max(s[1] for s in shares) == 0.0
