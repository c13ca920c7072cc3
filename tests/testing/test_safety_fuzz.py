"""The malformed-input campaign (docs/safety.md rule 5) at CI size, and property tests of
the decoders and checks of every subscribed channel.

The campaign is agriq_drake.testing.fuzz (the full size is ``python benchmarks/safety_fuzz.py``,
recorded in benchmarks/SAFETY_RESULTS.md). Its known findings are pinned below by tests marked
xfail(strict=True): each fails today for the reason given, and turns into an error the day the
package is fixed, so the mark is then removed.
"""

import math
import random
import struct
import sys

import numpy as np
import pytest

pytest.importorskip("pydrake")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from agriq_drake.testing.fuzz import campaign as fuzz_campaign  # noqa: E402
from agriq_drake.testing.fuzz import channels, part_a, part_b, wire  # noqa: E402

CHANNELS = channels.make_channels()
BY_KEY = {ch.key: ch for ch in CHANNELS}
RECEIVED = [ch for ch in CHANNELS if ch.side != "bridge"]

# Findings of the campaign (benchmarks/SAFETY_RESULTS.md), each pinned by a test below.
# F1 and F2 (a corrupted string terminator accepted; a scaled joint rate overflowing
# to inf) are fixed: decode_message requires the canonical encoding, and
# check_jaco_status rejects a rate that is not finite once scaled. F4 (a zero-length
# or non-UTF-8 string rejected without naming its field) is fixed: the rejection names it.
KNOWN = ()


def _known(key, category, signature):
    return any(key == k[0] and category == k[1] and (len(k) < 3 or signature == k[2]) for k in KNOWN)


@pytest.fixture(scope="module")
def campaign():
    return fuzz_campaign.run(quick=True, progress=lambda *_: None)


# --- the campaign at CI size ---------------------------------------------------------------
def test_the_reference_schemas_are_those_of_the_generated_types(campaign):
    assert campaign["schema"] == []


def test_every_subscribed_channel_is_fuzzed_with_every_kind_of_payload(campaign):
    keys = {t.key for t in campaign["part_a"]}
    assert {"KINOVA_JACO_STATUS", "AGRIQ_BASE_STATUS", "AGRIQ_TARGET", "KINOVA_JACO_COMMAND", "AGRIQ_BASE_COMMAND",
            "AGRIQ_PERCEPTION_REQUEST", "AGRIQ_BASE_SETPOINT"} <= keys
    assert all(t.payloads == fuzz_campaign.QUICK_N for t in campaign["part_a"])
    kinds = set().union(*(t.kinds for t in campaign["part_a"]))
    assert {k for k, _ in part_a.GENERIC_KINDS} <= kinds
    assert {"count_raw", "count_consistent", "frame_name", "frame_wire", "quaternion", "target_id", "request",
            "range"} <= kinds
    for t in campaign["part_a"]:  # each channel saw undecodable, rejected and accepted messages
        assert sum(t.decode_failures.values()) and sum(t.rejections.values()) and t.accepted, t.key


def test_part_a_zero_crashes_and_zero_uncaught_exceptions(campaign):
    for t in campaign["part_a"]:
        assert t.problems["crash"] == 0, (t.key, t.examples.get("crash"))


def test_part_a_no_problem_but_the_known_findings(campaign):
    unknown = [(t.key, category, signature, count) for t in campaign["part_a"]
               for (category, signature), count in t.signatures.items() if not _known(t.key, category, signature)]
    assert unknown == []


def test_every_rejection_reads_field_expected_received_and_names_a_wrong_field(campaign):
    for t in campaign["part_a"]:
        assert t.problems["bad_format"] == 0 and t.problems["wrong_field"] == 0, (t.key, t.examples)


def test_valid_but_unusual_messages_are_accepted(campaign):
    for t in campaign["part_a"]:
        assert t.accepted_unusual > 0 and t.problems["valid_rejected"] == 0, t.key


def test_outputs_are_finite_and_follow_the_last_accepted_message(campaign):
    for t in campaign["part_a"]:
        assert t.problems["nonfinite_output"] == 0 and t.problems["output_mismatch"] == 0, (t.key, t.examples)


def test_the_base_bridge_refuses_malformed_set_points_and_logs_them_at_a_bounded_rate(campaign):
    (bridge,) = [t for t in campaign["part_a"] if t.key == "AGRIQ_BASE_SETPOINT"]
    e = bridge.extra
    assert e["refused"] > 10 * e["refusal_log_lines"] > 0
    assert e["refusal_log_lines"] <= e["log_bound"]
    assert bridge.ok


