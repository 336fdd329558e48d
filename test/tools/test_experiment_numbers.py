"""The experiments give the numbers they gave before the tools were reorganised.

``RECORDED`` was produced by the tree of commit 9488522 (the commit before the move into
``experiments/``), built with ``git archive 9488522`` and run as

    PYTHONPATH=<tree>/src/coopsearch_agent:<tree>/src/coopsearch_sim:<tree>/src/coopsearch_tools \
        .venv/bin/python -m coopsearch_tools.cli experiment NAME --runs 2 --jobs 1

(``--runs 1`` for ch3-table31), reading each run's CSV in ``runs/``.  The rows marked ``*``
were recorded again, with the same command, from the tree that conditions the planner's
virtual-target map on the declared targets' cells (``belief.scenario.condition_virtual``) and
plans ``full`` cooperation as a central controller (``planner.plan_central``): deliberate
changes of the model, which change every run after its first declaration and the fully
cooperative variant; again when ``ch3_probabilistic.yaml`` took the thesis's one start pose
and the sequential decision order (every ``ch3-probabilistic`` and ``ch3-table31`` row); and
from the same trees for the variants they added (the geometric delay
experiment in the 80x80 setting, the estimated compensation, the one-look sensor).  Every other
row is still the 9488522 tree's (the probabilistic delay rows under their new experiment name,
``ch3-delay-probabilistic``: the same mission file and variants).  Per run: the last step,
the truly and falsely found targets and the distinct cells covered at that step, the found
targets and the cells covered summed over every step (so that a change at any step shows), and
the team's uncertainty at the end (uncertainty metric only).  Nothing here comes from the code
under test.
"""

import pytest

from coopsearch_tools.experiments.run import run_one

# (experiment, variant, seed, last step, found true, found false, cells covered,
#  sum over steps of found true, sum over steps of cells covered, final team uncertainty)
RECORDED = [
    ('ch3-geometric', 'cooperative (geometric)', 0, 25, 0, 0, 540, 0, 7135, None),
    ('ch3-geometric', 'cooperative (geometric)', 1, 25, 0, 0, 513, 0, 6810, None),
    ('ch3-geometric', 'geometric, K = 2 (stronger discount)', 0, 25, 0, 0, 540, 0, 7135, None),
    ('ch3-geometric', 'geometric, K = 2 (stronger discount)', 1, 25, 0, 0, 513, 0, 6810, None),
    ('ch3-geometric', 'intent sharing (ours)', 0, 25, 0, 0, 494, 0, 6540, None),
    ('ch3-geometric', 'intent sharing (ours)', 1, 25, 0, 0, 490, 0, 6983, None),
    ('ch3-geometric', 'non-cooperative', 0, 25, 0, 0, 306, 0, 4645, None),
    ('ch3-geometric', 'non-cooperative', 1, 25, 1, 0, 310, 4, 4807, None),
    (
        'ch3-geometric-uncertainty',
        'cooperative (geometric)',
        0,
        25,
        0,
        0,
        577,
        0,
        7294,
        119.52190000000002,
    ),
    ('ch3-geometric-uncertainty', 'cooperative (geometric)', 1, 25, 0, 0, 515, 0, 6915, 106.2379),
    (
        'ch3-geometric-uncertainty',
        'non-cooperative',
        0,
        25,
        0,
        0,
        390,
        0,
        5254,
        121.06729000000001,
    ),
    ('ch3-geometric-uncertainty', 'non-cooperative', 1, 25, 0, 0, 348, 0, 4953, 106.2836623),
    ('ch3-probabilistic', 'cooperative (probabilistic)', 0, 30, 0, 0, 187, 0, 3069, None),  # *
    ('ch3-probabilistic', 'cooperative (probabilistic)', 1, 30, 1, 1, 159, 18, 2421, None),  # *
    ('ch3-probabilistic', 'intent sharing (ours)', 0, 30, 1, 0, 184, 5, 2996, None),  # *
    ('ch3-probabilistic', 'intent sharing (ours)', 1, 30, 0, 0, 171, 0, 2805, None),  # *
    ('ch3-probabilistic', 'non-cooperative', 0, 30, 1, 0, 177, 5, 2470, None),  # *
    ('ch3-probabilistic', 'non-cooperative', 1, 30, 1, 0, 136, 12, 1845, None),  # *
    ('ch3-delay', 'geometric, d=0', 0, 25, 0, 0, 540, 0, 7135, None),  # *
    ('ch3-delay', 'geometric, d=2, none compensation', 0, 25, 0, 0, 432, 0, 5791, None),  # *
    ('ch3-delay', 'geometric, d=2, known compensation', 0, 25, 0, 0, 404, 0, 5817, None),  # *
    ('ch3-delay', 'geometric, d=4, estimated compensation', 0, 25, 0, 0, 441, 0, 5831, None),  # *
    (
        'ch3-delay-probabilistic',
        'probabilistic, d=4, estimated compensation',
        0,
        30,
        1,
        0,
        191,
        4,
        3023,
        None,
    ),  # *
    ('ch3-table31', 'non-cooperative, one look (ours)', 0, 67, 4, 0, 210, 94, 6254, None),  # *
    ('ch3-table31', 'fully cooperative, one look (ours)', 0, 42, 4, 0, 261, 52, 5681, None),  # *
    ('ch3-delay-probabilistic', 'probabilistic, d=0', 0, 30, 1, 0, 192, 8, 3103, None),
    (
        'ch3-delay-probabilistic',
        'probabilistic, d=4, none compensation',
        0,
        30,
        0,
        0,
        206,
        0,
        3095,
        None,
    ),
    (
        'ch3-delay-probabilistic',
        'probabilistic, d=4, known compensation',
        0,
        30,
        1,
        0,
        191,
        4,
        3023,
        None,
    ),
    ('ch3-table31', 'geometric', 0, 71, 4, 0, 339, 128, 14215, None),  # *
    ('ch3-table31', 'probabilistic', 0, 70, 4, 0, 324, 82, 13585, None),  # *
    ('ch3-table31', 'fully cooperative', 0, 59, 4, 0, 321, 49, 10569, None),  # *
    ('ch3-table31', 'joint tree (T=3, ours)', 0, 50, 4, 0, 288, 56, 8101, None),  # *
    ('ch3-table31', 'non-cooperative', 0, 46, 4, 0, 245, 31, 5950, None),  # *
    ('ch3-table31', 'intent sharing (ours)', 0, 62, 4, 0, 349, 85, 12121, None),  # *
]


@pytest.mark.parametrize(
    'exp_name,label,seed,steps,found,false,covered,found_sum,covered_sum,uncertainty',
    [pytest.param(*row, id=f'{row[0]}/{row[1]}/seed{row[2]}') for row in RECORDED],
)
def test_run_gives_the_recorded_numbers(
    exp_name, label, seed, steps, found, false, covered, found_sum, covered_sum, uncertainty
):
    row = run_one((exp_name, label, seed))
    assert row['steps'] == steps
    assert len(row['found_true']) == len(row['coverage']) == steps + 1
    assert (row['found_true'][-1], row['found_false'][-1], row['coverage'][-1]) == (
        found,
        false,
        covered,
    )
    assert (sum(row['found_true']), sum(row['coverage'])) == (found_sum, covered_sum)
    if uncertainty is None:
        assert row['uncertainty'] == []
    else:
        # the same products of the same factors in the same order: equal to the last bit
        assert row['uncertainty'][-1] == uncertainty
