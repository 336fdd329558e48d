"""Checks across keys that keep the models usable: an informative sensor, disjoint regions."""

import pytest

from coopsearch_agent.core.mission.schema import MissionError, parse_mission


@pytest.mark.parametrize(
    'raw, expected',
    [
        pytest.param(
            {'sensor': {'gamma': 0.5, 'epsilon': 0.5}},
            'sensor.epsilon: a detection must be likelier at a target than elsewhere; '
            'must be in [0, sensor.gamma = 0.5), got 0.5',
            id='uninformative',
        ),
        pytest.param(
            {
                'sensor': {
                    'model': 'categorical',
                    'confusion': [[0.5, 0.25, 0.25], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5]],
                },
                'belief': {'scenario': 10},
                'targets': {'count': 2, 'virtual': False},
            },
            'sensor.confusion: the mean correct-type rate 0.5 must exceed the false '
            'alarm rate 1 - confusion[0][0] = 0.5 (an uninformative sensor)',
            id='uninformative-categorical',
        ),
        pytest.param(
            {'targets': {'count': 2, 'regions': [[0, 0, 5, 5], [4, 4, 5, 5]]}},
            'targets.regions[1]: overlaps targets.regions[0]; with a known number of '
            'targets the regions must be disjoint (Remark 2 of 2.2.1.2)',
            id='overlap',
        ),
    ],
)
def test_refused(raw, expected):
    with pytest.raises(MissionError) as info:
        parse_mission(raw)
    assert str(info.value) == expected


def test_touching_regions_and_unknown_number_overlaps_are_fine():
    parse_mission({'targets': {'count': 2, 'regions': [[0, 0, 5, 5], [5, 0, 5, 5]]}})
    parse_mission(
        {
            'targets': {'count': 2, 'regions': [[0, 0, 5, 5], [4, 4, 5, 5]]},
            'belief': {'scenario': 2},
        }
    )
    parse_mission({'sensor': {'gamma': 0.51, 'epsilon': 0.5}})
