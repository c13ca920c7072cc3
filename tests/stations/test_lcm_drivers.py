"""The emulator's drivers (agriq_drake.stations.lcm.drivers), each alone, and the
round trips between the controller's senders/receivers and the drivers'."""

import numpy as np
import pytest
from drake import lcmt_jaco_command
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator

from agriq_drake.lcmtypes import lcmt_agriq_base_command, lcmt_agriq_perception_request
from agriq_drake.stations.lcm import BaseStatusReceiver, JacoCommandSender, JacoStatusReceiver, TargetReceiver
from agriq_drake.stations.lcm.base import BaseCommandSender
from agriq_drake.stations.lcm.drivers import (ARM_COMMAND_EXPIRY, BASE_COMMAND_EXPIRY, KINOVA_BUFFER,
                                              BaseCommandReceiver, BaseStatusSender, JacoCommandReceiver,
                                              JacoStatusSender, PerceptionRequestReceiver, PerceptionRequestSender,
                                              TargetSender)

Q = np.radians([10, 150, 20, 100, 30, 120, 40])
V = np.array([0.1, -0.2, 0.3, -0.1, 0.2, 0.05, -0.3])


def evaluated(system, port, **inputs):
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    return system.GetOutputPort(port).Eval(context)


def jaco_command(utime, position=Q, velocity=V):
    sender = JacoCommandSender()
    context = sender.CreateDefaultContext()
    sender.GetInputPort("position").FixValue(context, position)
    sender.GetInputPort("velocity").FixValue(context, velocity)
    sender.GetInputPort("time").FixValue(context, [utime / 1e6])
    return sender.GetOutputPort("lcmt_jaco_command").Eval(context)


@pytest.mark.parametrize("driver, expiry", [({}, KINOVA_BUFFER),
                                            ({"expiry": ARM_COMMAND_EXPIRY, "ordered": True}, ARM_COMMAND_EXPIRY)],
                         ids=["drake-jaco-driver and the arm's buffer", "rule A4"])
def test_the_arm_driver_streams_the_command_and_the_arm_stops_after_the_expiry(driver, expiry):
    dut = JacoCommandReceiver(**driver)
    context = dut.CreateDefaultContext()
    simulator = Simulator(dut, context)
    dut.get_input_port(0).FixValue(context, jaco_command(10_000))
    simulator.Initialize()
    np.testing.assert_allclose(dut.GetOutputPort("arm.velocity_commanded").Eval(context), V)
    np.testing.assert_allclose(dut.GetOutputPort("arm.position_commanded").Eval(context), Q)
    simulator.AdvanceTo(expiry * 0.9)
    np.testing.assert_allclose(dut.GetOutputPort("arm.velocity_commanded").Eval(context), V)
    simulator.AdvanceTo(expiry * 1.1)  # no newer command: the arm stops on its own
    np.testing.assert_array_equal(dut.GetOutputPort("arm.velocity_commanded").Eval(context), np.zeros(7))
    dut.get_input_port(0).FixValue(context, jaco_command(20_000, velocity=-V))  # commands resume
    np.testing.assert_allclose(dut.GetOutputPort("arm.velocity_commanded").Eval(context), -V)


def test_the_kinova_driver_executes_an_older_command_the_contract_s_driver_refuses():
    """drake-jaco-driver's HandleCommandMessage reads no utime: what arrives is executed."""
    results = {}
    for name, driver in (("kinova", {}), ("contract", {"expiry": ARM_COMMAND_EXPIRY, "ordered": True})):
        dut = JacoCommandReceiver(**driver)
        context = dut.CreateDefaultContext()
        dut.get_input_port(0).FixValue(context, jaco_command(20_000))
        dut.ExecuteForcedEvents(context)
        dut.get_input_port(0).FixValue(context, jaco_command(10_000, velocity=-V))  # older, and different
        results[name] = np.array(dut.GetOutputPort("arm.velocity_commanded").Eval(context))
    np.testing.assert_allclose(results["kinova"], -V)
    np.testing.assert_allclose(results["contract"], V)


