"""The LCM adapters alone: senders, validating receivers and the tolerant subscriber (memq:// only)."""

import math

import numpy as np
import pytest
from drake import lcmt_jaco_command, lcmt_jaco_status
from hypothesis import given, settings
from hypothesis import strategies as st
from pydrake.common.value import AbstractValue
from pydrake.lcm import DrakeLcm
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

import agriq_drake.stations.lcm as mut
from agriq_drake.lcmtypes import (
    AGRIQ_BASE_COMMAND,
    KINOVA_JACO_COMMAND,
    KINOVA_JACO_STATUS,
    lcmt_agriq_base_command,
    lcmt_agriq_target,
)
from helpers.messages import base_status, jaco_status

def X_RT_example():
    return RigidTransform(RollPitchYaw(0.3, -0.2, 1.1), [0.45, -0.1, 0.3])


def target(utime=10_000, X_RT=None, **overrides):
    X_RT = X_RT_example() if X_RT is None else X_RT
    message = lcmt_agriq_target()
    message.utime = utime
    message.target_id = 2
    message.frame_name = "arm_base"
    message.position = list(X_RT.translation())
    message.quaternion = list(X_RT.rotation().ToQuaternion().wxyz())
    for field, value in overrides.items():
        setattr(message, field, value)
    return message


def receive(dut, context, message, time=None):
    """Present ``message`` on the receiver's input and commit, as one simulator step would."""
    if time is not None:
        context.SetTime(time)
    dut.get_input_port(0).FixValue(context, AbstractValue.Make(message))
    dut.ExecuteForcedEvents(context)


def value(dut, context, port):
    return np.array(dut.GetOutputPort(port).Eval(context))


# --- JacoCommandSender -------------------------------------------------------------------
def test_jaco_command_sender_packs_joints_fingers_and_time():
    dut = mut.JacoCommandSender()
    context = dut.CreateDefaultContext()
    q, v = np.linspace(0.1, 0.7, 7), np.linspace(-0.3, 0.3, 7)
    dut.GetInputPort("position").FixValue(context, q)
    dut.GetInputPort("velocity").FixValue(context, v)
    context.SetTime(0.29)
    message = dut.GetOutputPort("lcmt_jaco_command").Eval(context)
    assert isinstance(message, lcmt_jaco_command)
    assert message.utime == 290_000  # rounded, not truncated
    assert (message.num_joints, message.num_fingers) == (7, 3)
    np.testing.assert_array_equal(message.joint_position, q)
    np.testing.assert_array_equal(message.joint_velocity, v)
    assert message.finger_position == [0.0] * 3 and message.finger_velocity == [0.0] * 3
    # Fingers in URDF radians go out in the SDK's units (Drake's kFingerUrdfToSdk).
    dut.GetInputPort("finger_position").FixValue(context, [1.34, 0.67, 0.0])
    dut.GetInputPort("finger_velocity").FixValue(context, [0.134, 0.0, 0.0])
    dut.GetInputPort("time").FixValue(context, [12.5])
    message = dut.GetOutputPort("lcmt_jaco_command").Eval(context)
    np.testing.assert_allclose(message.finger_position, [118.68, 59.34, 0.0])
    np.testing.assert_allclose(message.finger_velocity, [11.868, 0.0, 0.0])
    assert message.utime == 12_500_000
    assert mut.FINGER_URDF_TO_SDK * mut.FINGER_SDK_TO_URDF == pytest.approx(1.0)


def test_jaco_command_sender_never_puts_a_non_finite_number_on_the_wire():
    dut = mut.JacoCommandSender()
    context = dut.CreateDefaultContext()
    dut.GetInputPort("position").FixValue(context, [0.1, np.nan, 0.3, 0.4, np.inf, 0.6, 0.7])
    dut.GetInputPort("velocity").FixValue(context, [0.2, 0.2, -np.inf, 0.2, 0.2, 0.2, np.nan])
    dut.GetInputPort("finger_velocity").FixValue(context, [np.nan, 0.1, 0.1])
    message = dut.GetOutputPort("lcmt_jaco_command").Eval(context)
    assert message.joint_velocity == [0.2, 0.0, 0.0, 0.2, 0.0, 0.2, 0.0]
    assert message.joint_position == [0.1, 0.0, 0.3, 0.4, 0.0, 0.6, 0.7]
    assert message.finger_velocity[0] == 0.0
    for bad_time in (np.nan, 1e300):  # falls back to the context time rather than failing to encode
        dut.GetInputPort("time").FixValue(context, [bad_time])
        assert dut.GetOutputPort("lcmt_jaco_command").Eval(context).utime == 0
    assert all(math.isfinite(x) for x in message.joint_position + message.joint_velocity
               + message.finger_position + message.finger_velocity)


