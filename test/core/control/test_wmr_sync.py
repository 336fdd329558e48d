"""The wheeled robot's lockstep pairing and realtime driver, without ROS (wmr_sync)."""

import numpy as np
from numpy.testing import assert_array_equal

from coopsearch_agent.core.control.dfl import DflController
from coopsearch_agent.core.control.wmr_sync import (
    MAX_BUFFERED,
    AccelCommand,
    LockstepPairing,
    OdomSample,
    RealtimeDriver,
    SyncConfig,
)

DT_NS = 100_000_000
CFG = SyncConfig(dt_s=0.1, cmd_timeout_s=0.3, substeps=10, resync_from_odom=False)


def _core(substeps=10):
    return DflController(
        xi0=0.05, xi_min=0.02, v_max=0.5, w_max=3.0, cmd_timeout_s=0.3, substeps=substeps
    )


def test_a_command_waits_for_the_odometry_of_its_stamp_in_either_order():
    for first in ('accel', 'odom'):
        pairing, ref = LockstepPairing(_core(), CFG), _core()
        cmd, odom = AccelCommand(5 * DT_NS, 0.3, -0.1), OdomSample(5 * DT_NS, 0.4, 0.0)
        out = []
        for item in (cmd, odom) if first == 'accel' else (odom, cmd):
            add = pairing.add_accel if item is cmd else pairing.add_odom
            batches, drops = add(item)
            out += batches
            assert drops == []
        (batch,) = out
        assert_array_equal(batch.commands, ref.step((0.3, -0.1), 0.4, 0.1))
        assert batch.stamps_ns == tuple(5 * DT_NS + j * DT_NS // 10 for j in range(10))


def test_pairing_keeps_its_buffers_bounded():
    pairing = LockstepPairing(_core(), CFG)
    drops = []
    for k in range(MAX_BUFFERED + 5):  # commands far ahead of any odometry
        drops += pairing.add_accel(AccelCommand(k * DT_NS, 0.0, 0.0))[1]
    assert len(pairing.buffered[1]) == MAX_BUFFERED
    assert drops == ['accel_cmd: buffer full'] * 5


def test_odometry_far_past_the_newest_command_brakes():
    pairing = LockstepPairing(_core(), CFG)
    pairing.add_odom(OdomSample(0, 0.0, 0.0))
    batches, _ = pairing.add_odom(OdomSample(4 * DT_NS, 0.0, 0.0))  # 0.4 s > 0.3 s
    (batch,) = batches
    assert batch.braked and not np.any(batch.commands)


def test_realtime_driver_brakes_after_the_timeout_and_never_repeats():
    driver = RealtimeDriver(_core(substeps=1), SyncConfig(0.1, 0.3, 10, False))
    assert driver.tick(0) is None  # nothing before a command and odometry
    driver.add_odom(OdomSample(0, 0.0, 0.0))
    driver.add_accel(AccelCommand(0, 0.5, 0.0), now_ns=0)
    assert not driver.tick(100_000_000).braked
    late = driver.tick(400_000_000)
    assert late.braked and not np.any(late.commands)
