"""Malformed-input campaign (docs/safety.md rule 5): every subscribed LCM channel, both sides.

Part A, decode and validation. For each subscribed channel, N generated payloads
(random bytes, random bodies behind the right fingerprint, bit flips and byte
overwrites of valid encodings, truncation, extension, wrong fingerprints, another
type's message, negative or huge counts, NaN/Inf in every double field,
timestamps going backwards, same timestamp with other content, duplicates right
behind and late, wrong frame names, strings without their terminator, non-unit
quaternions, out-of-range ids, requests, e-stop commands and set-points, and
valid-but-unusual messages: extreme finite values, quaternions at the tolerance,
utime jumps) go three ways:

- pure: ``decode_message`` + the channel's ``check_*`` function;
- as the running code does: the subscriber's ``TolerantSerializer.Deserialize``
  into the subscriber's value, ``FixValue`` on the receiver's input, ``Eval`` of
  every output, ``ExecuteForcedEvents`` (the per-step commit);
- raw: the datagram itself ``FixValue``'d on a second receiver (which decodes it).

``AGRIQ_BASE_SETPOINT`` goes through ``BaseBridge.handle_datagram`` of the base
bridge instead (fake serial port, fake clock: one datagram per 10 ms), and its
rate-limited refusal log is checked.

Every verdict is compared with an independent oracle: a struct-level reference
decoder of each type (strict LCM wire format: exact length, counts >= 0, strings
with a NUL terminator and UTF-8 text) and the rules of docs/lcm_contract.md
(counts, finiteness, frame "arm_base", | |q| - 1 | <= 1e-6, target_id >= -1,
request >= 0, e-stop 1 or 2, the bridge's ranges, utime newer than the last
accepted, R3 duplicates). Checked on every payload: no exception other than
MessageRejected; every rejection reads ``<field>: expected <...>, received <...>``
and names a field that is actually wrong; no malformed message accepted; no
valid one refused; every output finite (``status_age`` inf only while nothing
was accepted) and equal to what the last accepted message says.

Part B, the running loop. ``MakeLcmSimulation`` (kinematic scenario, one
target) on memq, with an extra publisher injecting M malformed datagrams (only
ones the oracle says must be rejected) half-way between two 10 ms ticks on every
channel the controller subscribes to and every channel the emulator subscribes
to, while the Simulator advances. Then the same loop again with no injection,
the same step schedule, as the reference. Checked: no exception out of
``AdvanceTo``; every command the controller publishes (KINOVA_JACO_COMMAND,
AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST) decodes with the right counts and
is finite; each injected datagram is counted exactly once, by the subscriber's
serializer (undecodable) or the receiver (rejected), or changes nothing (an exact
copy of the message held); the task completes as in the reference; the published
streams of both sides are byte-identical to the reference's; log lines emitted.

    python benchmarks/safety_fuzz.py           # full size: N = 100,000 per channel, M = 10,000
    python benchmarks/safety_fuzz.py --quick   # CI size (tests/test_safety_fuzz.py)
    python benchmarks/safety_fuzz.py --part A --channel AGRIQ_TARGET --n 5000 --seed 3

Exit code 0 when every check holds, 1 otherwise. Known findings are listed in
benchmarks/SAFETY_RESULTS.md.
"""

import argparse
import collections
import contextlib
import dataclasses
import datetime
import io
import json
import logging
import math
import os
import random
import re
import struct
import sys
import time
import traceback
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402

FULL_N = 100_000     # payloads per channel, Part A (docs/safety.md rule 5)
FULL_M = 10_000      # malformed messages injected into the running loop, Part B
QUICK_N = 300
QUICK_M = 300
QUICK_DURATION = 8.0  # s of simulated time in the quick Part B (the full run goes to the end of the task)

INT64_MIN, INT64_MAX = -2**63, 2**63 - 1
INT32_MIN, INT32_MAX = -2**31, 2**31 - 1
DBL_MAX = sys.float_info.max
FINGER_SDK_TO_URDF = 1.34 / 118.68  # docs/lcm_contract.md section 7
QUATERNION_TOLERANCE = 1e-6         # docs/lcm_contract.md, AGRIQ_TARGET
FRAME = b"arm_base\0"               # the only frame accepted, on the wire with its terminator
PART_A_DT = 0.005                   # s of context time between two payloads in Part A

# "<field>: expected <...>, received <...>" (the field is whatever precedes the first ": expected ").
REASON = re.compile(r"^(?P<field>.+?): expected (?P<expected>.+), received (?P<received>.*)$", re.S)

PROBLEMS = ("crash", "nonfinite_output", "malformed_accepted", "valid_rejected", "bad_format", "wrong_field",
            "output_mismatch", "miscount", "log_unbounded")
NOTES = ("compound_field", "classification", "internal", "reset")


def _double(bits):
    return struct.unpack(">d", struct.pack(">Q", bits))[0]


NONFINITE = (math.nan, _double(0xFFF8000000000000), math.inf, -math.inf, _double(0x7FF0000000000001),
             _double(0x7FF8DEADBEEF0001), _double(0xFFFFFFFFFFFFFFFF))
EXTREME = (DBL_MAX, -DBL_MAX, 5e-324, -5e-324, 0.0, -0.0, 1e300, -1e300, 2.2250738585072014e-308,
           1.0000000000000002)
COUNTS = (INT32_MIN, -1, 0, 1, 6, 8, 14, 1000, INT32_MAX)


# ======================================================================================
# The reference wire format (independent of the generated classes and of the package).

@dataclasses.dataclass(frozen=True)
class Field:
    name: str
    kind: str           # "int8", "int32", "int64", "double" or "string"
    dim: object = None  # None: a scalar; an int: a fixed array; a str: the count field of the array


_CODE = {"int8": "b", "int32": "i", "int64": "q", "double": "d"}
_SIZE = {"int8": 1, "int32": 4, "int64": 8, "double": 8}


def _schema(*fields):
    return tuple(Field(*f) for f in fields)


JACO_STATUS = _schema(("utime", "int64"), ("num_joints", "int32"),
                      *((f, "double", "num_joints") for f in ("joint_position", "joint_velocity", "joint_torque",
                                                              "joint_torque_external", "joint_current")),
                      ("num_fingers", "int32"),
                      *((f, "double", "num_fingers") for f in ("finger_position", "finger_velocity", "finger_torque",
                                                               "finger_torque_external", "finger_current")))
JACO_COMMAND = _schema(("utime", "int64"), ("num_joints", "int32"), ("joint_position", "double", "num_joints"),
                       ("joint_velocity", "double", "num_joints"), ("num_fingers", "int32"),
                       ("finger_position", "double", "num_fingers"), ("finger_velocity", "double", "num_fingers"))
BASE_STATUS = _schema(("utime", "int64"), *((f, "double") for f in (
    "left_wheel_angle", "right_wheel_angle", "left_wheel_velocity", "right_wheel_velocity", "articulation_angle",
    "pitch_angle")))
BASE_COMMAND = _schema(("utime", "int64"), ("left_wheel_velocity", "double"), ("right_wheel_velocity", "double"),
                       ("pitch_rate", "double"))
TARGET = _schema(("utime", "int64"), ("target_id", "int32"), ("frame_name", "string"), ("position", "double", 3),
                 ("quaternion", "double", 4))
REQUEST = _schema(("utime", "int64"), ("request", "int32"))
ESTOP = _schema(("utime", "int64"), ("command", "int8"))
SETPOINT = _schema(("utime", "int64"), ("pitch_ref", "double"), ("roll_ref", "double"), ("advance_ref", "double"))


def ref_encode(schema, fingerprint, fields):
    """The datagram of ``fields`` (strings as their wire bytes, terminator included). Array
    lengths are those of the lists, whatever the count fields say (so counts can lie)."""
    parts = [fingerprint]
    for f in schema:
        value = fields[f.name]
        if f.kind == "string":
            parts.append(struct.pack(">I", len(value)) + value)
        elif f.dim is None:
            parts.append(struct.pack(">" + _CODE[f.kind], value))
        else:
            parts.append(struct.pack(">%d%s" % (len(value), _CODE[f.kind]), *value))
    return b"".join(parts)


@dataclasses.dataclass(frozen=True)
class Parsed:
    ok: bool
    fields: dict = None
    reason: str = ""    # why it does not decode
    field: str = ""     # where


def ref_parse(schema, fingerprint, data):
    """Strict decoding of one datagram: the fields, or why and where it is not a valid encoding."""
    n = len(data)
    if n < 8 or data[:8] != fingerprint:
        return Parsed(False, reason="wrong fingerprint", field="fingerprint")
    offset, out = 8, {}
    for f in schema:
        if f.kind == "string":
            if n - offset < 4:
                return Parsed(False, reason="truncated", field=f.name)
            (length,) = struct.unpack_from(">I", data, offset)
            offset += 4
            if length < 1:
                return Parsed(False, reason="string length 0 (no room for its terminator)", field=f.name)
            if length > n - offset:
                return Parsed(False, reason="truncated", field=f.name)
            wire = data[offset:offset + length]
            offset += length
            if wire[-1] != 0:
                return Parsed(False, reason="string without NUL terminator", field=f.name)
            try:
                wire[:-1].decode("utf-8")
            except UnicodeDecodeError:
                return Parsed(False, reason="string not UTF-8", field=f.name)
            out[f.name] = wire
            continue
        if f.dim is None:
            count = 1
        elif isinstance(f.dim, int):
            count = f.dim
        else:
            count = out[f.dim]
            if count < 0:
                return Parsed(False, reason="negative count", field=f.dim)
        size = _SIZE[f.kind] * count
        if size > n - offset:
            return Parsed(False, reason="truncated", field=f.name)
        values = struct.unpack_from(">%d%s" % (count, _CODE[f.kind]), data, offset)
        offset += size
        out[f.name] = values[0] if f.dim is None else list(values)
    if offset != n:
        return Parsed(False, reason="trailing bytes", field="datagram")
    return Parsed(True, fields=out)


def _nonfinite(fields, names):
    bad = set()
    for name in names:
        value = fields[name]
        if isinstance(value, list):
            if not all(math.isfinite(x) for x in value):
                bad.add(name)
        elif not math.isfinite(value):
            bad.add(name)
    return bad


def _doubles(schema):
    return tuple(f.name for f in schema if f.kind == "double")


# ======================================================================================
# The channels: valid messages, the contract's rules, expected outputs, malformations.

@dataclasses.dataclass
class Channel:
    name: str                 # LCM channel
    key: str                  # row of the tables: the channel and, if not the default, the receiver's variant
    side: str                 # "controller", "emulator" or "bridge"
    lcm_type: type
    schema: tuple
    valid: object             # (rng, utime) -> fields of a valid message
    violations: object        # fields -> (set of fields that break the contract, ambiguous)
    check: object = None      # the package's pure check: message -> values
    make_receiver: object = None
    expected: object = None   # fields -> {output port: expected value}
    expiring: dict = dataclasses.field(default_factory=dict)  # output port -> expiry s (command receivers)
    unusual: object = None    # (rng, fields) -> fields: valid but unusual
    specials: tuple = ()      # (kind, weight, make(gen, utime) -> payload): type-specific malformations
    receiver_name: str = ""   # the receiver's name inside its Diagram in the running loop
    in_loop: bool = True

    @property
    def fingerprint(self):
        return self.lcm_type._get_packed_fingerprint()

    def encode(self, fields):
        return ref_encode(self.schema, self.fingerprint, fields)

    def parse(self, data):
        return ref_parse(self.schema, self.fingerprint, data)

    @property
    def slots(self):
        return {f.name for f in self.schema}


def _uniform(rng, n, lo, hi):
    return [rng.uniform(lo, hi) for _ in range(n)]


def _jaco_status_valid(rng, utime):
    return {"utime": utime, "num_joints": 7,
            "joint_position": _uniform(rng, 7, -math.pi, math.pi), "joint_velocity": _uniform(rng, 7, -0.8, 0.8),
            "joint_torque": _uniform(rng, 7, -30, 30), "joint_torque_external": _uniform(rng, 7, -30, 30),
            "joint_current": _uniform(rng, 7, 0, 3), "num_fingers": 3,
            "finger_position": _uniform(rng, 3, 0, 6800), "finger_velocity": _uniform(rng, 3, -100, 100),
            "finger_torque": _uniform(rng, 3, -1, 1), "finger_torque_external": _uniform(rng, 3, -1, 1),
            "finger_current": _uniform(rng, 3, 0, 1)}


