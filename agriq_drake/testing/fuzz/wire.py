"""The reference side of the malformed-input campaign (docs/safety.md rule 5): the wire.

A struct-level reference encoder and decoder of every subscribed LCM type (strict LCM wire
format: exact length, counts >= 0, strings with a NUL terminator and UTF-8 text), the special
values the generators draw from, and the form every rejection reason must have.
"""

import dataclasses
import math
import re
import struct
import sys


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
