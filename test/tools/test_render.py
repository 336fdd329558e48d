"""`coopsearch render`'s argument checks, its refusals and the parts of its bag reading that
need no recorded mission (ROS-free: bags here are written with rosbags and standard types).

The render of a launched chapter 2-3 mission's bag is tested in
test/system/test_viewer_and_render.py, chapters 4, 5 and 6 (and the MP4) in
test/tools/test_render_chapters.py."""

import sys
import types

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from coopsearch_tools import cli, render


@pytest.mark.parametrize(
    'check,value,message',
    [
        pytest.param(render.check_out, 'mission.avi', r"--out: .* one of \.gif, \.mp4, got "
                     r"'mission\.avi'", id='out-avi'),
        pytest.param(render.check_out, 'mission', r'--out: .*got .mission.$', id='out-none'),
        pytest.param(render.check_fps, 0, r'--fps: must be an integer in \[1, 30\], got 0',
                     id='fps-0'),
        pytest.param(render.check_fps, '31', r"in \[1, 30\], got 31$", id='fps-31'),
        pytest.param(render.check_fps, 2.5, r'in \[1, 30\], got 2\.5', id='fps-fraction'),
        pytest.param(render.check_fps, 'fast', r"got 'fast'", id='fps-text'),
        pytest.param(render.check_size, '321x240', r'--size: .*two even integers in '
                     r'\[160, 4000\]', id='size-odd'),
        pytest.param(render.check_size, '100x100', r'--size: ', id='size-small'),
        pytest.param(render.check_size, '640', r'--size: must be WxH', id='size-one-number'),
        pytest.param(render.find_bag, '/no/such/bag', r'BAG: /no/such/bag is not a rosbag2 '
                     'folder', id='bag-missing'),
    ],
)  # fmt: skip
def test_bad_arguments_are_refused_naming_them(check, value, message):
    with pytest.raises(ValueError, match=message):
        check(value)


def test_good_arguments_come_back_typed():
    assert render.check_fps('12') == 12 and render.check_fps(30) == 30
    assert render.check_size('640X480') == (640, 480) and render.check_size((160, 4000)) == (
        160,
        4000,
    )
    assert render.check_out('a/b/Mission.GIF').name == 'Mission.GIF'


@pytest.mark.parametrize(
    'argv,message',
    [
        (['render', 'b', '--out', 'm.avi'], "argument --out: the extension must be one of"),
        (['render', 'b', '--out', 'm.gif', '--fps', '0'], 'argument --fps: must be an integer '
         'in [1, 30], got 0'),
        (['render', 'b', '--out', 'm.gif', '--size', '7x7'], 'argument --size: must be WxH'),
        (['render', 'b', '--out', 'm.gif', '--map-agent', '0'], 'argument --map-agent: must '
         'be an integer in [1, 64], got 0'),
        (['render', 'b'], 'the following arguments are required: --out'),
    ],
)  # fmt: skip
def test_the_verb_refuses_bad_arguments_with_status_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_the_verb_refuses_a_missing_bag_with_status_2(tmp_path, capsys):
    assert cli.main(['render', str(tmp_path / 'nothing'), '--out', str(tmp_path / 'm.gif')]) == 2
    err = capsys.readouterr().err
    assert f'coopsearch render: BAG: {tmp_path / "nothing"} is not a rosbag2 folder' in err
    assert not (tmp_path / 'm.gif').exists()


def test_an_mp4_without_imageio_ffmpeg_names_the_option_and_says_gif_works(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, 'imageio_ffmpeg', None)  # import fails as if absent
    with pytest.raises(ValueError, match=r'--out: an \.mp4 needs the imageio-ffmpeg package.*'
                       r'--out mission\.gif works'):  # fmt: skip
        render.render(tmp_path / 'no-bag-yet', tmp_path / 'm.mp4')  # refused before reading


