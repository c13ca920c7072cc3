"""The robot's state is judged, status after status: a stepped clock goes on, a restarted
robot (its state jumped further than its speed allows) ends the task, whether or not its
clock said so (agriq_drake/runtime/restarts.py, used by deploy)."""

import numpy as np
import pytest

from agriq_drake.params import load_robot_parameters
from agriq_drake.runtime.restarts import RestartWatch
from helpers.lcm_controller import HOUR, PERIOD, STOW, clock, run


def watched(stamps, arm_position=None):
    verdicts, watch = [], []

    def on_tick(control, context):
        if not watch:
            watch.append(RestartWatch(control.station.receivers, control.station.diagram, context,
                                      load_robot_parameters()))
        verdict = watch[0].check()
        if verdict is not None:
            verdicts.append(verdict)

    run(stamps, arm_position=arm_position, on_tick=on_tick)
    return verdicts


@pytest.mark.parametrize("step_s", [-HOUR, 1.0])
def test_a_stepped_clock_with_the_state_unchanged_goes_on(step_s):
    verdicts = watched(clock(100, step_at=50, step_s=step_s))
    assert len(verdicts) == 1, verdicts  # both streams jumped in the same tick: one line
    assert not verdicts[0].ends
    assert "the robot's state is continuous across it (a stepped clock): the task goes on" in verdicts[0].message


def test_a_restarted_robot_whose_arm_came_up_elsewhere_ends_the_task():
    stamps = clock(100)
    stamps[50:] = 1_000_000 + np.arange(50) * PERIOD * 1e6  # the robot side's clock from 1 s again
    elsewhere = STOW.copy()
    elsewhere[1] += 0.5
    verdicts = watched(stamps, arm_position=lambda k: STOW if k < 50 else elsewhere)
    assert len(verdicts) == 1 and verdicts[0].ends, verdicts
    message = verdicts[0].message
    assert message.startswith("KINOVA_JACO_STATUS: the robot's state jumped between two statuses (position[1] by "
                              "0.5 rad in "), message
    assert "a new stream (utime jumped" in message and message.endswith("the task ends here")


def test_a_robot_restarted_on_the_wall_clock_is_caught_by_its_state_alone():
    # drake-jaco-driver stamps gettimeofday(): a restarted driver's stream goes on in time.
    elsewhere = STOW.copy()
    elsewhere[3] -= 0.3
    verdicts = watched(clock(100), arm_position=lambda k: STOW if k < 50 else elsewhere)
    assert len(verdicts) == 1 and verdicts[0].ends, verdicts
    assert "position[3] by 0.3 rad in 0.01 s, at most 0.0563; the same stream)" in verdicts[0].message


def test_motion_at_the_rated_speed_and_a_continuous_joint_s_wrap_are_not_jumps():
    rate = np.radians(36.0)  # joint 2's rated speed, rad/s

    def moving(k):
        q = STOW.copy()
        q[1] += rate * PERIOD * k  # at the rated speed
        q[0] = (2 * np.pi - 0.1 + rate * PERIOD * k) % (2 * np.pi)  # a continuous joint, wrapped past a turn
        return q

    assert watched(clock(60), arm_position=moving) == []
