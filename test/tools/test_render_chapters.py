"""`coopsearch render` of chapter 4, 5 and 6 missions, and the MP4, against launched bags.

One short mission per chapter is launched once per session (`coopsearch launch`, its own DDS
domain).  Expected values come from what the launcher wrote from the simulator's truth
(coverage.csv, steps.csv, agents.csv) and from the bag's own messages, never from the code
under test: each agent must be drawn, in every frame and in particular the first and the last,
where the simulator recorded it, through one affine map of the map frame onto the pixels
(x to the right, y up, equal scales)."""

import csv
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from PIL import Image
from system_helpers import run_cli
from testing_utils import next_domain

from coopsearch_agent.core.hex.grid import HexGrid
from coopsearch_tools import render, render_coverage, render_hex, render_vorsearch
from coopsearch_tools.results import read_topics

pytestmark = pytest.mark.system
SIZE = (480, 480)
#: How far an agent's drawn centre may be from where the fitted map puts its recorded
#: position [px]: a disc's pixels are whole pixels, and chapter 5's heading arrow covers a
#: few of them on one side.
TOL_PX = 1.5

CH4 = {
    'name': 'render-ch4',
    'seed': 3,
    'steps': 20,
    'grid': {'width': 24, 'height': 24, 'resolution_m': 10.0},
    'targets': {'count': 2, 'region_size': 6},
    # far apart and diverging, so that their discs never overlap in a frame
    'agents': {'count': 2, 'speed': 2.0, 'phi_deg': 15.0, 'n_headings': 24,
               'start': [[0.5, 0.5, 3], [22.5, 0.5, 9]]},
    'sensor': {'gamma': 0.9, 'epsilon': 0.1, 'footprint': 3},
    'planner': {'kind': 'dp', 'T': 3, 'cooperation': 'geometric'},
    'record': {'belief_every': 1},
    'coverage': {'service_count': 3, 'kinds': ['double_integrator', 'unicycle',
                                               'double_integrator'],
                 'sigma_m': 40.0, 'range_m': 150.0, 'search_start_s': 1.0,
                 'decision_period_s': 1.0, 'duration_s': 4.0, 'metrics_period_s': 0.5,
                 'wmr': {'v_max': 5.0, 'w_max': 3.0, 'substeps': 5}},
}  # fmt: skip
CH5_STEPS = 20
CH5 = {
    'name': 'render-ch5',
    'seed': 13,  # a true and a false find in 20 steps
    'steps': CH5_STEPS,
    'grid': {'width': 12, 'height': 10, 'resolution_m': 1.0},
    'targets': {'count': 3, 'region_size': 5},
    'agents': {'count': 3},
    'sensor': {'model': 'bernoulli', 'gamma': 0.9, 'epsilon': 0.1, 'footprint': 1},
    'belief': {'scenario': 1, 'threshold': 0.9},
    'planner': {'kind': 'dp', 'T': 4},
    'hex': {'enabled': True, 'structure': 'scattered', 'fuel': 30.0},
}
CH6 = {
    'name': 'render-ch6',
    'seed': 1,
    'agents': {'count': 3},
    'vorsearch': {'enabled': True, 'width_m': 2.0, 'height_m': 2.0, 'cell_m': 0.1,
                  'total': 400.0, 'cap_s': 6.0},
}  # fmt: skip


def _launch(tmp_path_factory, name, mission):
    tmp = tmp_path_factory.mktemp(name)
    path = tmp / f'{name}.yaml'
    path.write_text(yaml.safe_dump(mission))
    out = tmp / 'run'
    proc = run_cli(['launch', str(path), '--out', str(out)], next_domain(), timeout=180)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope='session')
def ch4(tmp_path_factory):
    return _launch(tmp_path_factory, 'ch4', CH4)


@pytest.fixture(scope='session')
def ch5(tmp_path_factory):
    return _launch(tmp_path_factory, 'ch5', CH5)


