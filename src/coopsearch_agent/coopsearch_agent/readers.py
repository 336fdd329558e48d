"""Readers of coopsearch messages that touch attributes only: they work for rclpy messages and
for messages a bag reader (``rosbags``) deserialised alike, and import no message class, so
results can be rebuilt from a bag without a sourced workspace."""

from __future__ import annotations

import numpy as np


class ConversionError(ValueError):
    """A message the cores must not see; the text says which field is wrong."""


def belief_layers(msg) -> np.ndarray:
    """``(n_layers, height, width)`` float32 maps of a ``coopsearch_msgs/msg/BeliefMap``."""
    data = np.asarray(msg.data, dtype=np.float32)
    return data.reshape(len(msg.layer_names), msg.height, msg.width)