def test_jaco_command_sender_round_trip_through_memq():
    lcm = DrakeLcm("memq://")
    received = []
    lcm.Subscribe(KINOVA_JACO_COMMAND, lambda data: received.append(lcmt_jaco_command.decode(data)))
    builder = DiagramBuilder()
    sender = builder.AddSystem(mut.JacoCommandSender())
    publisher = builder.AddSystem(LcmPublisherSystem.Make(KINOVA_JACO_COMMAND, lcmt_jaco_command, lcm,
                                                          publish_period=0.01, use_cpp_serializer=False))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    builder.ExportInput(sender.GetInputPort("position"), "position")
    builder.ExportInput(sender.GetInputPort("velocity"), "velocity")
    diagram = builder.Build()
    simulator = Simulator(diagram)
    q, v = np.linspace(3.0, 3.6, 7), np.full(7, 0.05)
    diagram.GetInputPort("position").FixValue(simulator.get_mutable_context(), q)
    diagram.GetInputPort("velocity").FixValue(simulator.get_mutable_context(), v)
    simulator.AdvanceTo(0.035)
    lcm.HandleSubscriptions(0)
    assert [m.utime for m in received] == [0, 10_000, 20_000, 30_000]
    np.testing.assert_array_equal(received[-1].joint_position, q)
    np.testing.assert_array_equal(received[-1].joint_velocity, v)


# --- JacoStatusReceiver ------------------------------------------------------------------
def test_jaco_status_receiver_says_no_status_before_the_first_one():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    assert value(dut, context, "valid")[0] == 0.0
    assert value(dut, context, "status_age")[0] == math.inf
    np.testing.assert_array_equal(value(dut, context, "position_measured"), np.zeros(7))
    assert dut.rejections(context) == 0 and dut.last_rejection(context) == ""
    # A default-constructed message (an LcmSubscriberSystem before any datagram) is not a rejection.
    receive(dut, context, lcmt_jaco_status())
    assert value(dut, context, "valid")[0] == 0.0 and dut.rejections(context) == 0


def test_jaco_status_receiver_unpacks_a_valid_status_with_drakes_units():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    message = jaco_status(utime=1_250_000)
    receive(dut, context, message, time=0.3)
    np.testing.assert_array_equal(value(dut, context, "position_measured"), message.joint_position)
    np.testing.assert_array_equal(value(dut, context, "velocity_measured"), message.joint_velocity)
    np.testing.assert_array_equal(value(dut, context, "torque_measured"), message.joint_torque)
    np.testing.assert_array_equal(value(dut, context, "current"), message.joint_current)
    # SDK finger units to URDF radians (Drake's kFingerSdkToUrdf = 1.34 / 118.68).
    np.testing.assert_allclose(value(dut, context, "finger_position_measured"), [0.0, 0.67, 1.34])
    assert value(dut, context, "time_measured")[0] == 1.25
    assert value(dut, context, "valid")[0] == 1.0
    assert dut.accepted(context) == 1 and dut.rejections(context) == 0
    # Joint velocity scale for a publisher that halves (Drake's C++ JacoStatusSender).
    halving = mut.JacoStatusReceiver(joint_velocity_scale=2.0)
    halving_context = halving.CreateDefaultContext()
    receive(halving, halving_context, message)
    np.testing.assert_allclose(value(halving, halving_context, "velocity_measured"),
                               2.0 * np.array(message.joint_velocity))


@pytest.mark.parametrize("make, message", [(lambda: mut.JacoStatusReceiver(status_timeout=0.05), jaco_status),
                                            (lambda: mut.BaseStatusReceiver(status_timeout=0.05), base_status)])
