"""Part A of the malformed-input campaign: decode and validation, payload by payload.

The generators of malformed and valid payloads, the tally of verdicts, and the three ways
each payload goes (pure, as the running code does, raw), each compared with the oracle.
"""

import collections
import dataclasses
import logging
import math
import random
import re
import time
import traceback

import numpy as np

from agriq_drake.testing.fuzz.wire import INT64_MAX, INT64_MIN, NONFINITE, PART_A_DT, REASON, _doubles
from agriq_drake.testing.fuzz.logs import RECEIVER_LOGGER, _LogCount, log_period, log_rate_problems, receiver_log
from agriq_drake.timing import TIMING
from agriq_drake.lcmtypes import AGRIQ_ESTOP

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
    """One receiver, fed the way the running code feeds it (``mode`` "serializer": on the
    controller's side the receiver takes each datagram from its DatagramQueue, as the hardware
    station's do; on the emulator's a TolerantSerializer decodes into the subscriber's value,
    which is fixed on the input) or with raw datagrams (``mode`` "raw")."""

    def __init__(self, channel, mode):
        from pydrake.common.value import AbstractValue
        from pydrake.systems.framework import PortDataType

        from agriq_drake.stations.lcm.messages import DatagramQueue, TolerantSerializer

        self.channel, self.mode, self._make_value = channel, mode, AbstractValue.Make
        self.queue = DatagramQueue(channel.lcm_type) if mode == "serializer" and channel.side == "controller" else None
        self.receiver = channel.make_receiver() if self.queue is None else channel.make_receiver(queue=self.queue)
        self.receiver.set_name(f"fuzz_{mode}_receiver")
        self.context = self.receiver.CreateDefaultContext()
        self.serializer = (TolerantSerializer(channel.lcm_type) if mode == "serializer" and self.queue is None
                           else None)
        # What counts the datagrams that do not decode: the queue, the serializer's queue, or nothing (raw).
        self.decoder = self.queue if self.queue is not None else self.serializer
        self.port = None if self.queue is not None else self.receiver.get_input_port(0)
        self.value = AbstractValue.Make(channel.lcm_type())
        if self.port is not None:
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
        path = ("receiver via its DatagramQueue" if self.queue is not None else "receiver via TolerantSerializer"
                if self.mode == "serializer" else "receiver fed raw datagrams")
        counter = None if self.mode == "serializer" else tally.raw
        context = self.context
        context.SetTime(t)
        before = self.memory()
        failures = self.decoder.failures() if self.decoder else 0
        try:
            if self.queue is not None:
                self.queue.hear(payload)
                self.receiver.take_in(context)
            elif self.serializer:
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
        decode_failed = bool(self.decoder) and self.decoder.failures() > failures
        accepted = after.accepted > before.accepted
        rejected = after.rejections > before.rejections
        actual = "decode_failure" if decode_failed else "accept" if accepted else "reject" if rejected else "unchanged"
        if decode_failed and (accepted or rejected):
            tally.problem("miscount", path, kind, payload, f"a datagram the serializer rejected changed the "
                          f"receiver: accepted {accepted}, rejected {rejected}")
        # The oracle, from the receiver's state before this payload.
        # Unordered: the Kinova driver's view (every valid command as it comes), and the e-stop's stop
        # (docs/safety.md rule 9: never held, never refused as old).
        ordered = self.receiver.ordered and not (parsed.ok and is_estop_stop(self.channel, parsed.fields))
        stale = ordered and parsed.ok and before.utime is not None and parsed.fields["utime"] <= before.utime
        stream = (_stream_verdict(before, parsed.fields["utime"], t) if ordered and parsed.ok and not violations
                  else None)
        if stream is not None:  # off the stream's clock (docs/lcm_contract.md R6): held, or a new stream confirmed
            stale = stream == "reject"
        if self.decoder:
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
            reason = self.decoder.last_failure() if decode_failed else after.last_rejection
            tally.problem("valid_rejected", path, kind, payload, f"{actual}: {reason}", signature=reason[:80])
        elif actual != expected and not ambiguous:
            tally.note("classification", path, kind, payload, f"{actual}, the oracle expected {expected} "
                       f"({signature})")
        # The reason of a rejection.
        if actual in ("decode_failure", "reject"):
            reason = self.decoder.last_failure() if decode_failed else after.last_rejection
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


def is_estop_stop(channel, fields):
    """Whether ``fields`` are an e-stop's stop (taken whatever its utime)."""
    return channel.name == AGRIQ_ESTOP and fields.get("command") == 1


def _stream_verdict(before, utime, now):
    """docs/lcm_contract.md R6 for a decodable, valid message with ``utime``, from the receiver's
    memory ``before`` at receiver time ``now``: None when it is of the current stream (ordered
    by utime as usual), "reject" when it is off the stream's clock (more than stream_jump_back
    older than the last accepted utime, or further ahead of the stream's clock than the time
    since plus stream_jump_ahead) and held, "accept" when it follows the one held before it and so starts
    a new stream."""
    def off(u, since_utime, since_time, clock=None):
        if (u - since_utime) / 1e6 < -TIMING.stream_jump_back:
            return True
        ahead_utime, ahead_time = clock if clock is not None else (since_utime, since_time)
        return (u - ahead_utime) / 1e6 - (now - ahead_time) > TIMING.stream_jump_ahead

    # Ahead of the stream's clock: the accepted message that put it furthest on (R6).
    if before.utime is None or not off(utime, before.utime, before.accepted_time, before.clock):
        return None
    if before.pending is not None:
        held_utime, held_time = before.pending
        if utime > held_utime and not off(utime, held_utime, held_time):
            return "accept"
    return "reject"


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