@pytest.fixture(scope='session')
def ch6(tmp_path_factory):
    return _launch(tmp_path_factory, 'ch6', CH6)


def _centroids(frame, ids):
    """Pixel centroid (column, row) of each agent's solid marker: the pixels exactly of its
    colour (nothing else is drawn in it at full opacity)."""
    out = []
    for i in ids:
        rows, cols = np.nonzero(np.all(frame == render.agent_rgb(i), axis=2))
        out.append((cols.mean(), rows.mean()) if rows.size else (np.nan, np.nan))
    return out


def _check_drawn_where_recorded(images, ids, truth):
    """``truth``: (F, n, 2) recorded positions of agents ``ids`` in frames ``images``."""
    drawn = np.array([_centroids(f, ids) for f in images])
    assert drawn.shape == truth.shape
    assert np.all(np.isfinite(drawn)), 'an agent missing from a frame'
    scales = []
    for axis, sign in ((0, 1.0), (1, -1.0)):  # columns grow with x, rows shrink with y
        t, d = truth[..., axis].ravel(), drawn[..., axis].ravel()
        (scale, offset), *_ = np.linalg.lstsq(np.column_stack([t, np.ones_like(t)]), d, rcond=None)
        assert np.sign(scale) == sign
        miss = np.abs(d - (scale * t + offset)).reshape(truth.shape[:2])
        assert miss[0].max() < TOL_PX and miss[-1].max() < TOL_PX, miss[[0, -1]]
        assert miss.max() < TOL_PX, miss.max()
        scales.append(abs(scale))
    assert scales[0] == pytest.approx(scales[1], rel=0.02)  # an undistorted map
    moved = np.abs(truth[-1] - truth[0]).max(axis=1)
    assert np.all(moved * scales[0] > 5.0), moved  # every agent moved by pixels over the run


# ----------------------------------------------------------------------------- chapter 4


def test_chapter_4_frames_show_both_teams_where_the_simulator_had_them(ch4):
    cov, steps = _rows(ch4 / 'coverage.csv'), _rows(ch4 / 'steps.csv')
    rec = render.read_recording(ch4)
    assert isinstance(rec, render_coverage.CoverageRecording)
    assert rec.steps == tuple(range(len(cov)))  # one frame per metrics record (coverage.csv)
    assert len(cov) == 9  # 0, 0.5, ..., 4 s
    assert rec.search.agent_ids == (1, 2) and rec.service_ids == (3, 4, 5)
    images = list(render.frames(rec, SIZE))
    assert len(images) == len(cov) and images[0].shape == (SIZE[1], SIZE[0], 3)
    truth = []
    for row in cov:
        s = steps[int(row['search_step'])]  # the search team at the record's search step
        truth.append(
            [(float(s[f'agent_{i}_x_m']), float(s[f'agent_{i}_y_m'])) for i in (1, 2)]
            + [(float(row[f'agent_{j}_x_m']), float(row[f'agent_{j}_y_m'])) for j in (3, 4, 5)]
        )
    _check_drawn_where_recorded(images, (1, 2, 3, 4, 5), np.array(truth))
    # the title: the chapter, and the simulator's H and time of each record
    for k, row in enumerate(cov):
        assert rec.cost[k] == float(row['cost_exact']) and rec.t_s[k] == float(row['t_s'])
        text = render_coverage.title(rec, k)
        assert text.startswith('chapter 4  t ') and f'search step {row["search_step"]}' in text
    assert render_coverage.title(rec, len(cov) - 1).endswith('[TIMED_OUT]')


def test_a_chapter_4_map_agent_without_a_belief_is_refused_naming_its_topic(ch4, tmp_path):
    """Only search agents have maps: a service agent (id 3) has none."""
    with pytest.raises(ValueError, match=r'has no /agent_3/belief topic; render draws a '
                       r'chapter 4 mission'):  # fmt: skip
        render.render(ch4, tmp_path / 'm.gif', map_agent=3)
    assert not (tmp_path / 'm.gif').exists()