def test_status_valid_holds_while_the_last_status_is_at_most_the_timeout_old(make, message):
    dut = make()
    context = dut.CreateDefaultContext()
    assert value(dut, context, "status_valid")[0] == 0.0  # before the first: not valid
    receive(dut, context, message(utime=1_000_000), time=0.01)  # stamped at the commit before it: t = 0
    for time, valid in ((0.01, 1.0), (0.05, 1.0), (0.0501, 0.0), (1.0, 0.0)):
        context.SetTime(time)
        assert value(dut, context, "status_valid")[0] == valid, time
    dut.ExecuteForcedEvents(context)  # a step's commit at 1 s, with nothing new
    receive(dut, context, message(utime=2_000_000), time=1.01)  # a new status: valid again
    assert value(dut, context, "status_valid")[0] == 1.0
    with pytest.raises(ValueError, match="status_timeout: expected a finite time > 0 s, received 0.0"):
        mut.JacoStatusReceiver(status_timeout=0.0)


def test_jaco_status_receiver_outputs_follow_the_input_without_an_event():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    message = jaco_status()
    dut.get_input_port().FixValue(context, AbstractValue.Make(message))  # no commit
    np.testing.assert_array_equal(value(dut, context, "position_measured"), message.joint_position)
    assert value(dut, context, "valid")[0] == 1.0


def with_field(field, new_value, **status):
    message = jaco_status(**status)
    setattr(message, field, new_value)
    return message


BAD_JACO_STATUS = {
    "wrong num_joints": (with_field("num_joints", 6), "num_joints: expected 7, received 6"),
    "wrong num_fingers": (with_field("num_fingers", 0), "num_fingers: expected 3, received 0"),
    "absurd num_joints": (with_field("num_joints", 2**31 - 1), "num_joints: expected 7, received 2147483647"),
    "array shorter than its count": (with_field("joint_torque", [0.0] * 5),
                                     "joint_torque: expected 7 values (num_joints), received 5 values"),
    "NaN position": (with_field("joint_position", [0.1, 0.2, math.nan, 0.4, 0.5, 0.6, 0.7]),
                     "joint_position[2]: expected a finite number, received nan"),
    "Inf torque": (with_field("joint_torque_external", [0.0] * 6 + [math.inf]),
                   "joint_torque_external[6]: expected a finite number, received inf"),
    "NaN finger": (with_field("finger_velocity", [0.0, math.nan, 0.0]),
                   "finger_velocity[1]: expected a finite number, received nan"),
    "utime not an integer": (with_field("utime", 1.5), "utime: expected an integer (us), received 1.5"),
    "a string among the numbers": (with_field("joint_current", [0.5] * 6 + ["0.5"]),
                                   "joint_current: expected 7 numbers, received [0.5, 0.5"),
    "another message type": (base_status(), "message: expected a lcmt_jaco_status, received a lcmt_agriq_base_status"),
    "garbage datagram": (b"\x01\x02\x03 garbage garbage",
                         "fingerprint: expected 0x9bc39ecbb8de40c8 (lcmt_jaco_status), received 0x01020320"),
    "truncated datagram": (jaco_status().encode()[:60], "joint_position: expected 7 double (num_joints = 7): "
                           "56 bytes, received 40 bytes (truncated datagram)"),
    "negative count datagram": (jaco_status().encode()[:16] + (-5).to_bytes(4, "big", signed=True) + bytes(100),
                                "num_joints: expected a count >= 0, received -5"),
    "trailing bytes": (jaco_status().encode() + b"\x00", "(trailing bytes)"),
}


@pytest.mark.parametrize("message, reason", BAD_JACO_STATUS.values(), ids=BAD_JACO_STATUS.keys())
def test_jaco_status_receiver_rejects_a_malformed_status_and_keeps_the_last_valid(message, reason):
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    good = jaco_status(utime=5_000)
    receive(dut, context, good, time=0.01)
    receive(dut, context, message, time=0.02)
    assert reason in dut.last_rejection(context)
    assert dut.rejections(context) == 1
    # Held by the subscriber over more steps, it is still one rejection.
    receive(dut, context, message, time=0.03)
    receive(dut, context, message, time=0.04)
    assert dut.rejections(context) == 1
    np.testing.assert_array_equal(value(dut, context, "position_measured"), good.joint_position)
    assert value(dut, context, "time_measured")[0] == 0.005
    assert value(dut, context, "status_age")[0] == pytest.approx(0.04)  # stamped at the last commit before it: t = 0


def test_jaco_status_receiver_rejects_a_malformed_first_status_and_says_no_status():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    receive(dut, context, with_field("joint_position", [math.nan] * 7))
    assert dut.rejections(context) == 1
    assert value(dut, context, "valid")[0] == 0.0 and value(dut, context, "status_age")[0] == math.inf
    np.testing.assert_array_equal(value(dut, context, "position_measured"), np.zeros(7))


