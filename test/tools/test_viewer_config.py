"""The generated viewer configs (coopsearch_tools.viewer_config, `coopsearch viewer`) of every
shipped mission: the right topics for the chapter's team, each with the display class its type
needs and the durability its publisher offers (from the topic table the nodes publish with),
and the shipped config/ files equal the demo's."""

import json

import pytest
import yaml
from system_helpers import ROOT, run_cli
from testing_utils import next_domain
from viewer_checks import RVIZ_TYPES, foxglove_topics, rviz_topics

from coopsearch_agent import topics
from coopsearch_agent.mission_io import load_mission
from coopsearch_tools import viewer_config

MISSIONS = sorted((ROOT / 'missions').glob('*.yaml'))
CONFIG = ROOT / 'src' / 'coopsearch_tools' / 'config'
#: chapter -> the per-agent topics every agent of that team must have a display for, and
#: the global ones; the service team (chapter 4) separately
WANT = {
    '2-3': ((topics.BELIEF_GRID, topics.PLAN, topics.MARKERS), {topics.TARGETS}),
    '4': ((topics.BELIEF_GRID, topics.PLAN, topics.MARKERS), {topics.TARGETS}),
    '5': ((topics.HEX_REGIONS,), {topics.TARGETS, topics.HEX_OBSTACLES}),
    '6': ((topics.VORSEARCH_MARKERS,), set()),
}


@pytest.mark.parametrize('path', MISSIONS, ids=[p.stem for p in MISSIONS])
def test_every_missions_views_show_its_whole_team_from_its_own_topics(path):
    mission = load_mission(path)
    table = topics.topics_of(mission)
    config = yaml.safe_load(viewer_config.rviz_text(mission))
    assert config['Visualization Manager']['Global Options']['Fixed Frame'] == 'map'
    entries = rviz_topics(config)
    for cls, topic, durability in entries:
        typ, profile = table[topic]
        assert RVIZ_TYPES[cls] == typ, topic
        assert durability == ('Transient Local' if profile == 'latched' else 'Volatile'), topic
    named = {topic for _, topic, _ in entries}
    per_agent, global_ = WANT[viewer_config.chapter(mission)]
    n = mission.agents.count
    want = {f'/agent_{i}/{rel}' for i in range(1, n + 1) for rel in per_agent} | global_
    service = range(n + 1, n + 1 + mission.coverage.service_count)
    if viewer_config.chapter(mission) == '4':
        want |= {f'/agent_{j}/{topics.COVERAGE_MARKERS}' for j in service}
    assert named == want
    # one map shown (they lie on top of each other), the others listed
    maps = [d for d in config['Visualization Manager']['Displays'] if 'Map' in d['Class']]
    if maps:
        assert [d['Enabled'] for d in maps] == [True] + [False] * (len(maps) - 1)
    layout = json.loads(viewer_config.foxglove_text(mission))
    assert foxglove_topics(layout) - named <= set(table)
    assert named <= foxglove_topics(layout)


def test_the_chapters_are_told_apart():
    got = {p.stem: viewer_config.chapter(load_mission(p)) for p in MISSIONS}
    assert got['demo'] == '2-3' and got['ch3_delay'] == '2-3'
    assert got['ch4_qbot'] == got['ch4_table41'] == '4'
    assert got['ch5_refuel'] == got['ch5_comm'] == '5'
    assert got['ch6_demo'] == got['ch6_wmr'] == '6'


def test_the_camera_frames_the_missions_area():
    m = load_mission(ROOT / 'missions' / 'ch6_demo.yaml')
    w, h = m.vorsearch.width_m, m.vorsearch.height_m
    view = viewer_config.rviz_config(m)['Visualization Manager']['Views']['Current']
    assert (view['X'], view['Y']) == (w / 2, h / 2)
    demo = load_mission(ROOT / 'missions' / 'demo.yaml')
    assert viewer_config.extent_m(demo) == (
        demo.grid.width * demo.grid.resolution_m,
        demo.grid.height * demo.grid.resolution_m,
    )


def test_the_shipped_configs_are_the_demos_generated_views():
    demo = load_mission(ROOT / 'missions' / 'demo.yaml')
    assert (CONFIG / 'team.rviz').read_text() == viewer_config.rviz_text(demo)
    assert (CONFIG / 'foxglove_layout.json').read_text() == viewer_config.foxglove_text(demo)


def test_the_verb_writes_both_files_and_refuses_a_bad_mission(tmp_path):
    out = tmp_path / 'view'
    proc = run_cli(
        ['viewer', str(ROOT / 'missions' / 'ch4_qbot.yaml'), '--out', str(out)], next_domain()
    )
    assert proc.returncode == 0, proc.stderr
    assert 'chapter 4' in proc.stdout
    config = yaml.safe_load((out / 'team.rviz').read_text())
    assert '/agent_13/coverage/markers' in {t for _, t, _ in rviz_topics(config)}
    json.loads((out / 'foxglove_layout.json').read_text())
    bad = tmp_path / 'bad.yaml'
    bad.write_text('steps: -1\n')
    proc = run_cli(['viewer', str(bad), '--out', str(out)], next_domain())
    assert proc.returncode == 2 and 'steps' in proc.stderr
