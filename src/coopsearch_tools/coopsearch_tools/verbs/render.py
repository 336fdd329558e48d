"""``coopsearch render BAG --out mission.gif|mp4 [--fps N]``: animate a recorded mission.

Any chapter: a chapter 2-3 search, a chapter 4 search and service coverage, a chapter 5 hex
grid or a chapter 6 continuous Voronoi search, told by the bag's topics.  The drawing is
:mod:`coopsearch_tools.render`'s (and its ``render_coverage``, ``render_hex`` and
``render_vorsearch``); this verb checks the arguments (argparse ``type=`` validators: a bad one
exits with status 2 naming it before the bag is read) and reports the result.
"""

from __future__ import annotations

import argparse
import pathlib
import sys

from coopsearch_tools import render
from coopsearch_tools.argtypes import int_in, non_negative_int

HELP = 'animate a recorded mission of any chapter (GIF, or MP4 with imageio-ffmpeg)'


def _argtype(check, name: str):
    """An argparse ``type=`` from one of render's checks (ValueError -> its message)."""

    def parse(text: str):
        try:
            return check(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).split(': ', 1)[-1]) from None

    parse.__name__ = name
    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # checked when the verb runs, not here: a README line must parse where no bag exists yet
    parser.add_argument(
        'bag',
        type=pathlib.Path,
        help='a run folder of `coopsearch launch`, or its bag/ (chapters 5 and 6 also read '
        'the config.yaml beside the bag)',
    )
    parser.add_argument(
        '--out',
        type=_argtype(render.check_out, 'out'),
        required=True,
        help=f'animation to write ({" or ".join(render.FORMATS)})',
    )
    lo, hi = render.FPS_RANGE
    parser.add_argument(
        '--fps',
        type=_argtype(render.check_fps, 'fps'),
        default=render.DEFAULT_FPS,
        help=f'frames (mission steps) per second, in [{lo}, {hi}] (default {render.DEFAULT_FPS})',
    )
    w, h = render.DEFAULT_SIZE
    parser.add_argument(
        '--size',
        type=_argtype(render.check_size, 'size'),
        default=render.DEFAULT_SIZE,
        help=f'frame size WxH [px], even (default {w}x{h})',
    )
    parser.add_argument(
        '--frame-png', default=None, help='also write one frame as a PNG (the last by default)'
    )
    parser.add_argument(
        '--frame-step',
        type=non_negative_int,
        default=None,
        help='the step of the --frame-png frame (chapter 4: the k-th /metrics/coverage '
        'record; chapter 6: the scan)',
    )
    parser.add_argument(
        '--map-agent',
        type=int_in(1, 64),
        default=1,
        help="whose map is drawn, a search agent of chapters 2-4 (default agent 1's)",
    )


def main(args) -> int:
    try:
        n = render.render(
            args.bag,
            args.out,
            fps=args.fps,
            size=args.size,
            frame_png=args.frame_png,
            frame_step=args.frame_step,
            map_agent=args.map_agent,
            progress=True,
        )
    except ValueError as exc:
        print(f'coopsearch render: {exc}', file=sys.stderr)
        return 2
    extra = f' and {args.frame_png}' if args.frame_png else ''
    print(f'render: {args.out} ({n} frames, {args.fps} fps){extra}')
    return 0
