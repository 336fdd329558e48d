"""``coopsearch figure NAME [--out PNG]``: a figure of the thesis redrawn from our models.

* ``2-2``: scenario 1 vs 6 after a miss and a hit;
* ``ch5-cases``: the illustrative partitions of Figs 5-2 to 5-7 (two agents on a 15 x 11 hex
  grid); the cell counts per agent of every panel are printed.
"""

from __future__ import annotations

import argparse
import pathlib

HELP = 'draw a figure of the thesis (2-2: scenario 1 vs 6; ch5-cases: Figs 5-2 to 5-7)'

#: Figure name -> default output file.
FIGURES = {
    '2-2': pathlib.Path('docs/img/figure_2_2.png'),
    'ch5-cases': pathlib.Path('docs/img/results/ch5_cases.png'),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('name', choices=sorted(FIGURES))
    parser.add_argument('--out', type=pathlib.Path, default=None, help='PNG to write')


def main(args) -> int:
    out = args.out or FIGURES[args.name]
    if args.name == 'ch5-cases':
        from coopsearch_tools.hex_figures import figure_ch5_cases

        path, panels = figure_ch5_cases(out)
        for p in panels:
            if p.key == 'zeta':
                continue
            unc = '' if p.uncertainty is None else f', zeta per agent {list(p.uncertainty)}'
            note = f' ({p.note})' if p.note else ''
            print(f'{p.title}: cells per agent {list(p.counts)}{unc}{note}')
    else:
        from coopsearch_tools.figures import figure_2_2

        path = figure_2_2(out)
    print(f'figure: {path}')
    return 0
