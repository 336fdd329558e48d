"""The team viewer and `coopsearch render` against a launched demo mission's bag.

The demo (missions/demo.yaml: three agents on a 40 x 40 grid) is launched once per module,
cut to a few steps (the topics of its bag do not depend on how long it runs).  Expected
values come from the simulator's /mission/status and steps.csv (the truth the launcher
writes), from the bag's own topic list and types, not from the code under test."""

import csv
import json
import pathlib

import numpy as np
import pytest
import yaml
from PIL import Image
from system_helpers import ROOT, run_cli
from testing_utils import next_domain
from viewer_checks import RVIZ_TYPES, foxglove_topics, rviz_topics, view_problems

from coopsearch_tools import render
from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system
STEPS = 10
N_AGENTS = 3
NAMESPACES = ('pose', 'label', 'plan', 'footprint', 'found', 'regions')
CONFIG = ROOT / 'src' / 'coopsearch_tools' / 'config'
INSTALLED = ROOT / 'install' / 'coopsearch_tools' / 'share' / 'coopsearch_tools' / 'config'


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('demo')
    raw = yaml.safe_load((ROOT / 'missions' / 'demo.yaml').read_text())
    raw['steps'] = STEPS
    mission = tmp / 'demo.yaml'
    mission.write_text(yaml.safe_dump(raw))
    out = tmp / 'out'
    proc = run_cli(['launch', str(mission), '--out', str(out)], next_domain())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from rosbags.highlevel import AnyReader

    with AnyReader([out / 'bag']) as reader:
        bag_types = {c.topic: c.msgtype for c in reader.connections}
        durability = {
            c.topic: c.ext.offered_qos_profiles[0].durability.name for c in reader.connections
        }
    with open(out / 'steps.csv') as fh:
        rows = list(csv.DictReader(fh))
    return dict(out=out, bag=out / 'bag', types=bag_types, durability=durability, rows=rows)


def _xy(rows, step, agent):
    row = rows[step]
    assert int(row['step']) == step
    return float(row[f'agent_{agent}_x_m']), float(row[f'agent_{agent}_y_m'])


# ----------------------------------------------------------------------------- markers


def test_every_agent_publishes_markers_that_follow_its_state(demo):
    names = [f'/agent_{i}/markers' for i in range(1, N_AGENTS + 1)]
    got = read_topics(demo['bag'], names)
    dt = yaml.safe_load((demo['out'] / 'config.yaml').read_text())['timing']['dt_s']
    for i, name in enumerate(names, 1):
        arrays = [m for _, m in got[name]]
        assert demo['types'][name] == 'visualization_msgs/msg/MarkerArray'
        assert demo['durability'][name] == 'TRANSIENT_LOCAL'  # latched, for a late viewer
        # one array per decided step (steps 0 .. STEPS - 1); latched, so the recorder keeps at
        # least the last, and in practice all
        assert arrays, name
        keys = {tuple((m.ns, m.id) for m in arr.markers) for arr in arrays}
        assert keys == {tuple((ns, i) for ns in NAMESPACES)}, name
        steps = []
        for arr in arrays:
            assert {m.header.frame_id for m in arr.markers} == {'map'}
            pose = next(m for m in arr.markers if m.ns == 'pose')
            t = pose.header.stamp.sec + pose.header.stamp.nanosec * 1e-9
            step = round(t / dt)
            steps.append(step)
            x, y = _xy(demo['rows'], step, i)
            assert (pose.pose.position.x, pose.pose.position.y) == (
                pytest.approx(x, abs=1e-9),
                pytest.approx(y, abs=1e-9),
            ), (name, step)
        assert steps == sorted(set(steps)) and steps[-1] == len(demo['rows']) - 2, steps


# ----------------------------------------------------------------------------- viewer configs


def test_team_rviz_shows_every_agent_from_topics_the_demo_bag_has(demo):
    config = yaml.safe_load((CONFIG / 'team.rviz').read_text())
    entries = rviz_topics(config)
    assert config['Visualization Manager']['Global Options']['Fixed Frame'] == 'map'
    for cls, topic, durability in entries:
        assert topic in demo['types'], topic
        assert demo['types'][topic] == RVIZ_TYPES[cls], topic
        # a latched topic subscribed volatile would show nothing until its next message
        want = 'Transient Local' if demo['durability'][topic] == 'TRANSIENT_LOCAL' else 'Volatile'
        if cls != 'rviz_default_plugins/Path':  # plans are per step: volatile is right
            assert durability == want, topic
    named = {topic for _, topic, _ in entries}
    for i in range(1, N_AGENTS + 1):
        assert {f'/agent_{i}/{t}' for t in ('markers', 'plan', 'belief_grid')} <= named