def test_part_b_the_loop_survives_the_injection_and_publishes_only_finite_commands(campaign):
    b = campaign["part_b"]
    assert b["problems"] == [], b["problems"]
    assert b["injected"] >= 0.9 * fuzz_campaign.QUICK_M
    for name in part_b.COMMAND_CHANNELS:
        commands = b["commands"][name]
        assert commands["published"] >= 0.99 * b["end_time_s"] / 0.01
        assert commands["nonfinite"] == commands["undecodable"] == commands["malformed"] == 0


def test_part_b_each_injected_datagram_is_counted_once_and_changes_nothing(campaign):
    b = campaign["part_b"]
    sides = {r["side"] for r in b["rows"]}
    assert sides == {"controller", "emulator"}
    for row in b["rows"]:
        assert row["injected"] > 0, row["channel"]
        assert row["decode_failures"] == row["expected"].get("decode_failure", 0), row
        assert row["rejections"] == row["expected"].get("reject", 0), row
        assert row["accepted"] == row["accepted_reference"], row
    assert all(v["same"] for v in b["identical"].values()), b["identical"]
    assert b["phase"] == b["reference_phase"]


def test_rejections_are_logged_at_most_once_a_second_per_receiver(campaign):
    b = campaign["part_b"]
    assert b["rejections_counted"] > 0.8 * b["injected"]
    period = b["log_period_s"]
    if period is None:
        pytest.skip("this version of the receivers does not log rejections")
    for name, log in b["log"].items():
        assert 0 < log["lines"] <= b["end_time_s"] / period + 1, (name, log)
        assert log["min_spacing_s"] is None or log["min_spacing_s"] >= period - 1e-9, (name, log)
        assert log["reported"] <= log["rejections"], (name, log)
    assert b["reference_receiver_log_lines"] == 0
    for t in campaign["part_a"]:
        if t.side != "bridge":
            assert t.problems["log_unbounded"] == 0 and 0 < sum(t.extra["log_lines"].values()), t.key


# --- the known findings, pinned -----------------------------------------------------------------
def _target_datagram(**overrides):
    ch = BY_KEY["AGRIQ_TARGET"]
    fields = {"utime": 2_000_000, "target_id": 1, "frame_name": wire.FRAME, "position": [0.4, -0.1, 0.3],
              "quaternion": [1.0, 0.0, 0.0, 0.0]}
    fields.update(overrides)
    return ch.encode(fields)


def test_a_target_whose_frame_name_lost_its_terminator_is_rejected():
    from pydrake.common.value import AbstractValue

    from agriq_drake.stations.lcm import MessageRejected, TargetReceiver, decode_message

    data = bytearray(_target_datagram())
    data[8 + 12 + 4 + len(wire.FRAME) - 1] = ord("X")  # b"arm_baseX": the terminator replaced
    with pytest.raises(MessageRejected, match=r"^frame_name: expected a NUL terminator at byte 32 .*, "
                       r"received 0x58$"):
        decode_message(BY_KEY["AGRIQ_TARGET"].lcm_type, bytes(data))
    receiver = TargetReceiver()
    context = receiver.CreateDefaultContext()
    receiver.get_input_port(0).FixValue(context, AbstractValue.Make(bytes(data)))
    assert receiver.accepted(context) == 0


def test_a_scaled_status_receiver_never_outputs_inf():
    from pydrake.common.value import AbstractValue

    from agriq_drake.stations.lcm import JacoStatusReceiver

    ch = BY_KEY["KINOVA_JACO_STATUS"]
    fields = ch.valid(random.Random(0), 2_000_000)
    fields["joint_velocity"][0] = sys.float_info.max
    receiver = JacoStatusReceiver(joint_velocity_scale=2.0)
    context = receiver.CreateDefaultContext()
    receiver.get_input_port(0).FixValue(context, AbstractValue.Make(ch.encode(fields)))
    with np.errstate(over="ignore"):
        velocity = receiver.GetOutputPort("velocity_measured").Eval(context)
    assert np.all(np.isfinite(velocity))


def test_a_base_command_rejection_names_the_message_field():
    from agriq_drake.stations.lcm import MessageRejected
    from agriq_drake.stations.lcm.drivers import check_base_command

    message = BY_KEY["AGRIQ_BASE_COMMAND"].lcm_type()
    message.utime, message.left_wheel_velocity, message.right_wheel_velocity = 1, 0.0, math.inf
    with pytest.raises(MessageRejected) as error:
        check_base_command(message)
    assert error.value.field == "right_wheel_velocity"


