"""Planar poses in the ``map`` frame and their quaternions (REP 103: x east, y north, yaw
counter-clockwise from x).

Messages carry a heading as a quaternion; every consumer reads it back with
:func:`yaw_from_quaternion`, and the in-process runner passes headings through the same round
trip (:func:`yaw_round_trip`), so the two drivers see the same bits.
"""

from __future__ import annotations

import math


def quaternion_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about z."""
    half = 0.5 * float(yaw)
    return 0.0, 0.0, math.sin(half), math.cos(half)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] in (-pi, pi] of the rotation ``(x, y, z, w)`` (the z-y'-x'' Euler angle about
    z), which need not be normalised: ``atan2(2 (w z + x y), w^2 + x^2 - y^2 - z^2)``.

    Raises ValueError for the zero quaternion (no direction)."""
    if not x * x + y * y + z * z + w * w > 0.0:
        raise ValueError(f'orientation {(x, y, z, w)} has no direction')
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def yaw_round_trip(yaw: float) -> float:
    """What a reader of a published heading gets back."""
    return yaw_from_quaternion(*quaternion_from_yaw(yaw))


def body_to_map(vx: float, vy: float, yaw: float) -> tuple[float, float]:
    """A body-frame velocity (e.g. an Odometry twist) in the map frame."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx - s * vy, s * vx + c * vy
