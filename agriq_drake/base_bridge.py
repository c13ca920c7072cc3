"""The base bridge of the set-point interface: ``AGRIQ_BASE_SETPOINT`` on LCM to the
Agri.Q firmware's serial set-point line (docs/lcm_contract.md, rules S1-S5).

The robot's public low-level firmware (repository Seromedises/Agri.Q, folder
LowLevelSW) reads, in its AUTO mode, one set-point ``<pitch_ref,roll_ref,advance_ref>``
(rad, rad, m) from its serial port and closes the panel and advance loops itself. It
sends nothing back. This module turns each valid ``lcmt_agriq_base_setpoint`` into
that line and writes it to a serial port. It refuses any set-point it cannot vouch
for: an undecodable datagram, a non-finite field, a pitch outside the parameter
file's range, a roll or advance outside the bridge's limits, a ``utime`` that is not
newer than the last forwarded one.

:func:`format_setpoint` is the pure part (validation and the bytes of the line);
:class:`BaseBridge` adds LCM, the serial port, ordering and statistics. The command is
``agriq base-bridge`` (agriq_drake/base_bridge_command.py).

Where the line format comes from (firmware v1.1_CL, "Receive Pitch, roll and advance
references by serial communication", folder LowLevelSW/Archive/EXPERIMENTAL_BRANCH/
MainAgriQ at commit 1f5dcc7ef7c88fbde33fa1a717dfc86e56c45e86; the same functions are
in LowLevelSW/MainAgriQ/00_AuxFunctions.ino at 38cf082b9cd92eb6ac0f9ef46e55732314513a29):

- ``00_AuxFunctions.ino``, ``recvWithStartEndMarkers()``: the bytes between a start
  marker ``'<'`` and an end marker ``'>'`` are one set-point; bytes outside the markers
  are discarded (so the ``'\\n'`` this bridge adds is harmless and keeps the stream
  readable). The buffer is ``numChars = 32`` (``MainAgriQ.ino``), terminator included:
  at most 31 characters fit between the markers, and a longer set-point is silently
  overwritten at its end, so the bridge refuses to build one.
- ``parseData()``: ``strtok(..., ",")`` then ``atof`` on each part, in the order pitch,
  roll, advance; and ``Advance_reference = atof(...) + 0.5*(MFL.odometry +
  MFR.odometry)``: the advance is added to the odometry *at the moment the line is
  parsed*, an increment from where the base is then. It is only stored when
  ``StateAuto`` is set (switch SW1 in AUTO); otherwise the line is read and dropped.
- ``MainAgriQ.ino``: ``#define DEBUGBAUD 115200`` and ``Serial.begin(DEBUGBAUD)``; one
  set-point is taken per 10 ms loop.
- ``A30_TractionMotorsFunctions.ino``, ``AgriQAutoAdvanceFwd()``: the advance loop only
  drives forward, while ``Advance_reference - odometry >= 0.01`` m; a smaller or
  negative advance stops the advance loop at once instead of reversing.
- ``A20_RollFunctions.ino``: the roll potentiometer is mapped to +-20 deg;
  ``A21_PitchFunctions.ino``: the pitch one to [-5.44, 33.0] deg. Neither closed loop
  checks its reference against a limit: the bridge is the only check.

Caveat: in the newest LowLevelSW/MainAgriQ (v1.2_CL) the loop no longer calls
``recvWithStartEndMarkers()`` ("ADAPT THIS SECTION TO ROS MSGs") and rosserial uses the
same port, so the bridge speaks to v1.1_CL (or a v1.2 with that call restored).

>>> limits = SetpointLimits.from_parameters()
>>> format_setpoint(0.1234, 0.0, 1.5, limits=limits)
b'<0.1234,0.0000,1.5000>\\n'
>>> try:
...     format_setpoint(0.7, 0.0, 1.5, limits=limits)
... except ValueError as error:
...     print(error.field, "|", error.expected, "|", error.received)
pitch_ref | a finite angle within [-0.0949, 0.5760] rad ([-5.44, 33.00] deg, models/agriq_parameters.yaml pitch) | 0.7
"""

import dataclasses
import math
import time
import typing

import numpy as np