def test_a_zero_length_frame_name_is_rejected_naming_the_frame():
    # F4 (fixed): lcm-gen decodes a string of length 0 (no room for its terminator)
    # as ''; the rejection said "datagram: ... (trailing bytes)" for a short datagram.
    from agriq_drake.stations.lcm import MessageRejected, decode_message

    data = bytearray(_target_datagram(frame_name=b"\0"))
    struct.pack_into(">I", data, 8 + 12, 0)
    data = bytes(data[:8 + 12 + 4]) + bytes(data[8 + 12 + 4 + 1:])
    with pytest.raises(MessageRejected) as error:
        decode_message(BY_KEY["AGRIQ_TARGET"].lcm_type, data)
    assert error.value.field == "frame_name" and "trailing" not in str(error.value)
    assert str(error.value) == ("frame_name: expected a string length of 1 to 56 bytes (its text and a NUL "
                                "terminator), received length 0 (no room for the terminator)")


@pytest.mark.parametrize("wire, received", [
    (b"\xff" + wire.FRAME, r"byte 0 of the string = 0xff \(invalid start byte\)"),
    (b"arm_\xc3base\0", r"byte 4 of the string = 0xc3 \(invalid continuation byte\)"),
    (b"arm_base\xed\xa0\x80\0", r"byte 8 of the string = 0xed \(invalid continuation byte\)"),
])
def test_a_frame_name_that_is_not_utf8_is_rejected_naming_the_frame(wire, received):
    from pydrake.common.value import AbstractValue

    from agriq_drake.stations.lcm import MessageRejected, TargetReceiver, decode_message

    data = _target_datagram(frame_name=wire)
    with pytest.raises(MessageRejected, match=rf"^frame_name: expected UTF-8 text, received {received}$"):
        decode_message(BY_KEY["AGRIQ_TARGET"].lcm_type, data)
    receiver = TargetReceiver()
    context = receiver.CreateDefaultContext()
    receiver.get_input_port(0).FixValue(context, AbstractValue.Make(data))
    receiver.ExecuteForcedEvents(context)
    assert receiver.accepted(context) == 0 and receiver.last_rejection(context).startswith("frame_name: ")


def test_a_target_with_trailing_bytes_is_still_rejected_as_trailing():
    from agriq_drake.stations.lcm import MessageRejected, decode_message

    with pytest.raises(MessageRejected, match=r"^datagram: expected 89 bytes .*, received 90 bytes \(trailing bytes\)$"):
        decode_message(BY_KEY["AGRIQ_TARGET"].lcm_type, _target_datagram() + b"\0")


def test_an_undecodable_datagram_is_logged(caplog):
    from pydrake.common.value import AbstractValue

    from agriq_drake.stations.lcm import TolerantSerializer

    ch = BY_KEY["KINOVA_JACO_STATUS"]
    serializer = TolerantSerializer(ch.lcm_type)
    with caplog.at_level("DEBUG"):
        serializer.Deserialize(b"not a status", AbstractValue.Make(ch.lcm_type()))
    assert serializer.failures() == 1
    assert any("fingerprint" in r.getMessage() for r in caplog.records)


def test_each_context_logs_its_own_rejections(caplog):
    from pydrake.common.value import AbstractValue

    from agriq_drake.stations.lcm import BaseStatusReceiver

    receiver = BaseStatusReceiver()
    receiver.set_name("base_status_receiver")
    first = receiver.CreateDefaultContext()
    first.SetTime(100.0)
    receiver.get_input_port(0).FixValue(first, AbstractValue.Make(b"garbage"))
    with caplog.at_level("WARNING", logger="agriq_drake.lcm"):
        receiver.ExecuteForcedEvents(first)
        second = receiver.CreateDefaultContext()
        for k in range(5):
            second.SetTime(2.0 * k)
            receiver.get_input_port(0).FixValue(second, AbstractValue.Make(b"garbage %d" % k))
            receiver.ExecuteForcedEvents(second)
    assert receiver.rejections(second) == 5
    assert len([r for r in caplog.records if r.name == "agriq_drake.lcm"]) == 1 + 5  # one per 2 s of its clock


# --- properties -------------------------------------------------------------------------------
PROPERTY = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _pure_verdict(ch, data):
    """(outcome, reason) of decode_message + the channel's check; raises on any other exception."""
    from agriq_drake.stations.lcm import MessageRejected, decode_message

    try:
        message = decode_message(ch.lcm_type, data)
    except MessageRejected as error:
        assert str(error).startswith(f"{error.field}: expected ") and wire.REASON.match(str(error)), str(error)
        return "decode_failure", str(error)
    try:
        with np.errstate(all="ignore"):
            ch.check(message)
    except MessageRejected as error:
        assert str(error).startswith(f"{error.field}: expected ") and wire.REASON.match(str(error)), str(error)
        return "reject", str(error)
    return "accept", ""


