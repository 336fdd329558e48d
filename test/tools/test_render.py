"""`coopsearch render`'s argument checks, its refusals and the parts of its bag reading that
need no recorded mission (ROS-free: bags here are written with rosbags and standard types).

The render of a launched mission's bag is tested in test/system/test_viewer_and_render.py."""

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
    'topic,what',
    [
        ('/metrics/coverage', 'chapter 4'),
        ('/metrics/hex', 'chapter 5'),
        ('/metrics/vorsearch', 'chapter 6'),
    ],
)
def test_bags_of_chapters_4_to_6_are_refused_naming_what_is_supported(tmp_path, topic, what):
    _bag(tmp_path / 'bag', ['/mission/status', '/agent_1/belief', topic])
    with pytest.raises(ValueError, match=rf'BAG: .* is the bag of a {what} .*mission \({topic}\)'
                       r'; render draws the chapter 2-3 search missions'):  # fmt: skip
        render.render(tmp_path, tmp_path / 'm.gif')  # the run folder: its bag/ is found
    assert not (tmp_path / 'm.gif').exists()


@pytest.mark.parametrize(
    'present,missing',
    [
        (['/chatter'], '/mission/status'),
        (['/mission/status', '/agent_2/belief'], '/agent_1/belief'),
    ],
)
def test_a_bag_without_the_topics_render_needs_is_refused_naming_them(tmp_path, present, missing):
    bag = _bag(tmp_path / 'bag', present)
    with pytest.raises(ValueError, match=f'BAG: {bag} has no {missing} topic'):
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