def _bag(path, topics):
    """A bag with one std_msgs/String message on each topic (the names are what render
    looks at before it reads a message)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    string = store.types['std_msgs/msg/String']
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for t, name in enumerate(topics):
            conn = writer.add_connection(name, 'std_msgs/msg/String', typestore=store)
            writer.write(conn, t + 1, store.serialize_cdr(string(data='x'), string.__msgtype__))
    return path


@pytest.mark.parametrize(
    'present,missing',
    [
        pytest.param(['/chatter'], '/mission/status', id='ch2-3-status'),
        pytest.param(['/mission/status', '/agent_2/belief'], '/agent_1/belief',
                     id='ch2-3-belief'),
        pytest.param(['/metrics/coverage', '/agent_1/belief'], '/mission/status',
                     id='ch4-status'),
        pytest.param(['/metrics/coverage', '/mission/status'], '/agent_1/belief',
                     id='ch4-belief'),
        pytest.param(['/metrics/hex'], '/mission/status', id='ch5-status'),
        pytest.param(['/metrics/vorsearch'], '/vorsearch/prior', id='ch6-prior'),
    ],
)  # fmt: skip
def test_a_bag_without_the_topics_render_needs_is_refused_naming_them(tmp_path, present, missing):
    bag = _bag(tmp_path / 'bag', present)
    with pytest.raises(ValueError, match=f'BAG: {bag} has no {missing} topic'):
        render.read_recording(bag)
    with pytest.raises(ValueError, match=f'has no {missing} topic'):
        render.render(tmp_path, tmp_path / 'm.gif')  # the run folder: its bag/ is found
    assert not (tmp_path / 'm.gif').exists()


@pytest.mark.parametrize(
    'present,what',
    [
        pytest.param(['/metrics/hex', '/mission/status'], "hex grid's width and height",
                     id='ch5'),
        pytest.param(['/metrics/vorsearch', '/vorsearch/prior'], "sensor's gamma0", id='ch6'),
    ],
)  # fmt: skip
def test_a_chapter_5_or_6_bag_without_its_config_yaml_is_refused_naming_it(
    tmp_path, present, what
):
    bag = _bag(tmp_path / 'bag', present)
    with pytest.raises(ValueError, match=rf"BAG: {bag} holds no {what}.* and no "
                       rf"/mission/config.*there is no {tmp_path / 'config.yaml'}"):  # fmt: skip
        render.read_recording(bag)
    (tmp_path / 'config.yaml').write_text('steps: -3\n')
    with pytest.raises(ValueError, match=rf"BAG: {tmp_path / 'config.yaml'} beside the bag is "
                       'not a mission: .*steps'):  # fmt: skip
        render.read_recording(bag)


def _status(step, state=1, x=(1.0,)):
    return (
        0,
        types.SimpleNamespace(step=step, state=state, n_targets=1, found_true=0, found_false=0,
                              live_agents=len(x), positives=0, cells_sensed=0,
                              agent_ids=list(range(1, len(x) + 1)), x=list(x), y=[0.5] * len(x),
                              heading_index=[0] * len(x)),
    )  # fmt: skip


def test_records_are_the_first_status_of_each_step_up_to_the_end():
    status = [_status(0, x=(1.0,)), _status(0, x=(9.0,)), _status(1), _status(2, state=3),
              _status(3), _status(2, state=1)]  # fmt: skip
    recs = render._records(status)
    assert [r.step for r in recs] == [0, 1, 2]
    assert recs[0].x_m == (1.0,)  # the first of step 0, not the repeat
    assert recs[-1].state.name == 'TIMED_OUT'
    # a later final status of a step replaces a running one (the chapter 4 simulator's rule)
    recs = render._records([_status(0), _status(1), _status(1, state=2)])
    assert [(r.step, r.state.name) for r in recs] == [(0, 'RUNNING'), (1, 'FINISHED')]
    # a bag that ends early (an interrupted run): up to the last step without a gap
    recs = render._records([_status(0), _status(1), _status(3)])
    assert [r.step for r in recs] == [0, 1]
    # an unknown state is left out, not taken for a step
    assert [r.step for r in render._records([_status(0), _status(1, state=9)])] == [0]


def test_the_map_is_log10_of_the_summed_probabilities_or_of_the_uncertainty():
    layers = np.array([[[0.01, 0.0], [0.5, 1e-9]], [[0.09, 0.0], [0.5, 0.0]]])
    got = render.log_map(layers, ['target_1', 'virtual'])
    np.testing.assert_allclose(got, [[-1.0, -6.0], [0.0, -6.0]], atol=1e-12)
    unc = np.array([[[0.3, 0.3], [0.3, 0.3]], [[0.1, 1e-3], [1.0, 1e-8]]])
    got = render.log_map(unc, ['target_1', 'uncertainty'])
    np.testing.assert_allclose(got, [[-1.0, -3.0], [0.0, -6.0]], atol=1e-12)


# ---- chapter helpers that need no bag ----------------------------------------------------
def test_the_partition_edges_separate_the_cells_of_two_owners():
    from coopsearch_agent.core.coverage.voronoi import GridSpec
    from coopsearch_tools.render_coverage import partition_edges

    # 2 rows x 3 columns of 10 m; owners by hand: row 0 = A A B, row 1 = A B B
    got = partition_edges(np.array([[5.0, 5.0], [25.0, 15.0]]), GridSpec(2, 3, 10.0))
    assert {tuple(map(tuple, e)) for e in got.tolist()} == {
        ((20.0, 0.0), (20.0, 10.0)),  # row 0, between columns 1 and 2
        ((10.0, 10.0), (10.0, 20.0)),  # row 1, between columns 0 and 1
        ((10.0, 10.0), (20.0, 10.0)),  # column 1, between rows 0 and 1
    }


def test_the_partition_edges_are_every_edge_between_nearest_agents_of_a_brute_force():
    from coopsearch_agent.core.coverage.voronoi import GridSpec
    from coopsearch_tools.render_coverage import partition_edges

    rng = np.random.default_rng(5)
    grid = GridSpec(9, 13, 2.0)
    pts = rng.uniform(0.0, 26.0, (5, 2)) * (1.0, 18.0 / 26.0)
    yy, xx = np.mgrid[0:9, 0:13]
    centres = np.stack([(xx + 0.5) * 2.0, (yy + 0.5) * 2.0], axis=-1)
    own = np.argmin(((centres[:, :, None, :] - pts) ** 2).sum(-1), axis=-1)
    want = set()
    for r in range(9):
        for c in range(13):
            if c + 1 < 13 and own[r, c] != own[r, c + 1]:
                want.add((((c + 1) * 2.0, r * 2.0), ((c + 1) * 2.0, (r + 1) * 2.0)))
            if r + 1 < 9 and own[r, c] != own[r + 1, c]:
                want.add(((c * 2.0, (r + 1) * 2.0), ((c + 1) * 2.0, (r + 1) * 2.0)))
    got = partition_edges(pts, grid)
    assert len(got) == len(want) > 10
    assert {tuple(map(tuple, e)) for e in got.tolist()} == want


def test_hex_cells_at_inverts_the_grids_map_positions():
    from coopsearch_agent.core.hex.grid import HexGrid
    from coopsearch_tools.render_hex import cells_at

    grid, res = HexGrid(7, 5), 2.5
    cells = np.arange(grid.n_cells)
    xy = grid.map_xy(cells, res)
    np.testing.assert_array_equal(cells_at(grid, xy, res), cells)
    # within a fifth of a cell of its centre, a position is still the cell's
    nudged = xy + np.random.default_rng(1).uniform(-0.2, 0.2, xy.shape) * res
    np.testing.assert_array_equal(cells_at(grid, nudged, res), cells)
