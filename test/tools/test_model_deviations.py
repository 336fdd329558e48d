"""``coopsearch deviations`` (coopsearch_tools.model_deviations): the numbers docs/models.md
quotes are what the command prints at its documented settings, and the measurement itself
tells an exact rule from an approximate one."""

import argparse
import json
import pathlib
import re

import numpy as np
import pytest

from coopsearch_tools import model_deviations as D

REPO = pathlib.Path(__file__).resolve().parents[2]
DOCS = REPO / 'docs' / 'models.md'

#: The table prints three significant digits: half a unit in the third digit, relative.
PRINTED_RTOL = 5e-3


def parse(argv):
    parser = argparse.ArgumentParser(prog='coopsearch deviations')
    D.add_arguments(parser)
    return parser.parse_args(argv)


def documented() -> dict:
    """The measured-deviations table of docs/models.md: {case: (setting, max, p95, median, n)}."""
    rows = re.findall(
        r'^\| `([^`]+)` \| (\d+) \| ([^|]+) \| ([^ |]+) \| ([^ |]+) \| ([^ |]+) \| (\d+) \|$',
        DOCS.read_text(),
        re.M,
    )
    return {
        name: (int(sc), setting, float(mx), float(p95), float(med), int(n))
        for name, sc, setting, mx, p95, med, n in rows
    }


def test_docs_quote_what_the_command_prints_at_its_defaults(tmp_path, capsys):
    out = tmp_path / 'deviations.json'
    got = D.run(parse(['--json', str(out)]))
    doc = documented()
    assert list(doc) == list(D.CASE_NAMES)  # every case, in the command's order
    for name, (scenario, setting, mx, p95, med, n) in doc.items():
        r = got['cases'][name]
        assert (r['scenario'], r['description'], r['n']) == (scenario, setting, n), name
        for key, want in (('max', mx), ('p95', p95), ('median', med)):
            assert r[key] == pytest.approx(want, rel=PRINTED_RTOL, abs=1e-12), (name, key)
    assert 'coopsearch deviations' in DOCS.read_text()
    assert json.loads(out.read_text()) == got
    printed = capsys.readouterr().out
    assert all(re.search(rf'^{re.escape(name)} ', printed, re.M) for name in D.CASE_NAMES)


def test_the_configuration_is_recorded():
    got = D.run(parse(['--trials', '2', '--readings', '1', '--seed', '7', '--cases', 's3']))
    assert got['config'] == {
        'trials': 2,
        'readings': 1,
        'seed': 7,
        'form': 'relative',
        'shape': [3, 3],
        'cases': {
            's3': {
                'scenario': 3,
                'prior_low': 0.05,
                'prior_high': 0.5,
                'gamma': 0.9,
                'epsilon': 0.1,
            }
        },
    }
    assert list(got['cases']) == ['s3'] and got['cases']['s3']['n'] == 2 * 1 * 9


def test_seeded_and_independent_of_the_other_cases():
    one = D.run(parse(['--trials', '5', '--cases', 's9-m1.0-c0.85']))['cases']
    both = D.run(parse(['--trials', '5', '--cases', 's3', 's9-m1.0-c0.85']))['cases']
    other = D.run(parse(['--trials', '5', '--seed', '1', '--cases', 's9-m1.0-c0.85']))['cases']
    assert one['s9-m1.0-c0.85'] == both['s9-m1.0-c0.85']
    assert other['s9-m1.0-c0.85'] != one['s9-m1.0-c0.85']


def test_an_exact_rule_measures_zero_and_an_approximate_one_does_not():
    """Scenario 8 with two disjoint regions is exact for the first reading only: after one
    reading the error is rounding, after five it is the coupling of the maps."""
    case = D.CASES[D.CASE_NAMES.index('s8-two-regions')]
    first = D.measure(case, np.random.default_rng(3), 40, 1)
    assert first['n'] == 40 * 2 * 9 and first['max'] < 1e-12
    later = D.measure(case, np.random.default_rng(3), 40, 5)
    assert later['max'] > 1e-3


@pytest.mark.parametrize(
    'argv',
    [
        pytest.param(['--trials', '0'], id='trials'),
        pytest.param(['--readings', '-1'], id='readings'),
        pytest.param(['--seed', '-1'], id='seed'),
        pytest.param(['--cases', 's11'], id='case'),
        pytest.param(['--form', 'dense'], id='form'),
    ],
)
def test_bad_arguments_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        parse(argv)
    assert exc.value.code == 2
    assert f'argument {argv[0]}' in capsys.readouterr().err