def test_jaco_status_receiver_orders_messages_by_utime():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    receive(dut, context, jaco_status(utime=20_000), time=0.01)
    # The same message again right away (a subscriber holding it, or an exact
    # duplicate behind it): nothing new, neither counted nor fresh.
    receive(dut, context, jaco_status(utime=20_000), time=0.02)
    assert dut.rejections(context) == 0 and dut.accepted(context) == 1
    assert value(dut, context, "status_age")[0] == pytest.approx(0.02)
    receive(dut, context, jaco_status(utime=10_000, position=np.zeros(7)), time=0.03)
    assert dut.last_rejection(context) == ("utime: expected > 20000 us (newer than the last accepted message), "
                                           "received 10000 (an older message)")
    receive(dut, context, jaco_status(utime=20_000, position=np.ones(7)), time=0.04)
    assert "received 20000 (the same timestamp with other content)" in dut.last_rejection(context)
    receive(dut, context, jaco_status(utime=20_000), time=0.05)
    assert "received 20000 (a duplicate of the last accepted message)" in dut.last_rejection(context)
    assert dut.rejections(context) == 3 and dut.accepted(context) == 1
    np.testing.assert_array_equal(value(dut, context, "position_measured"), jaco_status().joint_position)
    receive(dut, context, jaco_status(utime=30_000, position=np.ones(7)), time=0.06)
    assert dut.accepted(context) == 2
    np.testing.assert_array_equal(value(dut, context, "position_measured"), np.ones(7))
    assert value(dut, context, "status_age")[0] == pytest.approx(0.01)


def test_a_foreign_object_held_on_the_input_is_one_rejection():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    for time in (0.01, 0.02, 0.03):  # each commit deep-copies the held object
        receive(dut, context, {"num_joints": 7}, time=time)
    assert dut.rejections(context) == 1
    assert dut.last_rejection(context) == "message: expected a lcmt_jaco_status, received a dict"


def test_jaco_status_receiver_decodes_raw_datagrams():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    message = jaco_status(utime=77)
    receive(dut, context, message.encode())
    np.testing.assert_array_equal(value(dut, context, "position_measured"), message.joint_position)


def test_jaco_status_receiver_treats_an_unconnected_input_as_silence():
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    dut.ExecuteForcedEvents(context)
    assert value(dut, context, "valid")[0] == 0.0


# --- BaseCommandSender / BaseStatusReceiver ---------------------------------------------
def test_base_command_sender_packs_wheels_and_pitch_rate():
    dut = mut.BaseCommandSender()
    context = dut.CreateDefaultContext()
    dut.GetInputPort("base.wheel_velocity_commanded").FixValue(context, [1.25, -0.5])
    dut.GetInputPort("base.pitch_rate_commanded").FixValue(context, [0.05])
    context.SetTime(1.01)
    message = dut.GetOutputPort("lcmt_agriq_base_command").Eval(context)
    assert isinstance(message, lcmt_agriq_base_command)
    assert (message.utime, message.left_wheel_velocity, message.right_wheel_velocity, message.pitch_rate) == (
        1_010_000, 1.25, -0.5, 0.05)
    decoded = lcmt_agriq_base_command.decode(message.encode())
    assert (decoded.left_wheel_velocity, decoded.right_wheel_velocity, decoded.pitch_rate) == (1.25, -0.5, 0.05)
    dut.GetInputPort("base.wheel_velocity_commanded").FixValue(context, [np.nan, 2.0])
    dut.GetInputPort("base.pitch_rate_commanded").FixValue(context, [-np.inf])
    message = dut.GetOutputPort("lcmt_agriq_base_command").Eval(context)
    assert (message.left_wheel_velocity, message.right_wheel_velocity, message.pitch_rate) == (0.0, 2.0, 0.0)