def _oracle_accepts(ch, data):
    parsed = ch.parse(data)
    if not parsed.ok:
        return False, parsed
    violations, ambiguous = ch.violations(parsed.fields)
    return (None if ambiguous else not violations), parsed


def _agree(ch, data):
    outcome, reason = _pure_verdict(ch, data)
    expected, parsed = _oracle_accepts(ch, data)
    if expected is None:
        return
    if outcome == "accept" and not expected and _known(ch.key, "malformed_accepted",
                                                       f"{parsed.field}: {parsed.reason}"):
        return
    assert (outcome == "accept") == expected, (outcome, reason, parsed, data.hex())


@pytest.mark.parametrize("key", [ch.key for ch in RECEIVED])
@PROPERTY
@given(data=st.binary(max_size=600))
def test_any_bytes_decode_to_a_checked_message_or_a_named_rejection(key, data):
    _agree(BY_KEY[key], data)


@pytest.mark.parametrize("key", [ch.key for ch in RECEIVED])
@PROPERTY
@given(body=st.binary(max_size=600))
def test_any_body_behind_the_right_fingerprint_is_decoded_or_rejected_by_name(key, body):
    ch = BY_KEY[key]
    _agree(ch, ch.fingerprint + body)


_ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(wire.NONFINITE + wire.EXTREME)


@st.composite
def _messages(draw, ch):
    """Fields of ``ch`` with any doubles, counts and ints, arrays mostly as long as their count."""
    fields = {}
    for f in ch.schema:
        if f.kind == "string":
            fields[f.name] = draw(st.sampled_from([wire.FRAME, b"\0", b"arm_bas\0", b"ARM_BASE\0"])
                                  | st.binary(max_size=12).map(lambda b: b + b"\0"))
        elif f.kind in ("int8", "int32", "int64"):
            bits = {"int8": 8, "int32": 32, "int64": 64}[f.kind]
            lo, hi = -2**(bits - 1), 2**(bits - 1) - 1
            usual = {"num_joints": [7], "num_fingers": [3], "command": [1, 2], "target_id": [-1, 0, 3],
                     "request": [0, 2]}.get(f.name, [1_000_000])
            fields[f.name] = draw(st.sampled_from(usual) | st.integers(lo, hi) | st.integers(-3, 10))
        elif f.dim is None:
            fields[f.name] = draw(_ANY_FLOAT)
        else:
            n = f.dim if isinstance(f.dim, int) else fields[f.dim]
            if not isinstance(f.dim, int) and not 0 <= n <= 16 or draw(st.integers(0, 9)) == 0:
                n = draw(st.integers(0, 16))
            fields[f.name] = draw(st.lists(_ANY_FLOAT, min_size=n, max_size=n))
    return fields


@pytest.mark.parametrize("key", [ch.key for ch in RECEIVED])
@PROPERTY
@given(data=st.data())
def test_a_message_is_accepted_exactly_when_the_contract_says_so(key, data):
    ch = BY_KEY[key]
    _agree(ch, ch.encode(data.draw(_messages(ch))))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # F2, on the scaled receiver
@pytest.mark.parametrize("key", [ch.key for ch in RECEIVED])
@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rng=st.randoms(use_true_random=False), length=st.integers(1, 40))
def test_a_receiver_fed_any_stream_never_raises_and_its_outputs_follow_the_contract(key, rng, length):
    ch = BY_KEY[key]
    tally = part_a.run_channel(ch, length, rng.randrange(2**32), CHANNELS)
    unknown = [(c, s) for (c, s), _ in tally.signatures.items() if not _known(key, c, s)]
    assert unknown == [], tally.examples


_LIMITS = []


def _limits():
    from agriq_drake.base_bridge import SetpointLimits

    if not _LIMITS:
        _LIMITS.append(SetpointLimits.from_parameters())
    return _LIMITS[0]


@PROPERTY
@given(data=st.binary(max_size=80) | st.binary(max_size=40).map(lambda b: BY_KEY["AGRIQ_BASE_SETPOINT"].fingerprint
                                                                 + b))
def test_the_base_bridge_refuses_or_forwards_any_datagram_without_raising(data):
    from agriq_drake.base_bridge import BaseBridge

    port = part_a._Port()
    bridge = BaseBridge(port, limits=_limits(), lcm=part_a._NoBus(), log=lambda _: None)
    outcome = bridge.handle_datagram(data)
    expected, parsed = _oracle_accepts(BY_KEY["AGRIQ_BASE_SETPOINT"], data)
    assert outcome.action == ("forwarded" if expected else "refused"), (outcome, parsed)
    if outcome.action == "refused":
        assert wire.REASON.match(outcome.reason) and outcome.reason.startswith(f"{outcome.field}: expected ")
    else:
        assert part_a._LINE.match(port.lines[-1])