from agriq_drake.lcmtypes import AGRIQ_BASE_SETPOINT, lcmt_agriq_base_setpoint
from agriq_drake.stations.lcm.messages import MessageRejected, decode_message, reject

__all__ = ["ADVANCE_MAX", "ADVANCE_MAX_FIRMWARE", "BaseBridge", "BridgeStatistics", "DECIMALS", "DEFAULT_BAUD",
           "END_MARKER", "FIRMWARE_FIELD_CHARS", "LINE_ENDING", "ROLL_LIMIT_DEG", "ROLL_SENSOR_RANGE_DEG",
           "REFUSAL_LOG_INTERVAL", "SEPARATOR", "START_MARKER", "SetpointLimits", "format_setpoint", "open_serial"]

# The serial line (sources in the module docstring). Configurable here, not on the
# command line: they are the firmware's, not the user's.
START_MARKER = b"<"            # recvWithStartEndMarkers(): startMarker
END_MARKER = b">"              # recvWithStartEndMarkers(): endMarker
SEPARATOR = b","               # parseData(): strtok(..., ",")
LINE_ENDING = b"\n"            # not needed by the firmware (bytes outside the markers are dropped)
DECIMALS = 4                   # 0.1 mrad and 0.1 mm: finer than the firmware's pitch band (0.0005 rad)
DEFAULT_BAUD = 115200          # MainAgriQ.ino: DEBUGBAUD (a Teensy's USB serial ignores it)
FIRMWARE_FIELD_CHARS = 31      # MainAgriQ.ino: numChars = 32, with the terminator

# The bridge's own limits (docs/lcm_contract.md, S2).
ROLL_LIMIT_DEG = 1.0           # deg, default |roll_ref|: agriq_drake models no roll and sends 0
ROLL_SENSOR_RANGE_DEG = 20.0   # deg, A20_RollFunctions.ino: the roll potentiometer's +-20 deg
ADVANCE_MAX = 5.0              # m, default |advance_ref| per set-point
ADVANCE_MAX_FIRMWARE = 99.99   # m, MainAgriQ.ino: the buffer is sized for "between +-99.99" m

REFUSAL_LOG_INTERVAL = 1.0     # s, at most one refusal line per interval (the others are counted)


@dataclasses.dataclass(frozen=True)
class SetpointLimits:
    """What :func:`format_setpoint` accepts; angles in rad, advance in m.

    ``pitch_ref`` in [pitch_lower, pitch_upper]; ``|roll_ref| <= roll_limit``;
    ``advance_ref`` in [0, advance_max], or [-advance_max, advance_max] with
    ``allow_negative_advance`` (the firmware does not reverse: a negative advance
    stops its advance loop, see the module docstring).
    """

    pitch_lower: float
    pitch_upper: float
    roll_limit: float = math.radians(ROLL_LIMIT_DEG)
    advance_max: float = ADVANCE_MAX
    allow_negative_advance: bool = False
    pitch_source: str = "models/agriq_parameters.yaml pitch"

    def __post_init__(self):
        lo, hi = self.pitch_lower, self.pitch_upper
        if not (math.isfinite(lo) and math.isfinite(hi) and -math.pi / 2 < lo < hi < math.pi / 2):
            raise ValueError(f"pitch: expected -pi/2 < pitch_lower < pitch_upper < pi/2 rad, received [{lo}, {hi}]")
        sensor = math.radians(ROLL_SENSOR_RANGE_DEG)
        if not (math.isfinite(self.roll_limit) and 0.0 <= self.roll_limit <= sensor):
            raise ValueError(f"roll_limit: expected within [0, {sensor:.4f}] rad ([0, {ROLL_SENSOR_RANGE_DEG:g}] "
                             f"deg, the firmware's roll sensor range), received {self.roll_limit!r}")
        if not (math.isfinite(self.advance_max) and 0.0 < self.advance_max <= ADVANCE_MAX_FIRMWARE):
            raise ValueError(f"advance_max: expected within (0, {ADVANCE_MAX_FIRMWARE:g}] m (the firmware's "
                             f"buffer), received {self.advance_max!r}")

    @classmethod
    def from_parameters(cls, params=None, **overrides):
        """Limits with the pitch range of the parameter file (``params``, a
        RobotParameters; the shipped file by default) and the given other fields."""
        from agriq_drake.params import load_robot_parameters

        if params is None:
            params = load_robot_parameters()
        else:
            overrides.setdefault("pitch_source", "the given parameters' pitch")
        lower, upper = params.pitch.limits
        return cls(pitch_lower=lower, pitch_upper=upper, **overrides)

    @property
    def advance_min(self):
        return -self.advance_max if self.allow_negative_advance else 0.0

    def describe(self):
        """One line for the command's banner."""
        return (f"pitch [{math.degrees(self.pitch_lower):.2f}, {math.degrees(self.pitch_upper):.2f}] deg, roll "
                f"+-{math.degrees(self.roll_limit):g} deg, advance [{self.advance_min:g}, {self.advance_max:g}] m")