def test_the_arm_driver_refuses_a_malformed_command_and_treats_it_as_absent():
    dut = JacoCommandReceiver()
    context = dut.CreateDefaultContext()
    bad = jaco_command(10_000)
    bad.num_joints = 6
    dut.get_input_port(0).FixValue(context, bad)
    np.testing.assert_array_equal(dut.GetOutputPort("arm.velocity_commanded").Eval(context), np.zeros(7))
    assert dut.rejections(context) == 1 and dut.last_rejection(context).startswith("num_joints: expected 7")
    nan = lcmt_jaco_command()
    nan.utime, nan.num_joints, nan.num_fingers = 5, 7, 3
    nan.joint_position, nan.joint_velocity = list(Q), [float("nan")] + [0.0] * 6
    nan.finger_position = nan.finger_velocity = [0.0] * 3
    dut.get_input_port(0).FixValue(context, nan)
    assert dut.last_rejection(context).startswith("joint_velocity[0]: expected a finite number")
    np.testing.assert_array_equal(dut.GetOutputPort("arm.velocity_commanded").Eval(context), np.zeros(7))


def test_the_base_driver_stops_wheels_and_pitch_after_100_ms():
    message = evaluated(BaseCommandSender(), "lcmt_agriq_base_command",
                        **{"base.wheel_velocity_commanded": [1.0, 2.0], "base.pitch_rate_commanded": [0.05]})
    dut = BaseCommandReceiver()
    context = dut.CreateDefaultContext()
    dut.get_input_port(0).FixValue(context, message)
    simulator = Simulator(dut, context)
    simulator.Initialize()
    np.testing.assert_allclose(dut.GetOutputPort("base.wheel_velocity_commanded").Eval(context), [1.0, 2.0])
    np.testing.assert_allclose(dut.GetOutputPort("base.pitch_rate_commanded").Eval(context), [0.05])
    simulator.AdvanceTo(BASE_COMMAND_EXPIRY * 1.05)
    np.testing.assert_array_equal(dut.GetOutputPort("base.wheel_velocity_commanded").Eval(context), [0.0, 0.0])
    np.testing.assert_array_equal(dut.GetOutputPort("base.pitch_rate_commanded").Eval(context), [0.0])
    bad = lcmt_agriq_base_command()
    bad.utime, bad.left_wheel_velocity = 10**9, float("inf")
    dut.get_input_port(0).FixValue(context, bad)
    assert dut.last_rejection(context).startswith("left_wheel_velocity: expected a finite number")


def test_jaco_status_round_trip():
    fingers = np.array([0.0, 0.7, 1.34])  # rad: open, half closed, closed
    message = evaluated(JacoStatusSender(), "lcmt_jaco_status",
                        **{"arm.position_measured": Q, "arm.velocity_measured": V,
                           "hand.finger_position_measured": fingers})
    # On the wire in the driver's units: Drake's kFingerUrdfToSdk = 118.68 / 1.34.
    np.testing.assert_allclose(message.finger_position, fingers * 118.68 / 1.34)
    dut = JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    dut.get_input_port(0).FixValue(context, message)
    np.testing.assert_allclose(dut.GetOutputPort("position_measured").Eval(context), Q)
    np.testing.assert_allclose(dut.GetOutputPort("velocity_measured").Eval(context), V)
    np.testing.assert_allclose(dut.GetOutputPort("finger_position_measured").Eval(context), fingers)
    assert dut.GetOutputPort("valid").Eval(context)[0] == 1.0


def test_jaco_status_carries_the_torques_and_finger_rates_as_the_driver_does():
    tau, rates = np.linspace(-6.0, 6.0, 7), np.array([0.5, 0.0, -1.0])
    message = evaluated(JacoStatusSender(), "lcmt_jaco_status",
                        **{"arm.position_measured": Q, "arm.velocity_measured": V,
                           "hand.finger_position_measured": np.zeros(3), "arm.torque_measured": tau,
                           "hand.finger_velocity_measured": rates})
    np.testing.assert_allclose(message.joint_torque, tau)
    np.testing.assert_allclose(message.finger_velocity, rates * 118.68 / 1.34)  # the driver's units, as positions
    # What the emulation does not simulate goes as 0, as before.
    assert not any(message.joint_torque_external) and not any(message.joint_current)
    assert not any(message.finger_torque) and not any(message.finger_current)
    dut = JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    dut.get_input_port(0).FixValue(context, message)
    np.testing.assert_allclose(dut.GetOutputPort("torque_measured").Eval(context), tau)
    np.testing.assert_allclose(dut.GetOutputPort("finger_velocity_measured").Eval(context), rates)