def _jaco_command_valid(rng, utime):
    return {"utime": utime, "num_joints": 7, "joint_position": _uniform(rng, 7, -math.pi, math.pi),
            "joint_velocity": _uniform(rng, 7, -0.8, 0.8), "num_fingers": 3,
            "finger_position": _uniform(rng, 3, 0, 6800), "finger_velocity": [0.0, 0.0, 0.0]}


def _counts_and_finite(schema, velocity_scale=1.0):
    """Counts as expected and every double finite; with a ``velocity_scale``, the joint
    rates finite once scaled too (the receiver's rule since finding F2 was fixed)."""
    doubles = _doubles(schema)

    def violations(fields):
        bad = {c for c, n in (("num_joints", 7), ("num_fingers", 3)) if fields[c] != n}
        bad |= _nonfinite(fields, doubles)
        if velocity_scale != 1.0 and "joint_velocity" not in bad:
            try:
                if not all(math.isfinite(v * velocity_scale) for v in fields["joint_velocity"]):
                    bad.add("joint_velocity")
            except TypeError:
                pass
        return bad, False
    return violations


def _all_finite(schema):
    doubles = _doubles(schema)

    def violations(fields):
        return _nonfinite(fields, doubles), False
    return violations


def _base_status_valid(rng, utime):
    return {"utime": utime, "left_wheel_angle": rng.uniform(-200, 200), "right_wheel_angle": rng.uniform(-200, 200),
            "left_wheel_velocity": rng.uniform(-6.32, 6.32), "right_wheel_velocity": rng.uniform(-6.32, 6.32),
            "articulation_angle": rng.uniform(-0.7, 0.7), "pitch_angle": rng.uniform(-0.0949, 0.576)}


def _base_command_valid(rng, utime):
    return {"utime": utime, "left_wheel_velocity": rng.uniform(-6.32, 6.32),
            "right_wheel_velocity": rng.uniform(-6.32, 6.32), "pitch_rate": rng.uniform(-0.1, 0.1)}


def _unit_quaternion(rng):
    while True:
        q = [rng.gauss(0, 1) for _ in range(4)]
        norm = math.sqrt(sum(x * x for x in q))
        if norm > 1e-3:
            return [x / norm for x in q]


def _target_valid(rng, utime):
    target_id = rng.randint(-1, 5)
    if target_id == -1 and rng.random() < 0.5:
        position, quaternion = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
    else:
        position = [rng.uniform(-0.2, 0.9), rng.uniform(-0.8, 0.8), rng.uniform(-0.3, 0.9)]
        quaternion = _unit_quaternion(rng)
    return {"utime": utime, "target_id": target_id, "frame_name": FRAME, "position": position,
            "quaternion": quaternion}


def _quaternion_norm(q):
    return math.sqrt(math.fsum(x * x for x in q))


def _target_violations(fields):
    bad = set()
    if fields["target_id"] < -1:
        bad.add("target_id")
    if fields["frame_name"] != FRAME:
        bad.add("frame_name")
    bad |= _nonfinite(fields, ("position", "quaternion"))
    ambiguous = False
    if "quaternion" not in bad:
        off = abs(_quaternion_norm(fields["quaternion"]) - 1.0)
        if not off <= QUATERNION_TOLERANCE:
            bad.add("quaternion")
        ambiguous = abs(off - QUATERNION_TOLERANCE) < 1e-12
    return bad, ambiguous


def _request_valid(rng, utime):
    return {"utime": utime, "request": rng.randint(0, 6)}


def _request_violations(fields):
    return ({"request"} if fields["request"] < 0 else set()), False


def _estop_valid(rng, utime):
    return {"utime": utime, "command": rng.choice((1, 2))}


def _estop_violations(fields):
    return ({"command"} if fields["command"] not in (1, 2) else set()), False


def _extreme_doubles(rng, fields, names, k=None):
    slots = [(name, i) for name in names for i in range(len(fields[name]) if isinstance(fields[name], list) else 1)]
    for name, i in rng.sample(slots, min(len(slots), k or rng.randint(1, 4))):
        if isinstance(fields[name], list):
            fields[name][i] = rng.choice(EXTREME)
        else:
            fields[name] = rng.choice(EXTREME)
    return fields


def _doubles_unusual(schema, velocity_scale=1.0):
    """Extreme finite doubles; with a ``velocity_scale`` the joint velocities stay finite once
    scaled (a status whose scaled rate overflows is invalid: the receiver rejects it)."""
    names = _doubles(schema)

    def unusual(rng, fields):
        fields = _extreme_doubles(rng, fields, names)
        if velocity_scale != 1.0 and "joint_velocity" in fields:
            bound = DBL_MAX / velocity_scale
            fields["joint_velocity"] = [max(-bound, min(bound, v)) for v in fields["joint_velocity"]]
        return fields
    return unusual


UNIT_QUATERNIONS = ((1.0, 0.0, 0.0, 0.0), (-1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 0.0, -1.0),
                    (0.5, 0.5, 0.5, 0.5), (-0.0, 0.0, -0.0, 1.0), (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0))


def _target_unusual(rng, fields):
    choice = rng.randrange(4)
    if choice == 0:
        _extreme_doubles(rng, fields, ("position",))
    elif choice == 1:
        fields["quaternion"] = list(rng.choice(UNIT_QUATERNIONS))
    elif choice == 2:  # within the tolerance (never at its edge)
        scale = 1.0 + rng.uniform(-0.9, 0.9) * QUATERNION_TOLERANCE
        fields["quaternion"] = [x * scale for x in fields["quaternion"]]
    else:
        fields["target_id"] = rng.choice((INT32_MAX, 0, -1, rng.randint(6, INT32_MAX)))
    return fields


def _request_unusual(rng, fields):
    fields["request"] = rng.choice((0, INT32_MAX, rng.randint(7, INT32_MAX)))
    return fields


def _count_specials(channel_schema, count_offsets):
    """num_joints / num_fingers lies: the arrays as they were (an inconsistent datagram), or
    resized to the count (a consistent message with the wrong count)."""
    def raw(gen, utime):
        fields = gen.channel.valid(gen.rng, utime)
        fields[gen.rng.choice(("num_joints", "num_fingers"))] = gen.rng.choice(COUNTS + (gen.rng.randint(*_I32),))
        return gen.channel.encode(fields)

    def consistent(gen, utime):
        fields = gen.channel.valid(gen.rng, utime)
        count_field = gen.rng.choice(("num_joints", "num_fingers"))
        count = gen.rng.choice((0, 1, 2, 6, 8, 14, 64, gen.rng.randint(0, 64)))
        fields[count_field] = count
        for f in channel_schema:
            if f.dim == count_field:
                fields[f.name] = _uniform(gen.rng, count, -1, 1)
        return gen.channel.encode(fields)
    return (("count_raw", 5, raw), ("count_consistent", 5, consistent))


_I32 = (INT32_MIN, INT32_MAX)

BAD_FRAMES = (b"\0", b"ARM_BASE\0", b"arm_base \0", b" arm_base\0", b"arm_bas\0", b"arm_base_\0", b"arm_base\0\0",
              b"arm_base\0x\0", b"world\0", b"end_effector\0", b"arm_base/\0", "\u00e4rm_base".encode() + b"\0",
              b"arm\tbase\0", b"Arm_base\0")


def _target_specials():
    def frame(gen, utime):
        rng = gen.rng
        fields = gen.channel.valid(rng, utime)
        pick = rng.randrange(5)
        if pick == 0:
            fields["frame_name"] = rng.choice(BAD_FRAMES)
        elif pick == 1:
            fields["frame_name"] = "".join(rng.choice("abcdefghijklmnopqrstuvwxyz_ARM")
                                           for _ in range(rng.randint(0, 24))).encode() + b"\0"
        elif pick == 2:
            fields["frame_name"] = rng.randbytes(rng.randint(0, 24)) + b"\0"
        elif pick == 3:
            fields["frame_name"] = b"a" * rng.randint(100, 70_000) + b"\0"
        else:
            fields["frame_name"] = bytes(rng.choice((b"\xff", b"\xc3", b"\xed\xa0\x80", b"\xf0\x9f\x98"))) + FRAME
        return gen.channel.encode(fields)

    def frame_wire(gen, utime):
        """The frame's length or terminator wrong on the wire."""
        rng = gen.rng
        fields = gen.channel.valid(rng, utime)
        data = bytearray(gen.channel.encode(fields))
        at = 8 + 8 + 4  # utime, target_id: the string's length field
        pick = rng.randrange(3)
        if pick == 0:  # the terminator replaced
            data[at + 4 + len(FRAME) - 1] = rng.randint(1, 255)
        elif pick == 1:
            struct.pack_into(">I", data, at, max(0, len(FRAME) + rng.choice((-8, -2, -1, 1, 2, 8))))
        else:
            struct.pack_into(">I", data, at, rng.choice((0, 0xFFFFFFFF, 0x80000000, 0x7FFFFFFF, 56, 57)))
        return bytes(data)

    def quaternion(gen, utime):
        rng = gen.rng
        fields = gen.channel.valid(rng, utime)
        if fields["quaternion"] == [1.0, 0.0, 0.0, 0.0] and rng.random() < 0.5:
            fields["target_id"] = -1  # "no target" must still carry a unit quaternion
        pick = rng.randrange(3)
        if pick == 0:
            scale = rng.choice((0.0, 1e-300, 1e-10, 0.5, 1 - 1e-5, 1 - 3e-6, 1 + 3e-6, 1 + 1e-5, 2.0, 1e10, 1e200,
                                -2.0, -1e-5))
            fields["quaternion"] = [x * scale for x in fields["quaternion"]]
        elif pick == 1:
            i = rng.randrange(4)
            fields["quaternion"][i] += rng.choice((-1, 1)) * rng.choice((3e-6, 1e-3, 0.1, 1.0, 1e6))
        else:
            fields["quaternion"] = [rng.uniform(-2, 2) for _ in range(4)]
        return gen.channel.encode(fields)

    def target_id(gen, utime):
        fields = gen.channel.valid(gen.rng, utime)
        fields["target_id"] = gen.rng.choice((-2, -3, -100, INT32_MIN, gen.rng.randint(INT32_MIN, -2)))
        return gen.channel.encode(fields)
    return (("frame_name", 6, frame), ("frame_wire", 4, frame_wire), ("quaternion", 8, quaternion),
            ("target_id", 4, target_id))


def _request_specials():
    def request(gen, utime):
        fields = gen.channel.valid(gen.rng, utime)
        fields["request"] = gen.rng.choice((-1, -2, INT32_MIN, gen.rng.randint(INT32_MIN, -1)))
        return gen.channel.encode(fields)
    return (("request", 10, request),)


def _estop_specials():
    def command(gen, utime):
        fields = gen.channel.valid(gen.rng, utime)
        fields["command"] = gen.rng.choice((0, 3, -1, 127, -128, gen.rng.choice([c for c in range(-128, 128)
                                                                                   if c not in (1, 2)])))
        return gen.channel.encode(fields)
    return (("command", 12, command),)


