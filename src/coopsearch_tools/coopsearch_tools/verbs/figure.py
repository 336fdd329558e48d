"""``coopsearch figure 2-2 [--out PNG]``: a figure of the thesis redrawn from our models."""

from __future__ import annotations

import argparse
import pathlib

HELP = "draw a figure of the thesis (2-2: scenario 1 vs 6 after a miss and a hit)"

#: Figure name -> default output file.
FIGURES = {'2-2': pathlib.Path('docs/img/figure_2_2.png')}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('name', choices=sorted(FIGURES))
    parser.add_argument('--out', type=pathlib.Path, default=None, help='PNG to write')


def main(args) -> int:
    from coopsearch_tools.figures import figure_2_2

    path = figure_2_2(args.out or FIGURES[args.name])
    print(f'figure: {path}')
    return 0