def _number(field, value, expected):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        reject(field, expected, repr(value))
    value = float(value)
    if not math.isfinite(value):
        reject(field, expected, repr(value))
    return value


def _text_within(value, lower, upper):
    """``value`` with DECIMALS decimals, rounded but never past [lower, upper]
    (a limit itself may not be a multiple of the last decimal), and no "-0.0000"."""
    scale = 10**DECIMALS
    units = round(value * scale)
    if units / scale > upper:
        units = math.floor(upper * scale)
    if units / scale < lower:
        units = math.ceil(lower * scale)
    units = int(units) or 0
    sign = "-" if units < 0 else ""
    whole, fraction = divmod(abs(units), scale)
    return f"{sign}{whole}.{fraction:0{DECIMALS}d}"


def format_setpoint(pitch_ref, roll_ref, advance_ref, *, limits):
    """The firmware's set-point line for one set-point, as bytes, or a ValueError.

    Parameters
    ----------
    pitch_ref : float
        Panel pitch gamma to reach, rad, within the parameter file's pitch range.
    roll_ref : float
        Panel roll, rad, ``|roll_ref| <= limits.roll_limit``.
    advance_ref : float
        Advance, m, from where the base is when the firmware parses the line; in
        ``[limits.advance_min, limits.advance_max]``.
    limits : SetpointLimits

    Returns
    -------
    bytes
        ``b"<pitch,roll,advance>\\n"``, each number with DECIMALS decimals, rounded
        inside the limits.

    Raises
    ------
    MessageRejected
        A ValueError whose text is ``"<field>: expected <range>, received <value>"``,
        for the first field that is not a finite number within its range.

    >>> format_setpoint(-0.05, 0.0, 0.0, limits=SetpointLimits.from_parameters())
    b'<-0.0500,0.0000,0.0000>\\n'
    """
    pitch_expected = (f"a finite angle within [{limits.pitch_lower:.4f}, {limits.pitch_upper:.4f}] rad "
                      f"([{math.degrees(limits.pitch_lower):.2f}, {math.degrees(limits.pitch_upper):.2f}] deg, "
                      f"{limits.pitch_source})")
    roll_expected = (f"a finite angle within +-{limits.roll_limit:.4f} rad (+-{math.degrees(limits.roll_limit):g} "
                     "deg, the bridge's roll limit)")
    advance_expected = f"a finite advance within [{limits.advance_min:g}, {limits.advance_max:g}] m"
    if not limits.allow_negative_advance:
        advance_expected += " (the firmware drives forward only)"
    checked = []
    for field, value, lower, upper, expected in (
            ("pitch_ref", pitch_ref, limits.pitch_lower, limits.pitch_upper, pitch_expected),
            ("roll_ref", roll_ref, -limits.roll_limit, limits.roll_limit, roll_expected),
            ("advance_ref", advance_ref, limits.advance_min, limits.advance_max, advance_expected)):
        number = _number(field, value, expected)
        if not lower <= number <= upper:
            reject(field, expected, repr(number))
        checked.append(_text_within(number, lower, upper).encode("ascii"))
    body = SEPARATOR.join(checked)
    if len(body) > FIRMWARE_FIELD_CHARS:  # cannot happen within SetpointLimits' ranges; the firmware would corrupt it
        reject("line", f"at most {FIRMWARE_FIELD_CHARS} characters between the markers (the firmware's buffer)",
               f"{len(body)}: {body!r}")
    return START_MARKER + body + END_MARKER + LINE_ENDING


