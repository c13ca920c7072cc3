"""The channels of the malformed-input campaign: for each subscribed channel its schema, its
valid and unusual messages, the contract's rules (docs/lcm_contract.md) and the outputs a
receiver must give for an accepted message.
"""

import dataclasses
import math
import random
import struct

import numpy as np

from agriq_drake.testing.fuzz.wire import (
    BASE_COMMAND, BASE_STATUS, COUNTS, DBL_MAX, ESTOP, EXTREME, FINGER_SDK_TO_URDF, FRAME, INT32_MAX, INT32_MIN,
    JACO_COMMAND, JACO_STATUS, QUATERNION_TOLERANCE, REQUEST, SETPOINT, TARGET, _doubles, _nonfinite,
    ref_encode, ref_parse)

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
    in_loop: bool = True      # part B injects it into the running loop (to the receiver of its side)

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
                unusual=_doubles_unusual(JACO_STATUS), specials=_count_specials(JACO_STATUS, None)),
        Channel("KINOVA_JACO_STATUS", "KINOVA_JACO_STATUS (joint_velocity_scale=2)", "controller", lcmt_jaco_status,
                JACO_STATUS, _jaco_status_valid, _counts_and_finite(JACO_STATUS, velocity_scale=2.0),
                check=lambda m: check_jaco_status(m, joint_velocity_scale=2.0),
                make_receiver=lambda **kwargs: JacoStatusReceiver(joint_velocity_scale=2.0, **kwargs),
                expected=_jaco_status_expected(2.0), unusual=_doubles_unusual(JACO_STATUS, velocity_scale=2.0),
                specials=_count_specials(JACO_STATUS, None), in_loop=False),
        Channel("AGRIQ_BASE_STATUS", "AGRIQ_BASE_STATUS", "controller", lcmtypes.lcmt_agriq_base_status, BASE_STATUS,
                _base_status_valid, _all_finite(BASE_STATUS), check=check_base_status,
                make_receiver=BaseStatusReceiver, expected=_base_status_expected,
                unusual=_doubles_unusual(BASE_STATUS)),
        Channel("AGRIQ_TARGET", "AGRIQ_TARGET", "controller", lcmtypes.lcmt_agriq_target, TARGET, _target_valid,
                _target_violations, check=check_target, make_receiver=TargetReceiver, expected=_target_expected,
                unusual=_target_unusual, specials=_target_specials()),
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
                expected=_estop_expected, unusual=lambda rng, f: f, specials=_estop_specials()))
    channels += [
        Channel("KINOVA_JACO_COMMAND", "KINOVA_JACO_COMMAND", "emulator", lcmt_jaco_command, JACO_COMMAND,
                _jaco_command_valid, _counts_and_finite(JACO_COMMAND), check=drivers.check_jaco_command,
                make_receiver=drivers.JacoCommandReceiver, expected=_jaco_command_expected,
                # the default receiver: drake-jaco-driver and the arm's own buffer
                expiring={"arm.velocity_commanded": drivers.KINOVA_BUFFER},
                unusual=_doubles_unusual(JACO_COMMAND), specials=_count_specials(JACO_COMMAND, None)),
        Channel("AGRIQ_BASE_COMMAND", "AGRIQ_BASE_COMMAND", "emulator", lcmtypes.lcmt_agriq_base_command,
                BASE_COMMAND, _base_command_valid, _all_finite(BASE_COMMAND), check=drivers.check_base_command,
                make_receiver=drivers.BaseCommandReceiver, expected=_base_command_expected,
                expiring={"base.wheel_velocity_commanded": drivers.BASE_COMMAND_EXPIRY,
                          "base.pitch_rate_commanded": drivers.BASE_COMMAND_EXPIRY},
                unusual=_doubles_unusual(BASE_COMMAND)),
        Channel("AGRIQ_PERCEPTION_REQUEST", "AGRIQ_PERCEPTION_REQUEST", "emulator",
                lcmtypes.lcmt_agriq_perception_request, REQUEST, _request_valid, _request_violations,
                check=drivers.check_perception_request, make_receiver=drivers.PerceptionRequestReceiver,
                expected=_request_expected, unusual=_request_unusual, specials=_request_specials()),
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