def _setpoint_parts(limits):
    lo, hi, roll, adv = limits.pitch_lower, limits.pitch_upper, limits.roll_limit, limits.advance_max

    def valid(rng, utime):
        return {"utime": utime, "pitch_ref": rng.uniform(lo, hi),
                "roll_ref": 0.0 if rng.random() < 0.7 else rng.uniform(-roll, roll),
                "advance_ref": rng.uniform(0.0, adv)}

    def violations(fields):
        bad = _nonfinite(fields, ("pitch_ref", "roll_ref", "advance_ref"))
        if "pitch_ref" not in bad and not lo <= fields["pitch_ref"] <= hi:
            bad.add("pitch_ref")
        if "roll_ref" not in bad and not -roll <= fields["roll_ref"] <= roll:
            bad.add("roll_ref")
        if "advance_ref" not in bad and not limits.advance_min <= fields["advance_ref"] <= adv:
            bad.add("advance_ref")
        return bad, False

    def unusual(rng, fields):
        field, value = rng.choice((("pitch_ref", lo), ("pitch_ref", hi), ("roll_ref", roll), ("roll_ref", -roll),
                                   ("roll_ref", -0.0), ("advance_ref", 0.0), ("advance_ref", -0.0),
                                   ("advance_ref", adv), ("advance_ref", 5e-324)))
        fields[field] = value
        return fields

    def out_of_range(gen, utime):
        rng = gen.rng
        fields = valid(rng, utime)
        field, value = rng.choice((
            ("pitch_ref", lo - rng.choice((1e-12, 1e-4, 0.1, 1.0))), ("pitch_ref", hi + rng.choice((1e-12, 1e-4, 1.0))),
            ("pitch_ref", rng.choice((math.pi, -math.pi, DBL_MAX, -DBL_MAX))),
            ("roll_ref", rng.choice((1, -1)) * (roll + rng.choice((1e-12, 1e-4, 0.3)))),
            ("advance_ref", -rng.choice((1e-12, 0.01, 1.0))), ("advance_ref", adv + rng.choice((1e-12, 0.5, 94.99))),
            ("advance_ref", rng.choice((1e308, DBL_MAX)))))
        fields[field] = value
        return gen.channel.encode(fields)
    return valid, violations, unusual, (("range", 14, out_of_range),)


def _jaco_status_expected(scale):
    def expected(f):
        return {"position_measured": f["joint_position"], "velocity_measured": [v * scale for v in f["joint_velocity"]],
                "torque_measured": f["joint_torque"], "torque_external": f["joint_torque_external"],
                "current": f["joint_current"],
                "finger_position_measured": [x * FINGER_SDK_TO_URDF for x in f["finger_position"]],
                "finger_velocity_measured": [x * FINGER_SDK_TO_URDF for x in f["finger_velocity"]],
                "time_measured": [f["utime"] / 1e6], "valid": [1.0]}
    return expected


def _base_status_expected(f):
    return {"base.wheel_velocity_measured": [f["left_wheel_velocity"], f["right_wheel_velocity"]],
            "base.wheel_angle_measured": [f["left_wheel_angle"], f["right_wheel_angle"]],
            "base.articulation_measured": [f["articulation_angle"]], "base.pitch_measured": [f["pitch_angle"]],
            "time_measured": [f["utime"] / 1e6], "valid": [1.0]}


