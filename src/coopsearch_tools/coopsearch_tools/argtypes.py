"""argparse ``type=`` validators for every verb: bad input is refused before anything runs.

Each raises :class:`argparse.ArgumentTypeError` with the allowed range, which argparse prints
after the option's name (``argument --runs: must be a positive integer, got 0``) before exiting
with status 2.
"""

from __future__ import annotations

import argparse
import math
import pathlib


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be a positive integer, got {text!r}') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be a positive integer, got {value}')
    return value


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text!r}') from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f'must be > 0, got {text}')
    return value


def existing_file(text: str) -> pathlib.Path:
    path = pathlib.Path(text)
    if not path.is_file():
        raise argparse.ArgumentTypeError(f'{text}: no such file')
    return path


def domain_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'must be an integer in [0, 101], got {text!r}') from None
    if not 0 <= value <= 101:
        raise argparse.ArgumentTypeError(f'must be an integer in [0, 101], got {value}')
    return value


#: Largest seed a mission takes (``seed`` is a 32-bit unsigned integer in the schema).
MAX_SEED = 2**32 - 1


def non_negative_int(text: str) -> int:
    """A seed or a count that may be zero: an integer in [0, MAX_SEED]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'must be an integer in [0, {MAX_SEED}], got {text!r}'
        ) from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f'must be an integer in [0, {MAX_SEED}], got {value}')
    return value


def int_in(low: int, high: int):
    """A ``type=`` validator for an integer in [low, high] (its name shows in argparse errors)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f'must be an integer in [{low}, {high}], got {text!r}'
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f'must be an integer in [{low}, {high}], got {value}')
        return value

    parse.__name__ = f'integer in [{low}, {high}]'
    return parse