def test_base_command_round_trip_through_memq_and_a_tolerant_subscriber():
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmInterfaceSystem(lcm))
    sender = builder.AddSystem(mut.BaseCommandSender())
    publisher = builder.AddSystem(LcmPublisherSystem.Make(AGRIQ_BASE_COMMAND, lcmt_agriq_base_command, lcm,
                                                          publish_period=0.01, use_cpp_serializer=False))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    subscriber, serializer = mut.MakeTolerantLcmSubscriber(AGRIQ_BASE_COMMAND, lcmt_agriq_base_command, lcm)
    builder.AddSystem(subscriber)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    sender.GetInputPort("base.wheel_velocity_commanded").FixValue(sender.GetMyMutableContextFromRoot(context),
                                                                   [0.5, 0.75])
    sender.GetInputPort("base.pitch_rate_commanded").FixValue(sender.GetMyMutableContextFromRoot(context), [0.0])
    simulator.AdvanceTo(0.05)
    batch = subscriber.get_output_port().Eval(subscriber.GetMyContextFromRoot(context))
    received = lcmt_agriq_base_command.decode(batch.items[-1])  # the subscriber gives the datagrams themselves
    assert (received.left_wheel_velocity, received.right_wheel_velocity) == (0.5, 0.75)
    assert received.utime > 0 and serializer.failures() == 0


def test_base_status_receiver_unpacks_and_validates():
    dut = mut.BaseStatusReceiver()
    context = dut.CreateDefaultContext()
    assert value(dut, context, "valid")[0] == 0.0 and value(dut, context, "status_age")[0] == math.inf
    message = base_status()
    receive(dut, context, message, time=0.01)
    np.testing.assert_array_equal(value(dut, context, "base.wheel_velocity_measured"), [0.75, -0.25])
    np.testing.assert_array_equal(value(dut, context, "base.wheel_angle_measured"), [1.5, -2.5])
    assert value(dut, context, "base.articulation_measured")[0] == message.articulation_angle
    assert value(dut, context, "base.pitch_measured")[0] == message.pitch_angle
    assert value(dut, context, "valid")[0] == 1.0
    for bad, reason in ((base_status(utime=20_000, pitch_angle=math.nan),
                         "pitch_angle: expected a finite number, received nan"),
                        (base_status(utime=30_000, left_wheel_velocity=-math.inf),
                         "left_wheel_velocity: expected a finite number, received -inf"),
                        (base_status(utime=40_000, articulation_angle="0.2"),
                         "articulation_angle: expected a number, received '0.2'"),
                        (base_status(utime=5_000), "utime: expected > 10000 us"),
                        (jaco_status(), "message: expected a lcmt_agriq_base_status, received a lcmt_jaco_status")):
        receive(dut, context, bad)
        assert reason in dut.last_rejection(context)
        np.testing.assert_array_equal(value(dut, context, "base.wheel_velocity_measured"), [0.75, -0.25])
    assert dut.rejections(context) == 5 and dut.accepted(context) == 1


def test_base_status_port_names_are_those_of_the_station_contract():
    from agriq_drake.stations.contract import STATION_OUTPUTS
    dut = mut.BaseStatusReceiver()
    for name in ("base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured"):
        assert dut.GetOutputPort(name).size() == STATION_OUTPUTS[name]
    jaco = mut.JacoStatusReceiver()
    for name in ("position_measured", "velocity_measured"):
        assert jaco.GetOutputPort(name).size() == STATION_OUTPUTS[f"arm.{name}"]
    assert mut.TargetReceiver().GetOutputPort("perception.target_id").size() == STATION_OUTPUTS["perception.target_id"]


# --- TargetReceiver ----------------------------------------------------------------------
def test_target_receiver_gives_the_pose_in_the_arm_base_frame():
    dut = mut.TargetReceiver()
    context = dut.CreateDefaultContext()
    assert value(dut, context, "perception.target_id")[0] == -1.0
    assert dut.GetOutputPort("perception.X_RT").Eval(context).IsExactlyIdentity()
    assert value(dut, context, "valid")[0] == 0.0
    receive(dut, context, target())
    X_RT = dut.GetOutputPort("perception.X_RT").Eval(context)
    assert X_RT.IsNearlyEqualTo(X_RT_example(), 1e-12)
    assert value(dut, context, "perception.target_id")[0] == 2.0
    # id -1: no target in view, the identity, still a valid message.
    receive(dut, context, target(utime=20_000, target_id=-1))
    assert value(dut, context, "perception.target_id")[0] == -1.0
    assert dut.GetOutputPort("perception.X_RT").Eval(context).IsExactlyIdentity()
    assert value(dut, context, "valid")[0] == 1.0