def open_serial(device, baud=DEFAULT_BAUD, *, write_timeout=1.0):
    """Open ``device`` (a path such as /dev/ttyACM0, or a pyserial URL such as
    ``loop://``) at ``baud``, 8N1, no flow control, exclusive where the OS allows it.

    Raises ``serial.SerialException`` (an OSError) if it cannot be opened, ValueError on
    a bad baud rate.
    """
    import serial

    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise ValueError(f"baud: expected a whole number > 0, received {baud!r}")
    return serial.serial_for_url(device, baudrate=baud, timeout=0, write_timeout=write_timeout, exclusive=True)


@dataclasses.dataclass(frozen=True)
class BridgeStatistics:
    """A snapshot of what the bridge did since it started."""

    received: int = 0            # datagrams on the channel
    forwarded: int = 0           # lines written
    duplicates: int = 0          # datagrams byte-identical to the last forwarded one, ignored
    refused: int = 0             # datagrams refused (nothing written)
    refused_by_field: typing.Mapping[str, int] = dataclasses.field(default_factory=dict)
    last_refusal: str = ""       # the reason of the last refusal
    last_line: bytes = b""       # the last line written
    last_utime: typing.Optional[int] = None  # utime of the last forwarded set-point
    write_failures: int = 0
    last_write_error: str = ""

    def summary(self):
        by_field = ", ".join(f"{field} {count}" for field, count in sorted(self.refused_by_field.items()))
        text = (f"{self.received} received, {self.forwarded} forwarded, {self.refused} refused"
                f"{f' ({by_field})' if by_field else ''}, {self.duplicates} duplicates ignored")
        if self.write_failures:
            text += f", {self.write_failures} serial write failures (last: {self.last_write_error})"
        return text


@dataclasses.dataclass
class Outcome:
    """What :meth:`BaseBridge.handle_datagram` did with one datagram."""

    action: str                  # "forwarded", "refused", "duplicate" or "write_failed"
    line: bytes = b""            # the line written (forwarded) or that could not be written
    reason: str = ""             # why it was refused or could not be written
    field: str = ""              # the refused field


class _RateLimitedLog:
    """At most one line per ``interval`` seconds; the lines in between are counted
    and the count is told with the next line that goes out."""

    def __init__(self, log, interval, clock):
        self._log, self._interval, self._clock = log, float(interval), clock
        self._last = -math.inf
        self.suppressed = 0

    def __call__(self, text):
        now = self._clock()
        if now - self._last < self._interval:
            self.suppressed += 1
            return
        if self.suppressed:
            text += f" (and {self.suppressed} more refused since the last report)"
            self.suppressed = 0
        self._last = now
        self._log(text)


def _print_line(text):
    print(text, flush=True)