def test_base_status_integrates_wheel_angles_and_round_trips():
    sender = BaseStatusSender(period=0.01)
    context = sender.CreateDefaultContext()
    sender.GetInputPort("base.wheel_velocity_measured").FixValue(context, [1.0, -2.0])
    sender.GetInputPort("base.articulation_measured").FixValue(context, [0.1])
    sender.GetInputPort("base.pitch_measured").FixValue(context, [0.2])
    simulator = Simulator(sender, context)
    simulator.AdvanceTo(0.5)
    message = sender.GetOutputPort("lcmt_agriq_base_status").Eval(context)
    assert message.left_wheel_angle == pytest.approx(0.5, abs=0.011)
    assert message.right_wheel_angle == pytest.approx(-1.0, abs=0.021)
    dut = BaseStatusReceiver()
    receiver_context = dut.CreateDefaultContext()
    dut.get_input_port(0).FixValue(receiver_context, message)
    np.testing.assert_allclose(dut.GetOutputPort("base.wheel_velocity_measured").Eval(receiver_context), [1.0, -2.0])
    np.testing.assert_allclose(dut.GetOutputPort("base.articulation_measured").Eval(receiver_context), [0.1])
    np.testing.assert_allclose(dut.GetOutputPort("base.pitch_measured").Eval(receiver_context), [0.2])


def test_target_round_trip_keeps_the_pose_and_the_id():
    X = RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.4, -0.5, 0.6])
    message = evaluated(TargetSender(), "lcmt_agriq_target", **{"perception.X_RT": X, "perception.target_id": [3.0]})
    dut = TargetReceiver()
    context = dut.CreateDefaultContext()
    dut.get_input_port(0).FixValue(context, message)
    np.testing.assert_allclose(dut.GetOutputPort("perception.X_RT").Eval(context).GetAsMatrix4(), X.GetAsMatrix4(),
                               atol=1e-12)
    assert dut.GetOutputPort("perception.target_id").Eval(context)[0] == 3.0
    none = evaluated(TargetSender(), "lcmt_agriq_target",
                     **{"perception.X_RT": RigidTransform(), "perception.target_id": [float("nan")]})
    assert none.target_id == -1


@pytest.mark.parametrize("request_value, sent", [(3.0, 3), (0.0, 0), (float("nan"), 0), (-2.0, 0), (1.5, 0)])
def test_perception_request_round_trip_sends_nothing_it_cannot_mean(request_value, sent):
    message = evaluated(PerceptionRequestSender(), "lcmt_agriq_perception_request",
                        **{"perception.request": [request_value]})
    assert message.request == sent
    dut = PerceptionRequestReceiver()
    context = dut.CreateDefaultContext()
    message.utime = 1
    dut.get_input_port(0).FixValue(context, message)
    assert dut.GetOutputPort("perception.request").Eval(context)[0] == float(sent)


def test_a_negative_perception_request_on_the_wire_is_refused():
    message = lcmt_agriq_perception_request()
    message.utime, message.request = 1, -4
    dut = PerceptionRequestReceiver()
    context = dut.CreateDefaultContext()
    dut.get_input_port(0).FixValue(context, message)
    assert dut.last_rejection(context).startswith("request: expected an integer >= 0")
    assert dut.GetOutputPort("perception.request").Eval(context)[0] == 0.0


def test_bad_expiry_is_named():
    with pytest.raises(ValueError, match=r"expiry: expected a finite time > 0 s, received 0.0"):
        JacoCommandReceiver(expiry=0.0)


def test_the_estop_receiver_passes_stop_and_reset_and_refuses_anything_else():
    from agriq_drake.stations.lcm.estop import EstopReceiver, make_estop

    dut = EstopReceiver()
    context = dut.CreateDefaultContext()
    assert dut.GetOutputPort("safety.estop").Eval(context)[0] == 0.0  # none yet
    dut.get_input_port(0).FixValue(context, make_estop(5))
    assert dut.GetOutputPort("safety.estop").Eval(context)[0] == 1.0
    dut.ExecuteForcedEvents(context)  # a step: the stop is committed
    bad = make_estop(6)
    bad.command = 3
    dut.get_input_port(0).FixValue(context, bad)
    assert dut.last_rejection(context) == "command: expected 1 (stop) or 2 (reset), received 3"
    assert dut.GetOutputPort("safety.estop").Eval(context)[0] == 1.0  # the stop stands