@pytest.mark.parametrize("overrides, reason", [
    ({"frame_name": "world"}, "frame_name: expected 'arm_base', received 'world'"),
    ({"target_id": -2}, "target_id: expected an integer >= 0, or -1 for no target, received -2"),
    ({"position": [0.1, math.nan, 0.2]}, "position[1]: expected a finite number, received nan"),
    ({"quaternion": [1.0, 0.0, 0.0, math.inf]}, "quaternion[3]: expected a finite number, received inf"),
    ({"quaternion": [0.5, 0.5, 0.5, 0.6]}, "quaternion: expected a unit quaternion"),
    ({"quaternion": [0.0, 0.0, 0.0, 0.0]}, "received |q| = 0.0"),
    ({"position": [0.1, 0.2]}, "position: expected 3 numbers, received shape (2,)"),
])
def test_target_receiver_rejects_a_malformed_target(overrides, reason):
    dut = mut.TargetReceiver()
    context = dut.CreateDefaultContext()
    receive(dut, context, target(utime=5))
    receive(dut, context, target(utime=6, **overrides))
    assert reason in dut.last_rejection(context)
    assert dut.rejections(context) == 1
    assert dut.GetOutputPort("perception.X_RT").Eval(context).IsNearlyEqualTo(X_RT_example(), 1e-12)
    assert value(dut, context, "perception.target_id")[0] == 2.0


def test_target_receiver_normalizes_a_nearly_unit_quaternion():
    dut = mut.TargetReceiver()
    context = dut.CreateDefaultContext()
    message = target()
    message.quaternion = list(np.array(message.quaternion) * (1.0 + 5e-7))
    receive(dut, context, message)
    assert dut.rejections(context) == 0
    assert dut.GetOutputPort("perception.X_RT").Eval(context).IsNearlyEqualTo(X_RT_example(), 1e-6)


# --- the tolerant subscriber in a running loop -------------------------------------------
def status_loop(make_subscriber):
    """memq LCM + subscriber of KINOVA_JACO_STATUS + JacoStatusReceiver, as the station will wire them."""
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmInterfaceSystem(lcm))
    subscriber, serializer = make_subscriber(lcm)
    builder.AddSystem(subscriber)
    receiver = builder.AddSystem(mut.JacoStatusReceiver())
    builder.Connect(subscriber.get_output_port(), receiver.get_input_port())
    simulator = Simulator(builder.Build())
    simulator.Initialize()
    return lcm, simulator, receiver, serializer


def tolerant(lcm):
    return mut.MakeTolerantLcmSubscriber(KINOVA_JACO_STATUS, lcmt_jaco_status, lcm)


def test_drakes_own_subscriber_throws_on_one_garbage_datagram():
    """Guards the reason the tolerant serializer exists: with pydrake's own serializer, one undecodable datagram raises out of AdvanceTo."""
    lcm, simulator, _, _ = status_loop(
        lambda lcm: (LcmSubscriberSystem.Make(KINOVA_JACO_STATUS, lcmt_jaco_status, lcm), None))
    lcm.Publish(KINOVA_JACO_STATUS, b"not a status")
    with pytest.raises(Exception, match="Decode error"):
        simulator.AdvanceTo(0.01)


def test_a_garbage_datagram_does_not_throw_out_of_advance_to():
    lcm, simulator, receiver, serializer = status_loop(tolerant)
    context = receiver.GetMyContextFromRoot(simulator.get_context())
    good = jaco_status(utime=10_000)
    lcm.Publish(KINOVA_JACO_STATUS, good.encode())
    simulator.AdvanceTo(0.01)
    for datagram in (b"not a status", b"", good.encode()[:30], lcmt_jaco_command().encode(),
                     good.encode()[:16] + b"\x7f\xff\xff\xff" + bytes(64)):
        lcm.Publish(KINOVA_JACO_STATUS, datagram)
        simulator.AdvanceTo(simulator.get_context().get_time() + 0.01)
    assert serializer.failures() == 5
    assert "num_joints = 2147483647" in serializer.last_failure()
    np.testing.assert_array_equal(receiver.GetOutputPort("position_measured").Eval(context), good.joint_position)
    assert receiver.rejections(context) == 0  # the subscriber kept the good message; nothing new reached it
    # The same datagram again is a duplicate: counted by the serializer, not fresh for the receiver.
    lcm.Publish(KINOVA_JACO_STATUS, good.encode())
    simulator.AdvanceTo(simulator.get_context().get_time() + 0.01)
    assert serializer.duplicates() == 1 and receiver.accepted(context) == 1