# ----------------------------------------------------------------------------- chapter 5


def test_chapter_5_frames_show_the_agents_on_their_cells(ch5, tmp_path):
    rows = _rows(ch5 / 'steps.csv')
    assert len(rows) == CH5_STEPS + 1
    grid = HexGrid(CH5['grid']['width'], CH5['grid']['height'])
    gif, png = tmp_path / 'm.gif', tmp_path / 'last.png'
    assert render.render(ch5, gif, size=SIZE, frame_png=png, progress=False) == CH5_STEPS + 1
    rec = render.read_recording(ch5 / 'bag')
    assert isinstance(rec, render_hex.HexRecording)
    assert rec.steps == tuple(range(CH5_STEPS + 1))
    images = list(render.frames(rec, SIZE))
    with Image.open(png) as im:  # --frame-png: the last frame by default
        assert np.array_equal(np.asarray(im.convert('RGB')), images[-1])
    with Image.open(gif) as im:
        assert im.n_frames == CH5_STEPS + 1 and im.size == SIZE
    cells = np.array([[int(r[f'agent_{i}_cell']) for i in (1, 2, 3)] for r in rows])
    _check_drawn_where_recorded(images, (1, 2, 3), grid.centres()[cells])
    for k, r in enumerate(rows):
        text = render_hex.title(rec, k)
        assert text.startswith(f'chapter 5  step {k}/{CH5_STEPS}  found {r["found_true"]}/3 ')
        assert f'min fuel {float(r["min_fuel"]):g}' in text
        for a, i in enumerate((1, 2, 3)):
            fuel = float(r[f'agent_{i}_fuel'])
            assert render_hex.label(rec, k, a).startswith(f'{i}  fuel {fuel:g}\n')


def test_chapter_5_regions_found_cells_obstacles_and_bases_are_the_bags(ch5):
    rows, agents = _rows(ch5 / 'steps.csv'), _rows(ch5 / 'agents.csv')
    rec = render.read_recording(ch5)
    # each agent's region of the step (agents.csv: region_size), the highest id drawn last
    for r in agents:
        k, a = int(r['step']), int(r['agent_id']) - 1
        drawn = int(np.count_nonzero(rec.owner[k] == a))
        want = int(r['region_size'])
        assert drawn == want if a == 2 else drawn <= want, (k, a)
        assert rec.modes[k, a] == int(r['mode'])
    # found cells: the simulator's count of distinct true and false cells on any map
    assert sum(ok for _, _, ok in rec.found) == int(rows[-1]['found_true_union'])
    assert sum(not ok for _, _, ok in rec.found) == int(rows[-1]['found_false_union'])
    assert int(rows[-1]['found_true_union']) >= 1 and int(rows[-1]['found_false_union']) >= 1
    # obstacles: U_all - U of step 0 is zeta0 (1) per obstacle; the agents start at their bases
    assert rec.blocked.sum() == round(
        float(rows[0]['uncertainty_all']) - float(rows[0]['uncertainty'])
    )
    assert rec.blocked.sum() > 0
    assert set(rec.bases) == {int(rows[0][f'agent_{i}_cell']) for i in (1, 2, 3)}
    assert len(rec.targets) == 3 and not rec.blocked[list(rec.targets)].any()


def _as_if_only_beside(monkeypatch, raw):
    """Render as from a bag recorded before /mission/config existed, whose config.yaml
    beside it says ``raw``: the checks of that config against the bag are what is tested."""
    from coopsearch_agent.core.mission.schema import parse_mission

    monkeypatch.setattr(render, 'mission_beside', lambda bag, why: parse_mission(raw))