def _rotation(q):
    w, x, y, z = (v / _quaternion_norm(q) for v in q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _target_expected(f):
    X = np.eye(4)
    if f["target_id"] != -1:
        X[:3, :3] = _rotation(f["quaternion"])
        X[:3, 3] = f["position"]
    return {"perception.X_RT": X, "perception.target_id": [float(f["target_id"])],
            "time_measured": [f["utime"] / 1e6], "valid": [1.0]}


def _jaco_command_expected(f):
    return {"arm.position_commanded": f["joint_position"], "arm.velocity_commanded": f["joint_velocity"],
            "time_measured": [f["utime"] / 1e6], "valid": [1.0]}


def _base_command_expected(f):
    return {"base.wheel_velocity_commanded": [f["left_wheel_velocity"], f["right_wheel_velocity"]],
            "base.pitch_rate_commanded": [f["pitch_rate"]], "time_measured": [f["utime"] / 1e6], "valid": [1.0]}


def _request_expected(f):
    return {"perception.request": [float(f["request"])], "time_measured": [f["utime"] / 1e6], "valid": [1.0]}


def _estop_expected(f):
    return {"safety.estop": [float(f["command"])], "time_measured": [f["utime"] / 1e6], "valid": [1.0]}


def make_channels():
    """Every channel of the campaign, in table order (imports the package)."""
    from drake import lcmt_jaco_command, lcmt_jaco_status

    from agriq_drake import lcmtypes
    from agriq_drake.base_bridge import SetpointLimits
    from agriq_drake.stations.lcm import drivers
    from agriq_drake.stations.lcm.base import BaseStatusReceiver, check_base_status
    from agriq_drake.stations.lcm.jaco import JacoStatusReceiver, check_jaco_status
    from agriq_drake.stations.lcm.target import TargetReceiver, check_target

    channels = [
        Channel("KINOVA_JACO_STATUS", "KINOVA_JACO_STATUS", "controller", lcmt_jaco_status, JACO_STATUS,
                _jaco_status_valid, _counts_and_finite(JACO_STATUS), check=check_jaco_status,
                make_receiver=JacoStatusReceiver, expected=_jaco_status_expected(1.0),
                unusual=_doubles_unusual(JACO_STATUS), specials=_count_specials(JACO_STATUS, None),
                receiver_name="station/jaco_status_receiver"),
        Channel("KINOVA_JACO_STATUS", "KINOVA_JACO_STATUS (joint_velocity_scale=2)", "controller", lcmt_jaco_status,
                JACO_STATUS, _jaco_status_valid, _counts_and_finite(JACO_STATUS, velocity_scale=2.0),
                check=lambda m: check_jaco_status(m, joint_velocity_scale=2.0),
                make_receiver=lambda: JacoStatusReceiver(joint_velocity_scale=2.0),
                expected=_jaco_status_expected(2.0), unusual=_doubles_unusual(JACO_STATUS, velocity_scale=2.0),
                specials=_count_specials(JACO_STATUS, None), in_loop=False),
        Channel("AGRIQ_BASE_STATUS", "AGRIQ_BASE_STATUS", "controller", lcmtypes.lcmt_agriq_base_status, BASE_STATUS,
                _base_status_valid, _all_finite(BASE_STATUS), check=check_base_status,
                make_receiver=BaseStatusReceiver, expected=_base_status_expected,
                unusual=_doubles_unusual(BASE_STATUS), receiver_name="station/base_status_receiver"),
        Channel("AGRIQ_TARGET", "AGRIQ_TARGET", "controller", lcmtypes.lcmt_agriq_target, TARGET, _target_valid,
                _target_violations, check=check_target, make_receiver=TargetReceiver, expected=_target_expected,
                unusual=_target_unusual, specials=_target_specials(), receiver_name="station/target_receiver"),
    ]
    if hasattr(lcmtypes, "lcmt_agriq_estop"):
        try:
            from agriq_drake.stations.lcm.estop import EstopReceiver, check_estop
        except ImportError:
            pass
        else:
            channels.append(Channel(
                getattr(lcmtypes, "AGRIQ_ESTOP", "AGRIQ_ESTOP"), "AGRIQ_ESTOP", "controller", lcmtypes.lcmt_agriq_estop,
                ESTOP, _estop_valid, _estop_violations, check=check_estop, make_receiver=EstopReceiver,
                expected=_estop_expected, unusual=lambda rng, f: f, specials=_estop_specials(),
                receiver_name="station/estop_receiver"))
    channels += [
        Channel("KINOVA_JACO_COMMAND", "KINOVA_JACO_COMMAND", "emulator", lcmt_jaco_command, JACO_COMMAND,
                _jaco_command_valid, _counts_and_finite(JACO_COMMAND), check=drivers.check_jaco_command,
                make_receiver=drivers.JacoCommandReceiver, expected=_jaco_command_expected,
                expiring={"arm.velocity_commanded": drivers.ARM_COMMAND_EXPIRY},
                unusual=_doubles_unusual(JACO_COMMAND), specials=_count_specials(JACO_COMMAND, None),
                receiver_name="emulator/jaco_command_receiver"),
        Channel("AGRIQ_BASE_COMMAND", "AGRIQ_BASE_COMMAND", "emulator", lcmtypes.lcmt_agriq_base_command,
                BASE_COMMAND, _base_command_valid, _all_finite(BASE_COMMAND), check=drivers.check_base_command,
                make_receiver=drivers.BaseCommandReceiver, expected=_base_command_expected,
                expiring={"base.wheel_velocity_commanded": drivers.BASE_COMMAND_EXPIRY,
                          "base.pitch_rate_commanded": drivers.BASE_COMMAND_EXPIRY},
                unusual=_doubles_unusual(BASE_COMMAND), receiver_name="emulator/base_command_receiver"),
        Channel("AGRIQ_PERCEPTION_REQUEST", "AGRIQ_PERCEPTION_REQUEST", "emulator",
                lcmtypes.lcmt_agriq_perception_request, REQUEST, _request_valid, _request_violations,
                check=drivers.check_perception_request, make_receiver=drivers.PerceptionRequestReceiver,
                expected=_request_expected, unusual=_request_unusual, specials=_request_specials(),
                receiver_name="emulator/perception_request_receiver"),
    ]
    valid, violations, unusual, specials = _setpoint_parts(SetpointLimits.from_parameters())
    channels.append(Channel("AGRIQ_BASE_SETPOINT", "AGRIQ_BASE_SETPOINT", "bridge", lcmtypes.lcmt_agriq_base_setpoint,
                            SETPOINT, valid, violations, unusual=unusual, specials=specials, in_loop=False))
    return channels


def schema_mismatches(channels):
    """Where the reference schemas disagree with the generated classes (an empty list when they agree)."""
    names = {"int8": "int8_t", "int32": "int32_t", "int64": "int64_t", "double": "double", "string": "string"}
    out = []
    for ch in channels:
        t = ch.lcm_type
        ours = [(f.name, names[f.kind], None if f.dim is None else [f.dim]) for f in ch.schema]
        theirs = [(s, k, None if d is None else list(d)) for s, k, d in zip(t.__slots__, t.__typenames__,
                                                                             t.__dimensions__)]
        if ours != theirs:
            out.append(f"{ch.key}: reference {ours} != generated {theirs}")
            continue
        fields = ch.valid(random.Random(0), 123456)
        message = t.decode(ch.encode(fields))
        if message.encode() != ch.encode(fields):
            out.append(f"{ch.key}: the reference encoding does not round-trip through {t.__name__}")
    return out


# ======================================================================================
# Generators.

GENERIC_KINDS = (("valid", 6), ("unusual", 8), ("random", 5), ("random_body", 6), ("bitflip", 12), ("byteset", 5),
                 ("truncate", 8), ("extend", 6), ("fingerprint", 5), ("other_type", 4), ("nonfinite", 12),
                 ("stale", 6), ("same_utime", 3), ("duplicate", 3), ("late_duplicate", 2))
ACCEPTABLE_KINDS = ("valid", "unusual")


class Generator:
    """Payloads for one channel. ``next(last_utime, history)``: ``last_utime`` is the utime of the
    receiver's last accepted message (None before any), ``history`` the accepted datagrams, newest
    last; fresh messages get a newer utime so that only their defect can get them rejected."""

    def __init__(self, channel, rng, others, *, malformed_only=False):
        self.channel, self.rng, self.others = channel, rng, others
        doubles = _doubles(channel.schema)
        kinds = [(k, w) for k, w in GENERIC_KINDS if not (k == "nonfinite" and not doubles)]
        if malformed_only:
            kinds = [(k, w) for k, w in kinds if k not in ACCEPTABLE_KINDS]
        kinds += [(k, w) for k, w, _ in channel.specials]
        self._special = {k: make for k, _, make in channel.specials}
        self.kinds = [k for k, _ in kinds]
        self.weights = [w for _, w in kinds]

    def next(self, last_utime, history):
        kind = self.rng.choices(self.kinds, self.weights)[0]
        return kind, self.make(kind, last_utime, history)

    def _fresh_utime(self, last_utime):
        base = 1_000_000 if last_utime is None else last_utime
        return min(INT64_MAX, base + self.rng.randint(1, 20_000))

    def _base(self, utime, history):
        if history and self.rng.random() < 0.3:
            return history[-1]
        return self.channel.encode(self.channel.valid(self.rng, utime))

    def make(self, kind, last_utime, history):
        rng, ch = self.rng, self.channel
        utime = self._fresh_utime(last_utime)
        if kind in self._special:
            return self._special[kind](self, utime)
        if kind == "valid":
            return ch.encode(ch.valid(rng, utime))
        if kind == "unusual":
            fields = ch.valid(rng, utime)
            if last_utime is not None and rng.random() < 0.3:
                fields["utime"] = min(INT64_MAX, last_utime + rng.choice((1, 2**40)))
            return ch.encode(ch.unusual(rng, fields))
        if kind == "random":
            return rng.randbytes(rng.randint(0, 2 * len(self._base(utime, ())) + 16))
        if kind == "random_body":
            length = len(self._base(utime, ())) - 8
            return ch.fingerprint + rng.randbytes(length if rng.random() < 0.4 else rng.randint(0, 2 * length))
        if kind in ("bitflip", "byteset"):
            data = bytearray(self._base(utime, history))
            for _ in range(rng.randint(1, 8 if kind == "bitflip" else 4)):
                i = rng.randrange(len(data) * 8) if rng.random() < 0.1 else rng.randrange(64, len(data) * 8)
                if kind == "bitflip":
                    data[i // 8] ^= 1 << (i % 8)
                else:
                    data[i // 8] = rng.choice((0x00, 0xFF, 0x7F, 0x80, 0x01, 0xFE))
            return bytes(data)
        if kind == "truncate":
            data = self._base(utime, history)
            return data[:rng.randrange(len(data))]
        if kind == "extend":
            data = self._base(utime, history)
            return data + (data if rng.random() < 0.2 else rng.randbytes(rng.randint(1, 64)))
        if kind == "fingerprint":
            data = self._base(utime, history)
            fp = bytearray(ch.fingerprint)
            pick = rng.randrange(5)
            if pick == 0:
                fp = rng.randbytes(8)
            elif pick == 1:
                fp = rng.choice([o.fingerprint for o in self.others if o.fingerprint != ch.fingerprint])
            elif pick == 2:
                i = rng.randrange(64)
                fp[i // 8] ^= 1 << (i % 8)
            elif pick == 3:
                fp = fp[::-1]
            else:
                fp = bytes(8)
            return bytes(fp) + data[8:]
        if kind == "other_type":
            other = rng.choice([o for o in self.others if o.fingerprint != ch.fingerprint])
            return other.encode(other.valid(rng, utime))
        if kind == "nonfinite":
            fields = ch.valid(rng, utime)
            slots = [(f.name, i) for f in ch.schema if f.kind == "double"
                     for i in range(len(fields[f.name]) if isinstance(fields[f.name], list) else 1)]
            for name, i in rng.sample(slots, min(len(slots), rng.randint(1, 3))):
                if isinstance(fields[name], list):
                    fields[name][i] = rng.choice(NONFINITE)
                else:
                    fields[name] = rng.choice(NONFINITE)
            return ch.encode(fields)
        if kind in ("stale", "same_utime"):
            fields = ch.valid(rng, utime)
            if last_utime is not None:
                if kind == "same_utime":
                    fields["utime"] = last_utime
                else:
                    fields["utime"] = rng.choice((last_utime, last_utime - 1, last_utime - rng.randint(1, 10**6), 0,
                                                  -1, INT64_MIN, rng.randint(INT64_MIN, last_utime)))
                    fields["utime"] = max(INT64_MIN, fields["utime"])
            return ch.encode(fields)
        if kind == "duplicate":
            return history[-1] if history else ch.encode(ch.valid(rng, utime))
        if kind == "late_duplicate":
            if len(history) >= 2:
                return history[-rng.randint(2, len(history))]
            return history[-1] if history else ch.encode(ch.valid(rng, utime))
        raise ValueError(f"unknown kind {kind!r}")


# ======================================================================================
# Bookkeeping.

@dataclasses.dataclass
class Tally:
    """What one channel's campaign saw."""

    key: str
    side: str
    payloads: int = 0
    kinds: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    decode_failures: collections.Counter = dataclasses.field(default_factory=collections.Counter)  # by field
    rejections: collections.Counter = dataclasses.field(default_factory=collections.Counter)       # by field
    accepted: int = 0
    accepted_unusual: int = 0
    unchanged: int = 0
    raw: collections.Counter = dataclasses.field(default_factory=collections.Counter)   # raw-datagram receiver
    pure: collections.Counter = dataclasses.field(default_factory=collections.Counter)  # decode_message + check
    problems: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    notes: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    examples: dict = dataclasses.field(default_factory=dict)
    signatures: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    extra: dict = dataclasses.field(default_factory=dict)
    seconds: float = 0.0

    def problem(self, category, path, kind, payload, detail, signature=None, max_examples=3):
        self.problems[category] += 1
        self.signatures[(category, signature or detail.split("\n")[0][:120])] += 1
        examples = self.examples.setdefault(category, [])
        if len(examples) < max_examples:
            examples.append({"path": path, "kind": kind, "payload_hex": bytes(payload[:160]).hex()
                             + ("..." if len(payload) > 160 else ""), "payload_bytes": len(payload),
                             "detail": detail[:3000]})

    def note(self, category, path, kind, payload, detail, max_examples=2):
        self.notes[category] += 1
        examples = self.examples.setdefault("note: " + category, [])
        if len(examples) < max_examples:
            examples.append({"path": path, "kind": kind, "payload_hex": bytes(payload[:160]).hex()
                             + ("..." if len(payload) > 160 else ""), "payload_bytes": len(payload),
                             "detail": detail[:3000]})

    @property
    def ok(self):
        return not any(self.problems.values())

    def record(self):
        return {"key": self.key, "side": self.side, "payloads": self.payloads, "kinds": dict(self.kinds),
                "decode_failures": dict(self.decode_failures), "rejections": dict(self.rejections),
                "accepted": self.accepted, "accepted_unusual": self.accepted_unusual, "unchanged": self.unchanged,
                "raw": dict(self.raw), "pure": dict(self.pure), "problems": dict(self.problems),
                "notes": dict(self.notes), "examples": self.examples,
                "signatures": [{"category": c, "signature": s, "count": n} for (c, s), n in self.signatures.items()],
                "extra": self.extra, "seconds": self.seconds, "ok": self.ok}


def field_of(reason):
    """(field, compound) of a rejection reason, or (None, False) when it does not read
    ``<field>: expected <...>, received <...>``. Indices are dropped: "joint_position[3]" is
    joint_position; a compound "a, b[1]" resolves to b (and says so)."""
    match = REASON.match(reason)
    if not match:
        return None, False
    field = match.group("field")
    index = re.search(r"\[(\d+)\]$", field)
    base = field[:index.start()] if index else field
    parts = [p.strip() for p in base.split(",")]
    if len(parts) > 1:
        if index and int(index.group(1)) < len(parts):
            return parts[int(index.group(1))], True
        return base, True
    return base, False


def _safe_repr(value):
    try:
        return repr(value)[:300]
    except Exception:  # noqa: BLE001
        return "<unprintable>"


# ======================================================================================
# Part A: decode and validation.

class Feed:
    """One receiver, fed the way the running code feeds it (``mode`` "serializer": a
    TolerantSerializer decodes into the subscriber's value, which is fixed on the input) or
    with raw datagrams (``mode`` "raw")."""

    def __init__(self, channel, mode):
        from pydrake.common.value import AbstractValue
        from pydrake.systems.framework import PortDataType

        from agriq_drake.stations.lcm.messages import TolerantSerializer

        self.channel, self.mode, self._make_value = channel, mode, AbstractValue.Make
        self.receiver = channel.make_receiver()
        self.receiver.set_name(f"fuzz_{mode}_receiver")
        self.context = self.receiver.CreateDefaultContext()
        self.port = self.receiver.get_input_port(0)
        self.serializer = TolerantSerializer(channel.lcm_type) if mode == "serializer" else None
        self.value = AbstractValue.Make(channel.lcm_type())
        self.port.FixValue(self.context, self.value)
        self.outputs = [(self.receiver.get_output_port(i).get_name(), self.receiver.get_output_port(i),
                         self.receiver.get_output_port(i).get_data_type() == PortDataType.kAbstractValued)
                        for i in range(self.receiver.num_output_ports())]
        self.last_fields = None   # reference fields of the last accepted message (None: none, or not decodable)

    def memory(self):
        return self.receiver.memory(self.context)

    def step(self, payload, parsed, violations, ambiguous, kind, t, tally):
        """Present one payload, evaluate every output, commit; check all against the oracle.
        Returns True if the receiver accepted it."""
        path = "receiver via TolerantSerializer" if self.mode == "serializer" else "receiver fed raw datagrams"
        counter = None if self.mode == "serializer" else tally.raw
        context = self.context
        context.SetTime(t)
        before = self.memory()
        failures = self.serializer.failures() if self.serializer else 0
        try:
            if self.serializer:
                self.serializer.Deserialize(payload, self.value)
                self.port.FixValue(context, self.value)
            else:
                self.port.FixValue(context, self._make_value(payload))
            after = self.memory()
            outputs = {}
            for name, port, abstract in self.outputs:
                value = port.Eval(context)
                outputs[name] = np.array(value.GetAsMatrix4() if abstract else value, dtype=float)
            self.receiver.ExecuteForcedEvents(context)
        except Exception:  # noqa: BLE001 - the point of the campaign
            tally.problem("crash", path, kind, payload, traceback.format_exc(), signature=f"{path}: exception")
            tally.extra.setdefault(f"resets_{self.mode}", []).append(t)
            self.__init__(self.channel, self.mode)
            return False
        decode_failed = bool(self.serializer) and self.serializer.failures() > failures
        accepted = after.accepted > before.accepted
        rejected = after.rejections > before.rejections
        actual = "decode_failure" if decode_failed else "accept" if accepted else "reject" if rejected else "unchanged"
        if decode_failed and (accepted or rejected):
            tally.problem("miscount", path, kind, payload, f"a datagram the serializer rejected changed the "
                          f"receiver: accepted {accepted}, rejected {rejected}")
        # The oracle, from the receiver's state before this payload.
        stale = parsed.ok and before.utime is not None and parsed.fields["utime"] <= before.utime
        if self.serializer:
            if not parsed.ok:
                expected = "decode_failure"
            elif payload == before.examined_key:
                expected = "unchanged"
            else:
                expected = "reject" if violations or stale else "accept"
        else:
            if payload == before.examined_key or payload == b"":
                expected = "unchanged"
            elif not parsed.ok:
                expected = "reject"
            else:
                expected = "reject" if violations or stale else "accept"
        signature = (f"{parsed.field}: {parsed.reason}" if not parsed.ok else
                     ", ".join(sorted(violations)) if violations else "utime not newer" if stale else "valid")
        if actual == "accept" and expected != "accept" and not ambiguous:
            tally.problem("malformed_accepted", path, kind, payload,
                          f"accepted; the oracle expected {expected} ({signature})", signature=signature)
        elif expected == "accept" and actual != "accept" and not ambiguous:
            reason = self.serializer.last_failure() if decode_failed else after.last_rejection
            tally.problem("valid_rejected", path, kind, payload, f"{actual}: {reason}", signature=reason[:80])
        elif actual != expected and not ambiguous:
            tally.note("classification", path, kind, payload, f"{actual}, the oracle expected {expected} "
                       f"({signature})")
        # The reason of a rejection.
        if actual in ("decode_failure", "reject"):
            reason = self.serializer.last_failure() if decode_failed else after.last_rejection
            self._check_reason(reason, actual, parsed, violations, stale, kind, payload, path, tally)
            field, _ = field_of(reason)
            bucket = tally.decode_failures if actual == "decode_failure" else tally.rejections
            if counter is not None:
                counter["rejections" if actual == "reject" else "decode_failures"] += 1
            else:
                bucket[field or "?"] += 1
        elif counter is not None:
            counter[actual] += 1
        elif actual == "accept":
            tally.accepted += 1
            tally.accepted_unusual += kind == "unusual"
        else:
            tally.unchanged += 1
        if accepted:
            self.last_fields = parsed.fields if parsed.ok else None
        self._check_outputs(outputs, after, t, kind, payload, path, tally)
        if after.utime is not None and after.utime > 2**62:  # the stream would run out of newer utimes
            tally.note("reset", path, kind, payload, f"utime {after.utime}: a new receiver")
            tally.extra.setdefault(f"resets_{self.mode}", []).append(t)
            self.__init__(self.channel, self.mode)
        return accepted

    def _check_reason(self, reason, actual, parsed, violations, stale, kind, payload, path, tally):
        check_reason(reason, actual, parsed, violations, stale, self.channel, kind, payload, path, tally)

    def _check_outputs(self, outputs, memory, t, kind, payload, path, tally):
        ch = self.channel
        valid = outputs["valid"][0]
        for name, value in outputs.items():
            if name == "status_age":
                age = value[0]
                if valid == 0.0:
                    if age != math.inf:
                        tally.problem("output_mismatch", path, kind, payload, f"status_age {age} before any message")
                elif not (math.isfinite(age) and age >= 0.0 and abs(age - (t - memory.accepted_time)) <= 1e-9):
                    tally.problem("nonfinite_output" if not math.isfinite(age) else "output_mismatch", path, kind,
                                  payload, f"status_age {age}, expected {t - memory.accepted_time}")
            elif not np.all(np.isfinite(value)):
                tally.problem("nonfinite_output", path, kind, payload, f"output {name} = {value.tolist()}",
                              signature=f"{name} not finite")
        if valid != (0.0 if memory.values is None else 1.0):
            tally.problem("output_mismatch", path, kind, payload, f"valid = {valid}")
        if valid != 1.0 or self.last_fields is None:
            return
        for name, expected in ch.expected(self.last_fields).items():
            expected = np.array(expected, dtype=float)
            if name in ch.expiring:
                age = t - memory.accepted_time
                if abs(age - ch.expiring[name]) < 1e-9:
                    continue
                if age > ch.expiring[name]:
                    expected = np.zeros_like(expected)
            got = outputs[name]
            if name == "perception.X_RT":
                same = np.array_equal(got[:3, 3], expected[:3, 3]) and np.allclose(got, expected, rtol=0, atol=1e-9)
            else:
                same = got.shape == expected.shape and np.array_equal(got, expected)
            if not same and np.all(np.isfinite(got)):
                tally.problem("output_mismatch", path, kind, payload, f"output {name} = {got.tolist()}, the last "
                              f"accepted message says {expected.tolist()}", signature=f"{name}")


def check_reason(reason, actual, parsed, violations, stale, channel, kind, payload, path, tally):
    """The reason reads "<field>: expected <...>, received <...>" and names a field that is wrong."""
    if len(reason) > tally.extra.get("longest_reason", 0):
        tally.extra["longest_reason"] = len(reason)
        tally.extra["longest_reason_example"] = f"{kind}: {reason[:100]}..."
    field, compound = field_of(reason)
    if field is None:
        tally.problem("bad_format", path, kind, payload, f"reason {reason!r}", signature=reason[:60])
        return
    if "received one that raised" in reason:
        tally.note("internal", path, kind, payload, reason)
    if compound:
        tally.note("compound_field", path, kind, payload, reason)
    everything = channel.slots | {"datagram", "fingerprint", "message"}
    if actual == "decode_failure" or not parsed.ok:
        allowed = {"fingerprint"} if parsed.reason == "wrong fingerprint" else everything
    elif violations or stale:
        allowed = set(violations) | ({"utime"} if stale else set())
    else:
        return  # a valid message rejected: reported as valid_rejected
    if field not in allowed:
        tally.problem("wrong_field", path, kind, payload, f"{reason!r} names {field!r}; wrong: {sorted(allowed)}",
                      signature=f"{field} named, {sorted(allowed)} wrong")


def _values_finite(values):
    """Whether every number in a check function's result is finite."""
    if isinstance(values, dict):
        return all(_values_finite(v) for v in values.values())
    if isinstance(values, (tuple, list)):
        return all(_values_finite(v) for v in values)
    if hasattr(values, "GetAsMatrix4"):
        return bool(np.all(np.isfinite(values.GetAsMatrix4())))
    return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))


def pure_step(channel, payload, parsed, violations, ambiguous, kind, tally):
    """decode_message + the channel's check on one payload (utime is not theirs to check)."""
    from agriq_drake.stations.lcm.messages import MessageRejected, decode_message

    path = "decode_message + check"
    try:
        message = decode_message(channel.lcm_type, payload)
    except MessageRejected as error:
        outcome, reason = "decode_failure", str(error)
        if not reason.startswith(f"{error.field}: expected "):
            tally.problem("bad_format", path, kind, payload, f"{reason!r} does not start with its field")
    except Exception:  # noqa: BLE001
        tally.problem("crash", path, kind, payload, traceback.format_exc(), signature="decode_message raised")
        return
    else:
        try:
            with np.errstate(all="ignore"):
                values = channel.check(message)
        except MessageRejected as error:
            outcome, reason = "reject", str(error)
            if not reason.startswith(f"{error.field}: expected "):
                tally.problem("bad_format", path, kind, payload, f"{reason!r} does not start with its field")
        except Exception:  # noqa: BLE001
            tally.problem("crash", path, kind, payload, traceback.format_exc(), signature="check raised")
            return
        else:
            outcome, reason = "accept", ""
            if not _values_finite(values):
                tally.problem("nonfinite_output", path, kind, payload, f"check returned {_safe_repr(values)}",
                              signature="check returned a non-finite value")
    tally.pure[outcome] += 1
    content_ok = parsed.ok and not violations
    signature = f"{parsed.field}: {parsed.reason}" if not parsed.ok else ", ".join(sorted(violations)) or "valid"
    if outcome == "accept" and not content_ok and not ambiguous:
        tally.problem("malformed_accepted", path, kind, payload, f"accepted; the oracle says {signature}",
                      signature=signature)
    elif outcome != "accept" and content_ok and not ambiguous:
        tally.problem("valid_rejected", path, kind, payload, reason, signature=reason[:80])
    elif outcome == "reject" and not parsed.ok:
        tally.note("classification", path, kind, payload, f"decoded, then rejected ({reason}); the oracle: "
                   f"{signature}")
    if outcome != "accept":
        check_reason(reason, outcome, parsed, violations, False, channel, kind, payload, path, tally)


def run_channel(channel, n, seed, channels):
    """Part A for one channel: ``n`` payloads three ways (the bridge's channel through the bridge)."""
    rng = random.Random(f"{seed}:{channel.key}")
    gen = Generator(channel, rng, channels)
    tally = Tally(channel.key, channel.side)
    start = time.perf_counter()
    if channel.side == "bridge":
        run_bridge(channel, n, gen, tally)
    else:
        now = [0.0]
        logger = logging.getLogger(RECEIVER_LOGGER)
        handler, propagate = _LogCount(clock=lambda: now[0]), logger.propagate
        logger.addHandler(handler)
        logger.propagate = False  # counted here, not printed
        try:
            serializer_feed, raw_feed = Feed(channel, "serializer"), Feed(channel, "raw")
            history = collections.deque(maxlen=16)
            for i in range(n):
                before = serializer_feed.memory()
                kind, payload = gen.next(before.utime, history)
                parsed = channel.parse(payload)
                violations, ambiguous = channel.violations(parsed.fields) if parsed.ok else (set(), False)
                tally.payloads += 1
                tally.kinds[kind] += 1
                pure_step(channel, payload, parsed, violations, ambiguous, kind, tally)
                t = now[0] = (i + 1) * PART_A_DT
                resets = len(tally.extra.get("resets_serializer", ()))
                if serializer_feed.step(payload, parsed, violations, ambiguous, kind, t, tally):
                    history.append(payload)
                if len(tally.extra.get("resets_serializer", ())) != resets:
                    history.clear()  # a new receiver: the old messages would be new to it
                raw_feed.step(payload, parsed, violations, ambiguous, kind, t, tally)
        finally:
            logger.removeHandler(handler)
            logger.propagate = propagate
        _check_part_a_log(handler.records, n * PART_A_DT, tally)
    tally.seconds = time.perf_counter() - start
    return tally


def _check_part_a_log(records, span, tally):
    period = log_period()
    lines, others = receiver_log(records)
    tally.extra["log_period_s"] = period
    tally.extra["log_lines"] = {name: len(v) for name, v in lines.items()}
    tally.extra["log_span_s"] = span
    tally.extra["longest_log_line"] = max((length for v in lines.values() for _, _, length in v), default=0)
    if others:
        tally.extra["log_other_lines"] = others[:3]
    if period is None:
        return
    for mode in ("serializer", "raw"):
        name = f"fuzz_{mode}_receiver"
        resets = tally.extra.get(f"resets_{mode}", [])
        for problem in log_rate_problems(lines.get(name, []), span, period, resets):
            tally.problem("log_unbounded", f"{mode} receiver's log", "-", b"", problem)
        reported = sum(count for _, count, _ in lines.get(name, []))
        rejections = tally.raw["rejections"] if mode == "raw" else sum(tally.rejections.values())
        if reported > rejections:
            tally.problem("miscount", f"{mode} receiver's log", "-", b"", f"the log reports {reported} rejections, "
                          f"the receiver counted {rejections}")
        if rejections and not lines.get(name):
            tally.problem("log_unbounded", f"{mode} receiver's log", "-", b"", f"{rejections} rejections, no log line")


class _Port:
    """A serial port that keeps what is written."""

    def __init__(self):
        self.lines = []

    def write(self, data):
        self.lines.append(bytes(data))
        return len(data)

    def flush(self):
        pass


def _rounded_within(value, x, lo, hi):
    """``value`` is ``x`` with 4 decimals, rounded, but never past [lo, hi] (docs/lcm_contract.md)."""
    if abs(value - x) <= 0.5e-4 + 1e-9:
        return True
    nearest = round(x * 1e4) / 1e4
    return abs(value - x) <= 1e-4 + 1e-9 and (nearest > hi or nearest < lo)


class _NoBus:
    """Stands for the bridge's ``lcm.LCM``: datagrams are handed to ``handle_datagram`` directly.
    (benchmarks/lcm.py would shadow the LCM package for ``import lcm`` run from benchmarks/.)"""

    def subscribe(self, channel, handler):
        return (channel, handler)

    def unsubscribe(self, subscription):
        pass


_LINE = re.compile(rb"^<(-?\d+\.\d{4}),(-?\d+\.\d{4}),(-?\d+\.\d{4})>\n$")


def run_bridge(channel, n, gen, tally):
    """AGRIQ_BASE_SETPOINT through BaseBridge.handle_datagram: forwarded / refused / duplicate, the
    line written, the refusal log's rate."""
    from agriq_drake.base_bridge import REFUSAL_LOG_INTERVAL, BaseBridge, SetpointLimits

    limits = SetpointLimits.from_parameters()
    port, logs, clock = _Port(), [], [0.0]
    bridge = BaseBridge(port, limits=limits, lcm=_NoBus(), log=logs.append, clock=lambda: clock[0])
    path = "BaseBridge.handle_datagram"
    last_datagram, last_utime = None, None
    history = collections.deque(maxlen=16)
    bounds = {"pitch_ref": (limits.pitch_lower, limits.pitch_upper), "roll_ref": (-limits.roll_limit,
              limits.roll_limit), "advance_ref": (limits.advance_min, limits.advance_max)}
    try:
        for i in range(n):
            clock[0] = i * 0.01
            if last_utime is not None and last_utime > 2**62:  # no newer utime left: a new bridge
                tally.note("reset", path, "-", b"", f"utime {last_utime}: a new bridge")
                tally.extra.setdefault("bridge_statistics", []).append(bridge.statistics)
                bridge.close()
                bridge = BaseBridge(port, limits=limits, lcm=_NoBus(), log=logs.append, clock=lambda: clock[0])
                last_datagram, last_utime = None, None
                history.clear()
            kind, payload = gen.next(last_utime, history)
            parsed = channel.parse(payload)
            violations, _ = channel.violations(parsed.fields) if parsed.ok else (set(), False)
            tally.payloads += 1
            tally.kinds[kind] += 1
            written = len(port.lines)
            try:
                outcome = bridge.handle_datagram(payload)
            except Exception:  # noqa: BLE001
                tally.problem("crash", path, kind, payload, traceback.format_exc(), signature="handle_datagram raised")
                continue
            stale = parsed.ok and last_utime is not None and parsed.fields["utime"] <= last_utime
            if payload == last_datagram:
                expected = "duplicate"
            elif not parsed.ok or stale or violations:
                expected = "refused"
            else:
                expected = "forwarded"
            signature = (f"{parsed.field}: {parsed.reason}" if not parsed.ok else
                         ", ".join(sorted(violations)) if violations else "utime not newer" if stale else "valid")
            action = outcome.action
            if action == "forwarded" and expected != "forwarded":
                tally.problem("malformed_accepted", path, kind, payload, f"forwarded {outcome.line!r}; the oracle "
                              f"expected {expected} ({signature})", signature=signature)
            elif expected == "forwarded" and action != "forwarded":
                tally.problem("valid_rejected", path, kind, payload, f"{action}: {outcome.reason}",
                              signature=outcome.reason[:80])
            elif action != expected:
                tally.note("classification", path, kind, payload, f"{action}, the oracle expected {expected}")
            if action == "refused":
                field, _ = field_of(outcome.reason)
                (tally.rejections if parsed.ok else tally.decode_failures)[field or "?"] += 1
                check_reason(outcome.reason, "reject" if parsed.ok else "decode_failure", parsed, violations, stale,
                             channel, kind, payload, path, tally)
                if field is not None and field != outcome.field:
                    tally.problem("wrong_field", path, kind, payload, f"Outcome.field {outcome.field!r} but the "
                                  f"reason names {field!r}")
            elif action == "duplicate":
                tally.unchanged += 1
            elif action == "forwarded":
                tally.accepted += 1
                tally.accepted_unusual += kind == "unusual"
                last_datagram, last_utime = payload, bridge.statistics.last_utime
                history.append(payload)
                line = port.lines[-1] if len(port.lines) > written else b""
                match = _LINE.match(line)
                if not match:
                    tally.problem("output_mismatch", path, kind, payload, f"line {line!r}")
                else:
                    for (name, (lo, hi)), text in zip(bounds.items(), match.groups()):
                        value = float(text)
                        if not (math.isfinite(value) and lo - 1e-12 <= value <= hi + 1e-12):
                            tally.problem("nonfinite_output" if not math.isfinite(value) else "output_mismatch",
                                          path, kind, payload, f"{name} {text!r} outside [{lo}, {hi}] in {line!r}")
                        elif parsed.ok and not _rounded_within(value, parsed.fields[name], lo, hi):
                            tally.problem("output_mismatch", path, kind, payload,
                                          f"{name} {text!r} for {parsed.fields[name]!r} in {line!r}")
            else:
                tally.problem("crash", path, kind, payload, f"unexpected outcome {outcome!r}")
        previous = tally.extra.pop("bridge_statistics", [])
        stats = bridge.statistics
        stats = dataclasses.replace(stats, refused=stats.refused + sum(p.refused for p in previous),
                                    forwarded=stats.forwarded + sum(p.forwarded for p in previous),
                                    duplicates=stats.duplicates + sum(p.duplicates for p in previous))
        resets = len(previous)
        refusal_lines = [line for line in logs if line.startswith("refused")]
        mentioned = sum(int(m) for line in refusal_lines for m in re.findall(r"\(and (\d+) more refused", line))
        elapsed = clock[0]
        bound = math.floor(elapsed / REFUSAL_LOG_INTERVAL) + 1 + resets
        tally.extra.update({"refused": stats.refused, "forwarded": stats.forwarded, "duplicates": stats.duplicates,
                            "refusal_log_lines": len(refusal_lines), "refusals_mentioned_in_log": mentioned,
                            "log_bound": bound, "elapsed_s": elapsed, "log_interval_s": REFUSAL_LOG_INTERVAL})
        if len(refusal_lines) > bound:
            tally.problem("log_unbounded", path, "-", b"", f"{len(refusal_lines)} refusal lines in {elapsed:.2f} s, "
                          f"more than one per {REFUSAL_LOG_INTERVAL} s")
        refused = sum(tally.rejections.values()) + sum(tally.decode_failures.values())
        if len(refusal_lines) + mentioned > stats.refused or stats.refused != refused:
            tally.problem("miscount", path, "-", b"", f"refused {stats.refused}, counted {refused}, logged "
                          f"{len(refusal_lines)} + {mentioned} mentioned")
        if stats.forwarded != tally.accepted or stats.duplicates != tally.unchanged:
            tally.problem("miscount", path, "-", b"", f"statistics: forwarded {stats.forwarded}, duplicates "
                          f"{stats.duplicates}; counted forwarded {tally.accepted}, duplicates {tally.unchanged}")
    finally:
        bridge.close()


def part_a(channels, n, seed, *, only=None, progress=print):
    tallies = []
    for ch in channels:
        if only and ch.name not in only and ch.key not in only:
            continue
        tally = run_channel(ch, n, seed, channels)
        progress(f"  [A] {ch.key}: {tally.payloads} payloads in {tally.seconds:.1f} s, "
                 f"{sum(tally.problems.values())} problems")
        tallies.append(tally)
    return tallies


# ======================================================================================
# Part B: the running loop.

KNOWN_UNDECODABLE_BUT_DECODED = {"string without NUL terminator", "string not UTF-8"}


@contextlib.contextmanager
def capture_serializers():
    """While building, record the TolerantSerializer of every subscriber that
    agriq_drake.stations.lcm.wiring.subscribe makes, by channel (instrumentation of this
    process only; nothing is changed on disk)."""
    import agriq_drake.stations.lcm.wiring as wiring

    original = wiring.MakeTolerantLcmSubscriber
    captured = {}

    def make(channel, lcm_type, lcm, **kwargs):
        subscriber, serializer = original(channel, lcm_type, lcm, **kwargs)
        captured[channel] = serializer
        return subscriber, serializer
    wiring.MakeTolerantLcmSubscriber = make
    try:
        yield captured
    finally:
        wiring.MakeTolerantLcmSubscriber = original


class _LogCount(logging.Handler):
    """Keeps every record: (clock(), logger name, level, message)."""

    def __init__(self, clock=None):
        super().__init__(logging.DEBUG)
        self.records = []
        self.clock = clock

    def emit(self, record):
        try:
            message = record.getMessage()
        except Exception:  # noqa: BLE001
            message = str(record.msg)
        self.records.append((self.clock() if self.clock else None, record.name, record.levelname, message))


RECEIVER_LOGGER = "agriq_drake.lcm"
_LOG_LINE = re.compile(r"^(?P<name>[^:]+): (?P<count>-?\d+) message\(s\) rejected")


def log_period():
    """The receivers' LOG_PERIOD (s), or None if this version of the package does not log rejections."""
    try:
        from agriq_drake.stations.lcm.receiver import LOG_PERIOD
    except ImportError:
        return None
    return float(LOG_PERIOD)


def receiver_log(records):
    """{receiver name: [(time, count reported, line length)]} of the receivers' rejection lines, and the
    other records of that logger."""
    lines, others = collections.defaultdict(list), []
    for t, name, _, message in records:
        if name != RECEIVER_LOGGER:
            continue
        match = _LOG_LINE.match(message)
        if match:
            lines[match.group("name")].append((t, int(match.group("count")), len(message)))
        else:
            others.append(message[:200])
    return dict(lines), others


def log_rate_problems(lines, span, period, resets=()):
    """Lines of one receiver more often than once per ``period`` of context time (a reset, i.e. a
    new receiver of the same name, may log again at once)."""
    problems = []
    times = [t for t, _, _ in lines]
    allowed = span / period + 1 + len(resets)
    if len(times) > allowed:
        problems.append(f"{len(times)} lines in {span:.2f} s, more than {allowed:.0f}")
    for a, b in zip(times, times[1:]):
        if b - a < period - 1e-9 and not any(a < r <= b for r in resets):
            problems.append(f"two lines {b - a:.4f} s apart (at {a:.3f} s and {b:.3f} s)")
            break
    if any(count <= 0 for _, count, _ in lines):
        problems.append(f"a line reports {min(c for _, c, _ in lines)} rejections")
    return problems


COMMAND_CHANNELS = ("KINOVA_JACO_COMMAND", "AGRIQ_BASE_COMMAND", "AGRIQ_PERCEPTION_REQUEST")


class Monitor:
    """Every datagram on the loop's channels, except the ones this campaign injected."""

    def __init__(self, lcm, channels):
        self.real = {ch: [] for ch in channels}
        self.pending = {ch: collections.Counter() for ch in channels}
        for ch in channels:
            lcm.Subscribe(ch, lambda data, ch=ch: self._on(ch, data))

    def _on(self, channel, data):
        data = bytes(data)
        pending = self.pending[channel]
        if pending[data] > 0:
            pending[data] -= 1
            return
        self.real[channel].append(data)

    def injecting(self, channel, data):
        self.pending[channel][data] += 1


def _find_receiver(diagram, path):
    system = diagram
    for name in path.split("/"):
        if not system.HasSubsystemNamed(name):
            return None
        system = system.GetSubsystemByName(name)
    return system


@dataclasses.dataclass
class LoopRun:
    end_time: float = 0.0
    wall_seconds: float = 0.0
    phase: str = ""
    report: list = dataclasses.field(default_factory=list)
    exception: str = ""
    real: dict = dataclasses.field(default_factory=dict)
    injected: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    injected_kinds: dict = dataclasses.field(default_factory=dict)
    expected: dict = dataclasses.field(default_factory=dict)  # channel -> Counter(decode_failure, reject, unchanged)
    skipped_known: int = 0
    counts: dict = dataclasses.field(default_factory=dict)    # channel -> serializer and receiver counts
    last_rejection: dict = dataclasses.field(default_factory=dict)
    log_records: list = dataclasses.field(default_factory=list)
    printed: str = ""
    stopped_samples: int = 0
    samples: int = 0


def run_loop(channels, *, m, seed, duration=None, end_time=None, expected_ticks=2700, progress=print):
    """One run of the task through LCM: inject ``m`` malformed datagrams (0: the reference run).

    Stops at ``end_time`` if given; otherwise when the task is done and all ``m`` are injected,
    or at ``duration`` (default: the scenario's)."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeLcmSimulation
    from agriq_drake.scenario import load_scenario
    from agriq_drake.stations.perception import vineyard_grasp_poses
    from agriq_drake.systems.pick_supervisor import Phase

    scenario = load_scenario(scenario_name="Kinematic")
    _, poses = vineyard_grasp_poses()
    poses = list(poses)[:1]
    lcm = DrakeLcm("memq://")
    with capture_serializers() as serializers:
        diagram = MakeLcmSimulation(scenario, poses, lcm=lcm).diagram
    loop = []
    for ch in channels:
        if ch.in_loop and ch.receiver_name:
            receiver = _find_receiver(diagram, ch.receiver_name)
            if receiver is not None:
                loop.append((ch, receiver))
    names = sorted({ch.name for ch, _ in loop} | set(COMMAND_CHANNELS))
    monitor = Monitor(lcm, names)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    contexts = {ch.name: receiver.GetMyContextFromRoot(root) for ch, receiver in loop}
    rng = random.Random(f"{seed}:loop")
    generators = {ch.name: Generator(ch, random.Random(f"{seed}:loop:{ch.key}"), channels, malformed_only=True)
                  for ch, _ in loop}
    period = scenario.controller.control_period
    duration = scenario.simulation_duration if duration is None else duration
    if duration < scenario.simulation_duration:
        expected_ticks = min(expected_ticks, int(duration / period))
    # 20 % more than an even spread, so that all m are in before the end; injection stops at m.
    probability = min(1.0, 1.2 * m / max(1, len(loop) * expected_ticks)) if m else 0.0
    run = LoopRun(injected_kinds={ch.name: collections.Counter() for ch, _ in loop},
                  expected={ch.name: collections.Counter() for ch, _ in loop})
    has_stopped = diagram.HasOutputPort("safety.stopped")
    handler = _LogCount(clock=root.get_time)
    root_logger = logging.getLogger()
    old_level = root_logger.level
    root_logger.addHandler(handler)
    root_logger.setLevel(logging.DEBUG)
    receiver_logger = logging.getLogger(RECEIVER_LOGGER)
    propagate = receiver_logger.propagate
    receiver_logger.addHandler(handler)
    receiver_logger.propagate = False  # counted here, not printed by the handlers of the root logger
    printed = io.StringIO()
    start = time.perf_counter()
    phase = None
    total = 0
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
            simulator.Initialize()
            k = 0
            while True:
                simulator.AdvanceTo(k * period + period / 2)
                done = phase == Phase.DONE
                if total < m:
                    p = 1.0 if done else probability
                    for ch, receiver in loop:
                        if total >= m or rng.random() >= p:
                            continue
                        total += _inject(ch, receiver, contexts[ch.name], generators[ch.name], monitor, lcm, run)
                simulator.AdvanceTo((k + 1) * period)
                k += 1
                if k % 10 == 0:
                    phase = Phase(int(diagram.GetOutputPort("phase").Eval(root)[0]))
                    if has_stopped:
                        run.samples += 1
                        run.stopped_samples += diagram.GetOutputPort("safety.stopped").Eval(root)[0] > 0.5
                now = root.get_time()
                if end_time is not None:
                    if now >= end_time - 1e-9:
                        break
                elif (phase == Phase.DONE and total >= m) or now >= duration - 1e-9:
                    break
    except Exception:  # noqa: BLE001 - the campaign reports it
        run.exception = traceback.format_exc()
    finally:
        root_logger.removeHandler(handler)
        root_logger.setLevel(old_level)
        receiver_logger.removeHandler(handler)
        receiver_logger.propagate = propagate
    run.wall_seconds = time.perf_counter() - start
    run.end_time = root.get_time()
    run.printed = printed.getvalue()
    run.log_records = handler.records
    try:
        run.phase = Phase(int(diagram.GetOutputPort("phase").Eval(root)[0])).name
        run.report = [(o.reached, o.placed, o.reason) for o in diagram.GetOutputPort("report").Eval(root)]
    except Exception:  # noqa: BLE001
        run.phase = "?"
    run.real = monitor.real
    for ch, receiver in loop:
        context = contexts[ch.name]
        serializer = serializers.get(ch.name)
        run.counts[ch.name] = {"accepted": receiver.accepted(context), "rejections": receiver.rejections(context),
                               "decode_failures": serializer.failures() if serializer else None,
                               "duplicates": serializer.duplicates() if serializer else None}
        run.last_rejection[ch.name] = receiver.last_rejection(context)
    return run


def _inject(channel, receiver, context, generator, monitor, lcm, run):
    """Publish one datagram the oracle says must be rejected; returns 1 (0 if none was found)."""
    memory = receiver.memory(context)
    history = monitor.real[channel.name][-8:]
    for _ in range(50):
        kind, payload = generator.next(memory.utime, history)
        parsed = channel.parse(payload)
        if not parsed.ok:
            if parsed.reason in KNOWN_UNDECODABLE_BUT_DECODED:
                run.skipped_known += 1  # the package decodes these (finding F1): their accounting differs
                continue
            expected = "decode_failure"
            break
        violations, ambiguous = channel.violations(parsed.fields)
        if ambiguous:
            continue
        if payload == memory.examined_key:
            expected = "unchanged"
            break
        if violations or (memory.utime is not None and parsed.fields["utime"] <= memory.utime):
            expected = "reject"
            break
    else:
        return 0
    monitor.injecting(channel.name, payload)
    lcm.Publish(channel.name, payload)
    run.injected[channel.name] += 1
    run.injected_kinds[channel.name][kind] += 1
    run.expected[channel.name][expected] += 1
    return 1


def check_commands(channels_by_name, real):
    """Every command the controller published: decodes (strictly), right counts, finite."""
    out = {}
    for name in COMMAND_CHANNELS:
        ch = channels_by_name[name]
        stats = collections.Counter()
        largest = collections.defaultdict(float)
        examples = []
        for data in real.get(name, []):
            stats["published"] += 1
            parsed = ch.parse(data)
            if not parsed.ok:
                stats["undecodable"] += 1
                examples.append(f"undecodable: {parsed.field}: {parsed.reason}: {data[:80].hex()}")
                continue
            violations, _ = ch.violations(parsed.fields)
            nonfinite = _nonfinite(parsed.fields, _doubles(ch.schema))
            if nonfinite:
                stats["nonfinite"] += 1
                examples.append(f"non-finite {sorted(nonfinite)}: {data[:80].hex()}")
            elif violations:
                stats["malformed"] += 1
                examples.append(f"breaks {sorted(violations)}: {data[:80].hex()}")
            for f in ch.schema:
                if f.kind == "double" and not nonfinite:
                    value = parsed.fields[f.name]
                    largest[f.name] = max(largest[f.name], max(map(abs, value)) if isinstance(value, list)
                                          else abs(value))
        out[name] = {"published": stats["published"], "undecodable": stats["undecodable"],
                     "nonfinite": stats["nonfinite"], "malformed": stats["malformed"], "examples": examples[:3],
                     "largest_abs": dict(largest)}
    return out


def part_b(channels, m, seed, *, duration=None, progress=print):
    """The running loop with ``m`` injected datagrams, then the reference run; the record and its problems."""
    by_name = {ch.name: ch for ch in channels if ch.key == ch.name}
    progress(f"  [B] running the task with {m} malformed datagrams injected ...")
    fuzzed = run_loop(channels, m=m, seed=seed, duration=duration, progress=progress)
    progress(f"  [B] injected {sum(fuzzed.injected.values())} in {fuzzed.end_time:.2f} s simulated "
             f"({fuzzed.wall_seconds:.1f} s wall), phase {fuzzed.phase}; the reference run ...")
    clean = run_loop(channels, m=0, seed=seed, end_time=fuzzed.end_time, progress=progress)
    progress(f"  [B] reference: {clean.end_time:.2f} s simulated ({clean.wall_seconds:.1f} s wall), "
             f"phase {clean.phase}")
    problems, notes = [], []
    if fuzzed.exception:
        problems.append(f"exception out of AdvanceTo with injection:\n{fuzzed.exception}")
    if clean.exception:
        problems.append(f"exception out of AdvanceTo in the reference run:\n{clean.exception}")
    commands = check_commands(by_name, fuzzed.real)
    for name, stats in commands.items():
        if stats["nonfinite"] or stats["undecodable"] or stats["malformed"]:
            problems.append(f"{name}: {stats['nonfinite']} non-finite, {stats['undecodable']} undecodable, "
                            f"{stats['malformed']} malformed published commands: {stats['examples']}")
        if not stats["published"]:
            problems.append(f"{name}: nothing published")
    rows = []
    for name in fuzzed.injected_kinds:
        counts, reference, expected = fuzzed.counts[name], clean.counts[name], fuzzed.expected[name]
        injected = fuzzed.injected[name]
        decode_failures = counts["decode_failures"]
        rejections = counts["rejections"] - reference["rejections"]
        unchanged = injected - rejections - (decode_failures or 0)
        row = {"channel": name, "side": by_name[name].side, "injected": injected,
               "expected": dict(expected), "decode_failures": decode_failures, "rejections": rejections,
               "unchanged": unchanged, "accepted": counts["accepted"], "accepted_reference": reference["accepted"],
               "serializer_duplicates": counts["duplicates"], "last_rejection": fuzzed.last_rejection[name],
               "kinds": dict(fuzzed.injected_kinds[name])}
        rows.append(row)
        if counts["accepted"] != reference["accepted"]:
            problems.append(f"{name}: accepted {counts['accepted']} with injection, {reference['accepted']} without")
        if decode_failures is not None and decode_failures != expected["decode_failure"]:
            problems.append(f"{name}: {decode_failures} decode failures counted, {expected['decode_failure']} "
                            f"undecodable datagrams injected")
        if rejections != expected["reject"]:
            problems.append(f"{name}: {rejections} rejections counted, {expected['reject']} rejectable injected")
        if reference["rejections"] or (reference["decode_failures"] or 0):
            notes.append(f"{name}: the reference run rejected {reference['rejections']} and failed to decode "
                         f"{reference['decode_failures']}")
    identical = {}
    for name in sorted(set(fuzzed.real) | set(clean.real)):
        a, b = fuzzed.real.get(name, []), clean.real.get(name, [])
        same = a == b
        first = None if same else next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        identical[name] = {"same": same, "published": len(a), "reference": len(b), "first_difference": first}
        if not same:
            problems.append(f"{name}: the published stream differs from the reference run's at message {first} "
                            f"({len(a)} vs {len(b)} messages)")
    if fuzzed.phase != clean.phase or fuzzed.report != clean.report:
        problems.append(f"the task ended {fuzzed.phase} {fuzzed.report} with injection, {clean.phase} {clean.report} "
                        f"without")
    if duration is None and fuzzed.phase != "DONE":
        problems.append(f"the task did not complete: phase {fuzzed.phase}")
    total_rejections = sum(r["rejections"] + (r["decode_failures"] or 0) for r in rows)
    period = log_period()
    lines, other_receiver_lines = receiver_log(fuzzed.log_records)
    log = {}
    for row in rows:
        name = row["channel"]
        receiver = by_name[name].receiver_name.split("/")[-1]
        mine = lines.get(receiver, [])
        times = [t for t, _, _ in mine]
        log[name] = {"receiver": receiver, "lines": len(mine), "reported": sum(c for _, c, _ in mine),
                     "rejections": row["rejections"], "decode_failures": row["decode_failures"],
                     "min_spacing_s": min((b - a for a, b in zip(times, times[1:])), default=None),
                     "longest_line": max((length for _, _, length in mine), default=0)}
        if period is not None:
            problems.extend(f"{name}: the log of {receiver}: {p}" for p in log_rate_problems(mine, fuzzed.end_time,
                                                                                             period))
            if row["rejections"] and not mine:
                problems.append(f"{name}: {row['rejections']} rejections and no log line")
        if log[name]["reported"] > row["rejections"]:
            problems.append(f"{name}: the log reports {log[name]['reported']} rejections, {row['rejections']} counted")

    def others(run):
        return ([f"{level}:{logger}:{message}"[:200] for _, logger, level, message in run.log_records
                 if logger != RECEIVER_LOGGER] + run.printed.splitlines())
    other_lines, reference_other = others(fuzzed), others(clean)
    if len(other_lines) > len(reference_other) or receiver_log(clean.log_records)[0]:
        notes.append(f"log lines other than the receivers' with injection: {other_lines[:3]}; without: "
                     f"{reference_other[:3]}")
    record = {"m": m, "injected": sum(fuzzed.injected.values()), "end_time_s": fuzzed.end_time,
              "wall_s": fuzzed.wall_seconds, "reference_wall_s": clean.wall_seconds, "phase": fuzzed.phase,
              "reference_phase": clean.phase, "report": fuzzed.report, "rows": rows, "commands": commands,
              "identical": identical, "skipped_known": fuzzed.skipped_known,
              "log_period_s": period, "log": log, "other_log_lines": len(other_lines),
              "reference_other_log_lines": len(reference_other),
              "reference_receiver_log_lines": sum(len(v) for v in receiver_log(clean.log_records)[0].values()),
              "log_examples": [m[:240] for _, logger, _, m in fuzzed.log_records if logger == RECEIVER_LOGGER][:3],
              "unparsed_receiver_log_lines": other_receiver_lines[:3],
              "rejections_counted": total_rejections,
              "safety_stopped_samples": [fuzzed.stopped_samples, fuzzed.samples],
              "reference_safety_stopped_samples": [clean.stopped_samples, clean.samples],
              "problems": problems, "notes": notes, "ok": not problems}
    record["ok"] = not problems
    return record


# ======================================================================================
# Report.

def _fields_text(counter, limit=8):
    items = counter.most_common()
    text = ", ".join(f"{field} {count}" for field, count in items[:limit])
    if len(items) > limit:
        text += f", {len(items) - limit} more fields ({sum(c for _, c in items[limit:])})"
    return text or "-"


def format_tally(t):
    lines = [f"{t.key}  ({t.side} side)"]

    def row(label, value, detail=""):
        lines.append(f"  {label:<34}{value:>10}   {detail}".rstrip())
    row("payloads", t.payloads, "kinds: " + ", ".join(f"{k} {n}" for k, n in sorted(t.kinds.items())))
    if t.side == "bridge":
        row("refused, not decodable", sum(t.decode_failures.values()), _fields_text(t.decode_failures))
        row("refused, decodable", sum(t.rejections.values()), _fields_text(t.rejections))
        row("forwarded", t.accepted, f"of which valid-but-unusual {t.accepted_unusual}")
        row("duplicates ignored", t.unchanged)
        e = t.extra
        if e:
            row("refusal log lines", e["refusal_log_lines"], f"at most 1 per {e['log_interval_s']:g} s: bound "
                f"{e['log_bound']} over {e['elapsed_s']:.0f} s of clock; {e['refusals_mentioned_in_log']} more "
                "counted in them")
    else:
        row("decode failures (TolerantSerializer)", sum(t.decode_failures.values()), _fields_text(t.decode_failures))
        row("rejections (receiver)", sum(t.rejections.values()), _fields_text(t.rejections))
        row("accepted", t.accepted, f"of which valid-but-unusual {t.accepted_unusual}")
        row("unchanged (same message held)", t.unchanged)
        row("raw datagrams into a 2nd receiver", sum(t.raw.values()),
            ", ".join(f"{k} {n}" for k, n in sorted(t.raw.items())))
        row("decode_message + check", sum(t.pure.values()), ", ".join(f"{k} {n}" for k, n in sorted(t.pure.items())))
    row("crashes (must be 0)", t.problems["crash"])
    others = {k: v for k, v in t.problems.items() if k != "crash" and v}
    row("other problems (must be 0)", sum(others.values()), ", ".join(f"{k} {v}" for k, v in sorted(others.items())))
    notes = {k: v for k, v in t.notes.items() if v}
    if notes:
        row("notes", sum(notes.values()), ", ".join(f"{k} {v}" for k, v in sorted(notes.items())))
    if "log_lines" in t.extra:
        e = t.extra
        counts = ", ".join(f"{name.removeprefix('fuzz_').removesuffix('_receiver')}-fed {n}"
                           for name, n in sorted(e["log_lines"].items())) or "none"
        bound = ("the receivers do not log" if e["log_period_s"] is None else
                 f"at most 1 per {e['log_period_s']:g} s per receiver over {e['log_span_s']:g} s of context time")
        row("rejection log lines", sum(e["log_lines"].values()), f"{counts}; {bound}; longest line "
            f"{e['longest_log_line']} ch")
    if t.extra.get("longest_reason"):
        row("longest rejection reason", f"{t.extra['longest_reason']} ch", t.extra["longest_reason_example"][:90])
    row("time", f"{t.seconds:.1f} s", f"{1e6 * t.seconds / max(1, t.payloads):.0f} us per payload, all paths")
    for (category, signature), count in sorted(t.signatures.items()):
        lines.append(f"    ! {category}: {signature} (x{count})")
    return "\n".join(lines)


def format_summary(tallies):
    headers = ("channel", "side", "payloads", "decode fail", "rejected", "accepted", "unchanged", "crashes",
               "problems", "time s", "result")
    rows = [(t.key, t.side, t.payloads, sum(t.decode_failures.values()), sum(t.rejections.values()), t.accepted,
             t.unchanged, t.problems["crash"], sum(v for k, v in t.problems.items() if k != "crash"),
             f"{t.seconds:.1f}", "PASS" if t.ok else "FAIL") for t in tallies]
    return _common.format_table(rows, headers)


def format_part_b(b):
    lines = [f"task: phase {b['phase']} at {b['end_time_s']:.2f} s simulated (reference run: {b['reference_phase']}), "
             f"report {b['report']}",
             f"injected {b['injected']} malformed datagrams (target {b['m']}) half-way between ticks; "
             f"{b['wall_s']:.1f} s wall (reference run {b['reference_wall_s']:.1f} s)"]
    headers = ("channel", "side", "injected", "decode fail", "rejected", "unchanged", "expected (d/r/u)",
               "accepted", "accepted ref", "last rejection")
    rows = [(r["channel"], r["side"], r["injected"], "n/a" if r["decode_failures"] is None else r["decode_failures"],
             r["rejections"], r["unchanged"], "/".join(str(r["expected"].get(k, 0)) for k in
                                                       ("decode_failure", "reject", "unchanged")),
             r["accepted"], r["accepted_reference"], (r["last_rejection"] or "-")[:70]) for r in b["rows"]]
    lines.append(_common.format_table(rows, headers))
    headers = ("published command channel", "messages", "non-finite", "undecodable", "malformed", "largest |value|")
    rows = [(name, s["published"], s["nonfinite"], s["undecodable"], s["malformed"],
             ", ".join(f"{k} {v:.3g}" for k, v in s["largest_abs"].items()) or "-")
            for name, s in b["commands"].items()]
    lines.append(_common.format_table(rows, headers))
    same = [name for name, v in b["identical"].items() if v["same"]]
    differ = [f"{name} (at {v['first_difference']})" for name, v in b["identical"].items() if not v["same"]]
    lines.append(f"published streams byte-identical to the reference run: {len(same)}/{len(b['identical'])}"
                 + (f"; differ: {', '.join(differ)}" if differ else f" ({', '.join(same)})"))
    stopped, samples = b["safety_stopped_samples"]
    if samples:
        rs, rn = b["reference_safety_stopped_samples"]
        lines.append(f"safety.stopped = 1 in {stopped}/{samples} samples (every 100 ms), reference {rs}/{rn}")
    period = b["log_period_s"]
    lines.append("rejection log (agriq_drake.lcm logger) while running: " + (
        "the receivers do not log (no LOG_PERIOD in agriq_drake.stations.lcm.receiver)" if period is None else
        f"at most one line per receiver per {period:g} s of context time"))
    headers = ("channel", "receiver", "log lines", "rejections reported", "rejections", "decode failures (not in "
               "the log)", "min spacing s", "longest line")
    rows = [(name, v["receiver"], v["lines"], v["reported"], v["rejections"],
             "n/a" if v["decode_failures"] is None else v["decode_failures"],
             "-" if v["min_spacing_s"] is None else f"{v['min_spacing_s']:.2f}", v["longest_line"])
            for name, v in b["log"].items()]
    lines.append(_common.format_table(rows, headers))
    lines.append(f"other log lines: {b['other_log_lines']} with injection, {b['reference_other_log_lines']} without; "
                 f"receiver lines in the reference run: {b['reference_receiver_log_lines']}")
    if b["log_examples"]:
        lines.append("  e.g. " + "\n       ".join(b["log_examples"][:2]))
    if b["skipped_known"]:
        lines.append(f"candidates skipped (strings the package decodes but the strict oracle does not, finding F1): "
                     f"{b['skipped_known']}")
    for problem in b["problems"]:
        lines.append(f"  ! {problem}")
    for note in b["notes"]:
        lines.append(f"  note: {note}")
    lines.append(f"result: {'PASS' if b['ok'] else 'FAIL'}")
    return "\n".join(lines)


def run(*, quick=False, n=None, m=None, seed=0, parts="AB", only=None, progress=print, duration=None):
    """The campaign: {"channels": [...], "part_a": [Tally], "part_b": record or None, "schema": [...]}."""
    n = (QUICK_N if quick else FULL_N) if n is None else n
    m = (QUICK_M if quick else FULL_M) if m is None else m
    if duration is None and quick:
        duration = QUICK_DURATION
    # Everything the campaign runs is imported now: a tree edited while the campaign runs cannot mix
    # modules of two versions into one run.
    import importlib

    for module in ("agriq_drake.builders", "agriq_drake.scenario", "agriq_drake.stations.contract",
                   "agriq_drake.stations.hardware_station", "agriq_drake.stations.perception",
                   "agriq_drake.systems.pick_supervisor"):
        importlib.import_module(module)

    channels = make_channels()
    result = {"n": n, "m": m, "seed": seed, "quick": quick, "channels": [c.key for c in channels],
              "schema": schema_mismatches(channels), "part_a": [], "part_b": None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if "A" in parts:
            result["part_a"] = part_a(channels, n, seed, only=only, progress=progress)
        if "B" in parts:
            result["part_b"] = part_b(channels, m, seed, duration=duration, progress=progress)
    result["warnings"] = collections.Counter(f"{w.category.__name__}: {w.message} ({os.path.basename(w.filename)}:"
                                             f"{w.lineno})" for w in caught)
    result["ok"] = (not result["schema"] and all(t.ok for t in result["part_a"])
                    and (result["part_b"] is None or result["part_b"]["ok"]))
    return result


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"CI size: N = {QUICK_N}, M = {QUICK_M}, Part B over "
                        f"the first {QUICK_DURATION:g} s of the task")
    parser.add_argument("--n", type=int, help=f"payloads per channel in Part A (default {FULL_N})")
    parser.add_argument("--m", type=int, help=f"malformed datagrams injected in Part B (default {FULL_M})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--part", choices=("A", "B", "AB"), default="AB")
    parser.add_argument("--channel", action="append", help="Part A on this channel only (repeatable)")
    parser.add_argument("--json", metavar="PATH", help="also write the record as JSON")
    args = parser.parse_args(argv)
    started = datetime.datetime.now(datetime.timezone.utc)
    machine = _common.machine_info()
    code = _common.code_state(["agriq_drake/stations/lcm", "agriq_drake/base_bridge.py", "benchmarks/safety_fuzz.py"])
    command = "python benchmarks/safety_fuzz.py" + "".join(f" {a}" for a in (sys.argv[1:] if argv is None else argv))
    size = "QUICK (CI) run" if args.quick else "full run"
    print(f"Malformed-input campaign (docs/safety.md rule 5), {size}"
          f", seed {args.seed}, {started:%Y-%m-%d %H:%M:%S} UTC")
    print(f"machine: {machine['cpu']}, {machine['cores']} cores ({machine['cores_usable']} usable), Python "
          f"{machine['python']}, numpy {machine['numpy']}, drake {machine['drake']}")
    changes = code["uncommitted"]
    print(f"code:    commit {code['commit']} ({code['commit_subject']}); {len(changes)} uncommitted file(s) under "
          f"agriq_drake/, models/, benchmarks/" + (f": {', '.join(c.split()[-1] for c in changes)}" if changes else ""))
    print(f"         receivers' sources sha256 {code['sources_sha256_12']} (agriq_drake/stations/lcm/, base_bridge.py, "
          "benchmarks/safety_fuzz.py)")
    print(f"command: {command}", flush=True)
    start = time.perf_counter()
    result = run(quick=args.quick, n=args.n, m=args.m, seed=args.seed, parts=args.part, only=args.channel)
    if result["schema"]:
        print("\nreference schemas disagree with the generated types:\n  " + "\n  ".join(result["schema"]))
    if result["part_a"]:
        print(f"\n=== Part A: decode and validation, N = {result['n']} payloads per channel ===")
        for tally in result["part_a"]:
            print()
            print(format_tally(tally))
        print("\nSummary, Part A")
        print(format_summary(result["part_a"]))
    if result["part_b"] is not None:
        print(f"\n=== Part B: the running loop (MakeLcmSimulation, kinematic scenario, one target, memq), "
              f"M = {result['m']} ===")
        print(format_part_b(result["part_b"]))
    if result["warnings"]:
        print("\nwarnings raised meanwhile: " + "; ".join(f"{w} (x{n})" for w, n in result["warnings"].items()))
    total = time.perf_counter() - start
    after = _common.code_state(["agriq_drake/stations/lcm", "agriq_drake/base_bridge.py",
                                "benchmarks/safety_fuzz.py"])
    if (after["commit"], after["sources_sha256_12"], after["diff_sha256_12"]) != (
            code["commit"], code["sources_sha256_12"], code["diff_sha256_12"]):
        print(f"\nNOTE: the tree changed while the campaign ran (now commit {after['commit']}, receivers' sources "
              f"sha256 {after['sources_sha256_12']}); every module was imported at the start, so the run measured "
              "the code of the header")
    print(f"\ncampaign {'PASS' if result['ok'] else 'FAIL'}; {total:.1f} s")
    if args.json:
        record = {"date_utc": started.isoformat(timespec="seconds"), "command": command, "machine": machine,
                  "code": code, "seconds": total, "n": result["n"], "m": result["m"], "seed": args.seed,
                  "quick": args.quick, "schema": result["schema"], "ok": result["ok"],
                  "part_a": [t.record() for t in result["part_a"]], "part_b": result["part_b"],
                  "warnings": dict(result["warnings"])}
        with open(args.json, "w") as fp:
            json.dump(record, fp, indent=1, default=str)
        print(f"wrote {args.json}")
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