def test_status_age_grows_when_the_status_stops_and_never_underestimates():
    lcm, simulator, receiver, _ = status_loop(tolerant)
    context = receiver.GetMyContextFromRoot(simulator.get_context())
    age = receiver.GetOutputPort("status_age")
    ages = []
    for k in range(1, 11):  # a 100 Hz driver
        lcm.Publish(KINOVA_JACO_STATUS, jaco_status(utime=k * 10_000).encode())
        published_at = simulator.get_context().get_time()
        simulator.AdvanceTo(k * 0.01 + 0.005)
        ages.append((age.Eval(context)[0], simulator.get_context().get_time() - published_at))
    # Never younger than the time since it was published; here, exactly that.
    assert all(reported >= true - 1e-12 for reported, true in ages), ages
    assert all(reported == pytest.approx(true) for reported, true in ages), ages
    simulator.AdvanceTo(0.3)  # the driver went silent at t = 0.1 s
    assert age.Eval(context)[0] >= 0.3 - 0.1 - 1e-12
    assert receiver.GetOutputPort("valid").Eval(context)[0] == 1.0


# --- properties --------------------------------------------------------------------------
GOOD_DATAGRAM = jaco_status().encode()


@st.composite
def datagrams(draw):
    kind = draw(st.sampled_from(["random", "flip", "truncate", "extend"]))
    if kind == "random":
        return draw(st.binary(max_size=400))
    data = bytearray(GOOD_DATAGRAM)
    if kind == "flip":
        for index in draw(st.lists(st.integers(0, len(data) * 8 - 1), min_size=1, max_size=4)):
            data[index // 8] ^= 1 << (index % 8)
        return bytes(data)
    if kind == "truncate":
        return bytes(data[:draw(st.integers(0, len(data) - 1))])
    return bytes(data) + draw(st.binary(min_size=1, max_size=16))


@settings(max_examples=300, deadline=None)
@given(datagrams())
def test_decoding_any_datagram_gives_a_message_or_a_named_rejection(data):
    try:
        message = mut.decode_message(lcmt_jaco_status, data)
    except mut.MessageRejected as error:
        assert str(error).startswith(f"{error.field}: expected ")
    else:
        assert isinstance(message, lcmt_jaco_status)


@settings(max_examples=500, deadline=None)
@given(datagrams(), st.sampled_from([lcmt_jaco_status, "base_status", "estop"]))
def test_a_datagram_of_integers_and_doubles_is_accepted_exactly_when_it_is_the_canonical_encoding(data, lcm_type):
    """decode_message reads such a type once, without encoding it again: it must accept exactly the
    datagrams that decode and encode back to themselves (the rule of every other type)."""
    from agriq_drake.lcmtypes import lcmt_agriq_base_status, lcmt_agriq_estop
    from agriq_drake.stations.lcm.messages import _round_trips

    if lcm_type == "base_status":
        lcm_type, data = lcmt_agriq_base_status, lcmt_agriq_base_status._get_packed_fingerprint() + data[8:][:48]
    elif lcm_type == "estop":
        lcm_type, data = lcmt_agriq_estop, lcmt_agriq_estop._get_packed_fingerprint() + data[8:][:9]
    assert _round_trips(lcm_type)
    try:
        canonical = lcm_type.decode(data).encode() == data
    except Exception:  # noqa: BLE001 - not decodable at all
        canonical = False
    try:
        message = mut.decode_message(lcm_type, data)
    except mut.MessageRejected:
        assert not canonical
    else:
        assert canonical and message.encode() == data


@settings(max_examples=100, deadline=None)
@given(st.lists(datagrams(), min_size=1, max_size=5))
def test_the_receiver_never_raises_and_never_outputs_nan(stream):
    dut = mut.JacoStatusReceiver()
    context = dut.CreateDefaultContext()
    for k, data in enumerate([GOOD_DATAGRAM] + stream):
        receive(dut, context, data, time=0.01 * k)
        for index in range(dut.num_output_ports()):
            output = np.array(dut.get_output_port(index).Eval(context))
            assert not np.any(np.isnan(output))
            if dut.get_output_port(index).get_name() != "status_age":
                assert np.all(np.isfinite(output))
    assert dut.accepted(context) + dut.rejections(context) <= len(stream) + 1


def test_rejections_are_logged_at_a_bounded_rate(caplog):
    import logging

    from pydrake.systems.analysis import Simulator

    from agriq_drake.stations.lcm import BaseStatusReceiver
    from agriq_drake.stations.lcm.receiver import LOG_PERIOD

    dut = BaseStatusReceiver()
    dut.set_name("base_status_receiver")
    context = dut.CreateDefaultContext()
    simulator = Simulator(dut, context)
    simulator.Initialize()
    with caplog.at_level(logging.WARNING, logger="agriq_drake.lcm"):
        for k in range(300):  # a bad datagram every 10 ms for 3 s
            dut.get_input_port(0).FixValue(context, bytes([k % 256]) * 9)
            simulator.AdvanceTo((k + 1) * 0.01)
    lines = [r for r in caplog.records if r.name == "agriq_drake.lcm"]
    assert dut.rejections(context) == 300
    assert 1 <= len(lines) <= 3.0 / LOG_PERIOD + 1
    assert "base_status_receiver" in lines[0].getMessage() and "expected" in lines[0].getMessage()


def replace_one_value(data, message, field):
    """One value of the array ``message.field``, anywhere, replaced by any float (finite or not)."""
    values = list(getattr(message, field))
    values[data.draw(st.integers(0, len(values) - 1))] = data.draw(st.floats(allow_nan=True, allow_infinity=True))
    setattr(message, field, values)


def outcomes(message, *checks, **arguments):
    """What each check gives ``message``: its result, or the reason it rejects it."""
    found = []
    for check in checks:
        try:
            found.append(check(message, **arguments))
        except mut.MessageRejected as error:
            found.append(str(error))
    return found


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_a_target_checked_on_floats_gives_what_the_named_checks_give(data):
    """check_target's float path and checked_target agree bit for bit, or reject alike."""
    from agriq_drake.stations.lcm.target import checked_target

    quaternion = np.array([data.draw(st.floats(-1.0, 1.0)) for _ in range(4)]) + [1e-3, 0.0, 0.0, 0.0]
    quaternion *= data.draw(st.sampled_from([1.0, 1.0 + 5e-7, 1.0 + 2e-6])) / np.linalg.norm(quaternion)
    message = target(target_id=data.draw(st.integers(-2, 6)))
    message.quaternion = [float(v) for v in quaternion]
    message.position = [data.draw(st.floats(-3.0, 3.0)) for _ in range(3)]
    message = lcmt_agriq_target.decode(message.encode())
    field = data.draw(st.sampled_from(["position", "quaternion", "frame_name", None]))
    if field == "frame_name":
        message.frame_name = data.draw(st.sampled_from(["arm_base", "world", ""]))
    elif field is not None:
        replace_one_value(data, message, field)
    fast, checked = outcomes(message, mut.check_target, checked_target)
    if isinstance(checked, str):
        assert fast == checked
    else:
        assert fast[0] == checked[0] and type(fast[0]) is int
        assert fast[1].GetAsMatrix4().tobytes() == checked[1].GetAsMatrix4().tobytes()


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_a_status_checked_on_floats_gives_what_the_named_checks_give(data):
    """check_jaco_status's float path and checked_jaco_status agree bit for bit, or reject alike."""
    from agriq_drake.params import load_robot_parameters
    from agriq_drake.stations.lcm.jaco import checked_jaco_status
    from agriq_drake.stations.lcm.ranges import status_ranges

    ranges = status_ranges(load_robot_parameters())
    lower, upper = ranges.joint_lower, ranges.joint_upper
    position = [data.draw(st.floats(float(max(lo, -7.0)), float(min(hi, 7.0)))) for lo, hi in zip(lower, upper)]
    message = lcmt_jaco_status.decode(jaco_status(position=position).encode())
    field = data.draw(st.sampled_from(["joint_position", "joint_velocity", "finger_position", "finger_velocity",
                                       "joint_torque", None]))
    if field is not None:  # in or out of range
        replace_one_value(data, message, field)
    scale = data.draw(st.sampled_from([1.0, 2.0, 1e300]))
    fast, checked = outcomes(message, mut.check_jaco_status, checked_jaco_status, joint_velocity_scale=scale,
                             ranges=ranges)
    if isinstance(checked, str):
        assert fast == checked
    else:
        assert sorted(fast) == sorted(checked)
        for key in checked:
            assert fast[key].tobytes() == checked[key].tobytes() and fast[key].dtype == checked[key].dtype, key