@pytest.mark.parametrize('width,height', [(11, 10), (12, 5)], ids=['narrower', 'lower'])
def test_a_chapter_5_config_that_is_not_the_bags_is_refused(ch5, monkeypatch, width, height):
    raw = yaml.safe_load((ch5 / 'config.yaml').read_text())
    raw['grid'].update(width=width, height=height)
    _as_if_only_beside(monkeypatch, raw)
    with pytest.raises(
        ValueError, match=rf'config.yaml does not match the bag: its {width} x {height} grid'
    ):
        render.read_recording(ch5)


@pytest.mark.parametrize('chapter', ['ch5', 'ch6'])
def test_a_bag_alone_renders_from_its_own_mission_whatever_lies_beside_it(
    chapter, request, tmp_path
):
    run = request.getfixturevalue(chapter)
    shutil.copytree(run / 'bag', tmp_path / 'alone' / 'bag')  # no config.yaml
    want = render.read_recording(run)
    got = render.read_recording(tmp_path / 'alone' / 'bag')
    where = 'cells' if chapter == 'ch5' else 'xy'
    assert got.steps == want.steps and np.array_equal(getattr(got, where), getattr(want, where))
    shutil.copytree(run / 'bag', tmp_path / 'wrong' / 'bag')
    (tmp_path / 'wrong' / 'config.yaml').write_text('steps: -3\n')  # ignored: the bag says
    assert render.read_recording(tmp_path / 'wrong').steps == want.steps


# ----------------------------------------------------------------------------- chapter 6


def test_chapter_6_frames_show_the_agents_and_the_recorded_numbers(ch6):
    rows = _rows(ch6 / 'steps.csv')
    rec = render.read_recording(ch6)
    assert isinstance(rec, render_vorsearch.VorSearchRecording)
    assert rec.steps == tuple(range(len(rows))) and len(rows) == 61  # 0 .. 6 s by 0.1 s
    images = list(render.frames(rec, SIZE))
    assert len(images) == len(rows)
    truth = [
        [(float(r[f'agent_{i}_x']), float(r[f'agent_{i}_y'])) for i in (1, 2, 3)] for r in rows
    ]
    _check_drawn_where_recorded(images, (1, 2, 3), np.array(truth))
    for k, r in enumerate(rows):
        assert rec.error[k] == float(r['error'])
        assert rec.min_distance[k] == float(r['min_distance'])
        assert rec.collisions[k] == int(r['collisions'])
        assert render_vorsearch.title(rec, k).startswith(
            f'chapter 6  t {float(r["t_s"]):.1f}/6.0 s'
        )
    assert render_vorsearch.title(rec, len(rows) - 1).endswith('[TIMED_OUT]')


def test_chapter_6_density_is_the_simulators_and_the_cells_the_agents(ch6):
    rows, agents = _rows(ch6 / 'steps.csv'), _rows(ch6 / 'agents.csv')
    rec = render.read_recording(ch6)
    config = yaml.safe_load((ch6 / 'config.yaml').read_text())['vorsearch']
    phi_star, r_gamma = config['phi_star'], config['r_gamma_m']
    for k, r in enumerate(rows):  # E (O6-2) of the drawn density is the simulator's
        e = np.maximum(10.0 ** rec.log_phi[k].astype(float) - phi_star, 0.0).sum()
        assert e == pytest.approx(float(r['error']), rel=1e-5, abs=1e-9), k
    # V'_i: at every step whose cell marker the bag holds, its cell count is agents.csv's
    names = [f'/agent_{i}/vorsearch/markers' for i in (1, 2, 3)]
    got = read_topics(ch6 / 'bag', names)
    n_cells = {(int(r['step']), int(r['agent_id'])): int(r['n_cells']) for r in agents}
    checked = 0
    for i, name in enumerate(names, 1):
        for _, arr in got[name]:
            mk = next(m for m in arr.markers if m.ns == 'vorsearch_cell')
            k = round((mk.header.stamp.sec + mk.header.stamp.nanosec * 1e-9) / 0.1)
            own = np.flatnonzero(rec.owner[k] == i - 1)
            assert len(own) == n_cells[(k, i)], (k, i)
            # V'_i lies in the agent's sensing disc: its cells' centres within r_gamma
            r, c = np.divmod(own, rec.grid.cols)
            centres = (np.column_stack([c, r]) + 0.5) * rec.grid.h_m
            x, y = float(rows[k][f'agent_{i}_x']), float(rows[k][f'agent_{i}_y'])
            assert np.hypot(centres[:, 0] - x, centres[:, 1] - y).max() <= r_gamma + 1e-9, (k, i)
            checked += 1
    assert checked > len(rows)  # most steps of most agents