def test_the_foxglove_layout_names_only_topics_the_demo_bag_has(demo):
    named = foxglove_topics(json.loads((CONFIG / 'foxglove_layout.json').read_text()))
    assert named <= set(demo['types']), named - set(demo['types'])
    for i in range(1, N_AGENTS + 1):
        assert {f'/agent_{i}/{t}' for t in ('markers', 'plan', 'belief_grid')} <= named
    layout = json.loads((CONFIG / 'foxglove_layout.json').read_text())
    assert layout['configById']['3D!team']['followTf'] == 'map'


def test_the_demo_missions_generated_views_match_its_bag(demo):
    from coopsearch_agent.mission_io import load_mission

    assert view_problems(load_mission(demo['out'] / 'config.yaml'), demo['bag']) == []


def test_the_viewer_configs_are_installed():
    if not INSTALLED.is_dir():
        pytest.skip('workspace not built (make setup)')
    for name in ('team.rviz', 'foxglove_layout.json'):
        assert (INSTALLED / name).read_bytes() == (CONFIG / name).read_bytes(), name


# ----------------------------------------------------------------------------- render


def _centroids(frame, ids):
    """Pixel centroid (column, row) of each agent's solid disc: the pixels exactly of its
    colour (trails are drawn translucent, so only the discs have it)."""
    out = []
    for i in ids:
        rgb = np.array([int(render.agent_colour(i)[k : k + 2], 16) for k in (1, 3, 5)])
        rows, cols = np.nonzero(np.all(frame == rgb, axis=2))
        out.append((cols.mean(), rows.mean()) if rows.size else (np.nan, np.nan))
    return out


def test_render_draws_one_frame_per_step_where_the_agents_are(demo, tmp_path):
    gif, png = tmp_path / 'mission.gif', tmp_path / 'frame.png'
    n = render.render(demo['bag'], gif, fps=4, size=(320, 240), frame_png=png, progress=False)
    steps = len(demo['rows']) - 1  # steps.csv: steps 0 .. final
    assert n == steps + 1  # the start (step 0) and every step after it
    with Image.open(gif) as im:
        assert im.n_frames == steps + 1 and im.size == (320, 240)
        assert im.info['duration'] == 250  # [ms] at 4 fps
        im.seek(steps)
        last_gif = np.asarray(im.convert('RGB'))
    with Image.open(png) as im:
        assert im.size == (320, 240)  # the last frame by default
        last_png = np.asarray(im.convert('RGB'))
    # the GIF holds the same picture (up to its 256-colour palette)
    assert np.mean(np.abs(last_gif.astype(int) - last_png.astype(int))) < 8

    rec = render.read_recording(demo['bag'])
    assert rec.steps == tuple(range(steps + 1)) and rec.agent_ids == (1, 2, 3)
    drawn, truth = [], []
    for k, frame in enumerate(render.frames(rec, (320, 240))):
        assert frame.shape == (240, 320, 3)
        for i, c in zip(rec.agent_ids, _centroids(frame, rec.agent_ids)):
            drawn.append(c)
            truth.append(_xy(demo['rows'], k, i))
    drawn, truth = np.array(drawn), np.array(truth)
    assert np.all(np.isfinite(drawn))  # every agent drawn in every frame
    # the drawn positions are the simulator's, through one affine map: x to the right,
    # y up (rows down); a drawing that stood still or mixed agents up would not correlate
    assert np.corrcoef(drawn[:, 0], truth[:, 0])[0, 1] > 0.999
    assert np.corrcoef(drawn[:, 1], truth[:, 1])[0, 1] < -0.999
    assert np.ptp(truth[:, 1]) > 5.0  # the agents did move over the frames


def test_render_refuses_an_agent_or_a_step_the_bag_lacks(demo, tmp_path):
    with pytest.raises(ValueError, match=r'has no /agent_9/belief topic'):
        render.render(demo['out'], tmp_path / 'm.gif', map_agent=9)
    final = len(demo['rows']) - 1
    with pytest.raises(ValueError, match=rf'--frame-step: .* in \[0, {final}\], got 99'):
        render.render(demo['out'], tmp_path / 'm.gif', frame_png=tmp_path / 'f.png', frame_step=99)
    assert not (tmp_path / 'm.gif').exists() and not (tmp_path / 'f.png').exists()


def test_the_render_verb_writes_the_gif(demo, tmp_path):
    out = tmp_path / 'm.gif'
    proc = run_cli(['render', str(demo['out']), '--out', str(out), '--fps', '10'], next_domain())
    assert proc.returncode == 0, proc.stderr
    assert f'render: {out} ({len(demo["rows"])} frames, 10 fps)' in proc.stdout
    assert 'render: 100%' in proc.stderr  # the progress bar's last line
    with Image.open(out) as im:
        assert im.n_frames == len(demo['rows']) and im.size == render.DEFAULT_SIZE
    assert pathlib.Path(out).stat().st_size > 0