class BaseBridge:
    """Forwards ``AGRIQ_BASE_SETPOINT`` set-points from LCM to the firmware's serial line.

    Parameters
    ----------
    port
        An open pyserial port (see :func:`open_serial`) or any object with
        ``write(bytes)`` and ``flush()``. The bridge writes to it and never closes it.
    limits : SetpointLimits
    lcm_url : str, optional
        LCM URL to subscribe on, for ``lcm.LCM(lcm_url)``; ignored if ``lcm`` is given.
        None: LCM's default (``$LCM_DEFAULT_URL`` or ``udpm://239.255.76.67:7667?ttl=0``).
    lcm : lcm.LCM, optional
        An LCM instance to use instead (a ``memq://`` one in tests: publish on it).
    channel : str
    log : callable
        Called with one line of text per forwarded set-point and per reported refusal;
        prints to stdout by default.
    refusal_log_interval : float
        s; refusals are reported at most once per interval (all are counted).
    clock : callable
        Seconds, monotonic; for the refusal rate.

    Each datagram is decoded with :func:`decode_message` (a malformed one is refused,
    never raised), checked by :func:`format_setpoint`, and ordered by ``utime``: a
    set-point is forwarded only if its ``utime`` is greater than the last forwarded
    one (docs/lcm_contract.md R3, S3). A datagram byte-identical to the last forwarded
    one is a duplicate: ignored and counted, not refused. Refused set-points change
    nothing. Nothing on this path raises, except ``KeyboardInterrupt``.
    """

    def __init__(self, port, *, limits, lcm_url=None, lcm=None, channel=AGRIQ_BASE_SETPOINT, log=_print_line,
                 refusal_log_interval=REFUSAL_LOG_INTERVAL, clock=time.monotonic):
        if lcm is None:
            import lcm as lcm_module

            lcm = lcm_module.LCM(lcm_url) if lcm_url is not None else lcm_module.LCM()
        self.port = port
        self.limits = limits
        self.lcm = lcm
        self.channel = channel
        self._log = log
        self._refusal_log = _RateLimitedLog(log, refusal_log_interval, clock)
        self._received = self._forwarded = self._duplicates = self._refused = self._write_failures = 0
        self._refused_by_field = {}
        self._last_refusal = ""
        self._last_line = b""
        self._last_datagram = None
        self._last_utime = None
        self._last_write_error = ""
        self._subscription = self.lcm.subscribe(channel, self._on_datagram)

    # --- LCM ------------------------------------------------------------------------
    def _on_datagram(self, channel, data):
        try:
            self.handle_datagram(data)
        except Exception as error:  # noqa: BLE001 - an LCM handler must not raise out of handle()
            self._count_refusal("datagram", f"datagram: expected one the bridge can handle, received one that "
                                            f"raised {type(error).__name__}: {error}")

    def spin_once(self, timeout=0.1):
        """Handle the datagrams that arrive within ``timeout`` s (at least the first
        one). Returns True if one was handled."""
        return self.lcm.handle_timeout(max(0, int(round(timeout * 1000)))) > 0

    def close(self):
        """Unsubscribe (the port stays open: it belongs to the caller)."""
        if self._subscription is not None:
            self.lcm.unsubscribe(self._subscription)
            self._subscription = None

    # --- one datagram -------------------------------------------------------------------
    def handle_datagram(self, data):
        """Decode, check and forward one datagram of the channel; returns an :class:`Outcome`."""
        self._received += 1
        if isinstance(data, (bytes, bytearray, memoryview)) and bytes(data) == self._last_datagram:
            self._duplicates += 1
            return Outcome("duplicate", line=self._last_line)
        try:
            message = decode_message(lcmt_agriq_base_setpoint, data)
            utime = int(message.utime)
            if self._last_utime is not None and utime <= self._last_utime:
                reject("utime", f"> {self._last_utime}, the last forwarded set-point's (a controller that "
                                "restarted needs the bridge restarted too)", utime)
            line = format_setpoint(message.pitch_ref, message.roll_ref, message.advance_ref, limits=self.limits)
        except MessageRejected as error:
            return self._count_refusal(error.field, str(error))
        try:
            self.port.write(line)
            self.port.flush()
        except Exception as error:  # noqa: BLE001 - serial.SerialException, OSError, a timeout...
            self._write_failures += 1
            self._last_write_error = f"{type(error).__name__}: {error}"
            self._log(f"serial write failed for {line!r}: {self._last_write_error}")
            return Outcome("write_failed", line=line, reason=self._last_write_error)
        self._forwarded += 1
        self._last_line = line
        self._last_utime = utime
        self._last_datagram = bytes(data)
        self._log(f"forwarded utime {utime}: {line.decode('ascii').rstrip()}  (pitch "
                  f"{math.degrees(message.pitch_ref):.2f} deg, advance {message.advance_ref:+.4f} m)")
        return Outcome("forwarded", line=line)

    def _count_refusal(self, field, reason):
        self._refused += 1
        self._refused_by_field[field] = self._refused_by_field.get(field, 0) + 1
        self._last_refusal = reason
        self._refusal_log(f"refused: {reason}")
        return Outcome("refused", reason=reason, field=field)

    # --- state --------------------------------------------------------------------------
    @property
    def statistics(self):
        return BridgeStatistics(
            received=self._received, forwarded=self._forwarded, duplicates=self._duplicates, refused=self._refused,
            refused_by_field=dict(self._refused_by_field), last_refusal=self._last_refusal,
            last_line=self._last_line, last_utime=self._last_utime, write_failures=self._write_failures,
            last_write_error=self._last_write_error)

    @property
    def failed(self):
        """True once a write to the serial port has failed."""
        return self._write_failures > 0