def test_a_chapter_6_config_with_another_sensor_is_refused(ch6, monkeypatch):
    raw = yaml.safe_load((ch6 / 'config.yaml').read_text())
    raw['vorsearch']['gamma0'] = 0.8
    _as_if_only_beside(monkeypatch, raw)
    with pytest.raises(ValueError, match=r'config.yaml does not match the bag: its sensor '
                       r'\(gamma0 0.8, r_gamma 1 m\) replays E = .* at scan 0'):  # fmt: skip
        render.read_recording(ch6)


# ----------------------------------------------------------------------------- MP4


def test_the_verb_writes_an_mp4_that_reads_back_frame_for_frame(ch6, tmp_path):
    imageio_ffmpeg = pytest.importorskip('imageio_ffmpeg')
    out, size = tmp_path / 'm.mp4', (320, 240)
    proc = run_cli(
        ['render', str(ch6), '--out', str(out), '--fps', '10', '--size', '320x240'], next_domain()
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = _rows(ch6 / 'steps.csv')
    assert f'render: {out} ({len(rows)} frames, 10 fps)' in proc.stdout
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    reader.close()  # the header only (a reader run to its end leaves ffmpeg's pipes open)
    assert tuple(meta['size']) == size and meta['fps'] == 10
    decoded = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), '-v', 'error', '-i', str(out), '-f', 'rawvideo',
         '-pix_fmt', 'rgb24', '-'],
        capture_output=True, check=True, timeout=60,
    ).stdout  # fmt: skip
    video = np.frombuffer(decoded, np.uint8).reshape(-1, size[1], size[0], 3)
    assert len(video) == len(rows)  # steps + 1: scan 0 and every scan after it
    rec = render.read_recording(ch6)
    for k, (frame, exact) in enumerate(zip(video, render.frames(rec, size))):
        assert np.mean(np.abs(frame.astype(int) - exact.astype(int))) < 6, k
        for i, (col, row) in zip(rec.agent_ids, _centroids(exact, rec.agent_ids)):
            # the agent's disc, through yuv420p's halved chroma and the codec's rounding
            got = frame[round(row), round(col)].astype(int)
            assert np.abs(got - render.agent_rgb(i)).max() <= 40, (k, i, got)


def test_a_step_the_bag_lacks_shows_the_last_cell_under_the_teammates_current_ones():
    # agent 1's marker of step 1 is missing: its step-0 cell {0, 1, 2} is drawn at step 1, but
    # agent 0's cell recorded at step 1 ({2, 3}) is drawn over it, whatever the agents' order
    for flip in (False, True):
        cells_of = [{0: np.array([3]), 1: np.array([2, 3])}, {0: np.array([0, 1, 2])}]
        if flip:
            cells_of = cells_of[::-1]
        owner = render_vorsearch.drawn_owners(3, 5, cells_of)
        a0, a1 = (1, 0) if flip else (0, 1)
        want = np.array([[a1, a1, a1, a0, -1], [a1, a1, a0, a0, -1], [a1, a1, a0, a0, -1]])
        np.testing.assert_array_equal(owner, want)
    assert (render_vorsearch.drawn_owners(2, 3, [{1: np.array([0])}])[0] == -1).all()
