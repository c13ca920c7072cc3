"""A fault injector between the controller and a simulated station wired directly (docs/safety.md rule 8).

:class:`PortFaultInjector` stands where the link would be when the controller
Diagram is wired to a simulated station's ports (``MakeSimulation(...,
faults=LinkFaults(...))``): the controller's commands (``DRIVES``) go through it
to the station's inputs, the station's measurements (``READS``) through it to
the controller's inputs. It does to them what
:class:`~agriq_drake.testing.lcm_fault_injector.LcmFaultInjector` does to the
datagrams of the LCM link, with the same :class:`LinkFaults` and the same draw
(:func:`~agriq_drake.testing.link_faults.draw_fate`, one seeded generator):

- a **message** is the values of one channel's ports sampled at a control tick
  (every ``period``, offset 0: what a publisher at that tick would send). The
  channels are those of docs/lcm_contract.md that would carry the ports on the
  robot (``CHANNELS``): the Jaco command, the base command, the perception
  request, the base set-point (``base.goal``), the Jaco status, the base status,
  the target, the e-stop;
- each message is lost (at random, in bursts, or in an ``outages`` window),
  or released ``delay`` +- ``jitter`` later, ``reorder_lag`` later still when
  reordered, and twice (one ``period`` apart) when duplicated;
- the receiving side at time t has received every copy released at or before t.
  It behaves as the receivers of the real link do (docs/lcm_contract.md R3, A4,
  B4, R5), not as a wire that holds values forever: it keeps the newest message
  (a copy sent no later than the one it holds, a duplicate or one overtaken, is
  discarded and refreshes nothing) and

  - ``arm.velocity_commanded`` and ``hand.finger_velocity_commanded`` fall to zero
    ``TIMING.arm_command_expiry`` (50 ms) after the last accepted Jaco command (the
    emulator's ``JacoCommandReceiver``); ``arm.position_commanded`` holds;
  - ``base.wheel_velocity_commanded`` and ``base.pitch_rate_commanded`` fall to
    zero ``TIMING.base_command_expiry`` (100 ms) after the last accepted base command
    (the firmware's stop, B4; ``BaseCommandReceiver``);
  - ``arm.status_valid`` and ``base.status_valid`` are the station's own flag
    while the last accepted status is at most ``TIMING.status_timeout`` (50 ms) old, 0
    after (and before the first): the status receivers' ``status_valid`` (``ValidatingReceiver``), R5;
  - every other port holds the last accepted value; before the first message
    each port gives what its receiver gives before one (zeros; no target
    ``NO_TARGET`` and the identity pose; a NaN ``base.goal``, no goal).

  "After" is :func:`agriq_drake.timing.expired`'s rule, to within ``TIME_TOLERANCE``: the
  rule the drivers and the status receivers' ``status_valid`` apply.

Timing. A message sampled at tick t_k and released at r is seen by the systems
that read the injector at the first tick at or after r, and never before t_k+1:
a zero-delay link adds one tick each way, as the LCM link does (a publisher at
t_k, a receiver that answers at t_k+1). With 20 +- 10 ms a message arrives one to
three ticks after it was sent.

Everything (the queue in flight, what each receiver holds, the counts and the
generator's state) is in the Context, as immutable values: one seed, one Context,
one sequence of faults; :meth:`PortFaultInjector.statistics` reads the counts of a
Context.
"""

import collections
import dataclasses
import operator
import typing

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_SETPOINT, AGRIQ_BASE_STATUS, AGRIQ_ESTOP,
                                  AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS)
from agriq_drake.stations.contract import STATION_INPUTS, STATION_OUTPUTS
from agriq_drake.stations.perception import NO_TARGET
from agriq_drake.testing.link_faults import ChannelCounts, LinkFaults, draw_fate
from agriq_drake.timing import TIMING, expired
from agriq_drake.values import FrozenValue

__all__ = ["CHANNELS", "COMMAND_CHANNELS", "EXPIRY", "PortFaultInjector", "STATUS_CHANNELS", "TIME_TOLERANCE"]

# Controller -> station: the channel each command port would travel on, and the ports it carries.
COMMAND_CHANNELS = {
    KINOVA_JACO_COMMAND: ("arm.position_commanded", "arm.velocity_commanded", "hand.finger_velocity_commanded"),
    AGRIQ_BASE_COMMAND: ("base.wheel_velocity_commanded", "base.pitch_rate_commanded"),
    AGRIQ_PERCEPTION_REQUEST: ("perception.request",),
    AGRIQ_BASE_SETPOINT: ("base.goal",),
}
# Station -> controller. A status carries the station's own validity flag.
STATUS_CHANNELS = {
    KINOVA_JACO_STATUS: ("arm.position_measured", "hand.finger_position_measured", "arm.status_valid"),
    AGRIQ_BASE_STATUS: ("base.wheel_velocity_measured", "base.articulation_measured", "base.pitch_measured",
                        "base.status_valid"),
    AGRIQ_TARGET: ("perception.X_RT", "perception.target_id"),
    AGRIQ_ESTOP: ("safety.estop",),
}
CHANNELS = {**COMMAND_CHANNELS, **STATUS_CHANNELS}
# s after the last accepted message past which a port gives its default: the receiving side's
# watchdog of agriq_drake.timing, applied by its rule (agriq_drake.timing.expired).
EXPIRY = {
    "arm.velocity_commanded": TIMING.arm_command_expiry,
    "hand.finger_velocity_commanded": TIMING.arm_command_expiry,
    "base.wheel_velocity_commanded": TIMING.base_command_expiry,
    "base.pitch_rate_commanded": TIMING.base_command_expiry,
    "arm.status_valid": TIMING.status_timeout,
    "base.status_valid": TIMING.status_timeout,
}
# s: release and expiry times are compared to within this (tick times are sums of floats).
TIME_TOLERANCE = 1e-9
# What a port gives before its first message (and, for EXPIRY ports, once it expired): zeros unless named.
_DEFAULTS = {"perception.target_id": np.array([float(NO_TARGET)]), "base.goal": np.full(3, np.nan)}

# One copy of a message in flight: sent (the tick it was sampled), released (when it reaches the
# receiver), order (ties on released: first pushed, first released) and values (one per port).
_Message = collections.namedtuple("_Message", "sent released order values")
_RELEASE_ORDER = operator.attrgetter("released", "order")


class _Channel(typing.NamedTuple):
    counts: ChannelCounts = ChannelCounts()
    in_flight: tuple = ()  # _Message, by (released, order)
    held: _Message = None  # the newest message the receiver has accepted; None before one


@dataclasses.dataclass(frozen=True)
class _Link(FrozenValue):
    channels: tuple  # _Channel, in CHANNELS order
    rng_state: typing.Mapping  # the generator's bit_generator.state, read-only (rng_state_dict gives it back)
    pushed: int = 0  # copies pushed so far (the next _Message.order)

    def rng_state_dict(self):
        """The generator's state as the dict ``bit_generator.state`` takes."""
        return {key: dict(value) if isinstance(value, typing.Mapping) else value
                for key, value in self.rng_state.items()}


def _receive(held, in_flight, now):
    """What the receiver holds at ``now``: of ``held`` and the copies of ``in_flight``
    released by then, in release order, each accepted only if sent after the one held."""
    for message in in_flight:
        if message.released > now + TIME_TOLERANCE:
            break
        if held is None or message.sent > held.sent:
            held = message
    return held


class PortFaultInjector(LeafSystem):
    """Link faults between the controller's ports and a simulated station's (module docstring).

    .. pydrake_system::

        name: PortFaultInjector
        input_ports:
        - arm.position_commanded
        - arm.velocity_commanded
        - hand.finger_velocity_commanded
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        - perception.request
        - base.goal
        - arm.position_measured
        - hand.finger_position_measured
        - arm.status_valid
        - base.wheel_velocity_measured
        - base.articulation_measured
        - base.pitch_measured
        - base.status_valid
        - perception.X_RT
        - perception.target_id
        - safety.estop
        output_ports:
        - arm.position_commanded
        - arm.velocity_commanded
        - hand.finger_velocity_commanded
        - base.wheel_velocity_commanded
        - base.pitch_rate_commanded
        - perception.request
        - base.goal
        - arm.position_measured
        - hand.finger_position_measured
        - arm.status_valid
        - base.wheel_velocity_measured
        - base.articulation_measured
        - base.pitch_measured
        - base.status_valid
        - perception.X_RT
        - perception.target_id
        - safety.estop

    Each output is what the receiving side holds of the input of the same name
    (sizes of the station contract; ``perception.X_RT`` a RigidTransform). Every
    ``period`` (a periodic unrestricted update) it delivers the copies released
    by then, samples each channel's inputs as one message and draws its faults.
    Outputs depend on the state and the time only (no direct feedthrough), so the
    injector closes no algebraic loop, whichever side has feedthrough.

    Parameters
    ----------
    faults : LinkFaults
        What the link does to each message; ``faults.seed`` seeds the draws.
    period : float
        s between two ticks: the controller's control period (10 ms).
    """

    def __init__(self, faults=LinkFaults(), *, period=TIMING.control_period):
        super().__init__()
        if not isinstance(faults, LinkFaults):
            raise ValueError(f"faults: expected a LinkFaults, received {faults!r}")
        period = check_time("period", period)
        self._faults, self._period = faults, float(period)
        self._rng = np.random.default_rng(faults.seed)  # scratch: its state lives in the Context
        self._inputs = []  # per channel: its input ports
        initial = _Link(channels=tuple(_Channel() for _ in CHANNELS), rng_state=self._rng.bit_generator.state)
        self._link = self.DeclareAbstractState(AbstractValue.Make(initial))
        prerequisites = {self.abstract_state_ticket(self._link), self.time_ticket()}
        for index, ports in enumerate(CHANNELS.values()):
            self._inputs.append([self._declare_port(name, index, slot, prerequisites)
                                 for slot, name in enumerate(ports)])
        self.DeclarePeriodicUnrestrictedUpdateEvent(self._period, 0.0, self._tick)

    def statistics(self, context):
        """{channel: {"sent", "delivered", "lost", "duplicated", "reordered"}} (as
        LcmFaultInjector's) of ``context``: the root Context of the Diagram holding
        the injector, or the injector's own when it is the root. Counted at the
        ticks: a copy is delivered at the first tick at or after its release."""
        link = self.GetMyContextFromRoot(context).get_abstract_state(self._link).get_value()
        return {name: channel.counts.statistics() for name, channel in zip(CHANNELS, link.channels)}

    def _declare_port(self, name, index, slot, prerequisites):
        size = STATION_INPUTS.get(name, STATION_OUTPUTS.get(name))
        expiry = EXPIRY.get(name)
        if size == 0:  # perception.X_RT
            model = AbstractValue.Make(RigidTransform())
            port = self.DeclareAbstractInputPort(name, model)
            default = RigidTransform()
            self.DeclareAbstractOutputPort(name, model.Clone, self._output(index, slot, default, expiry, abstract=True),
                                           prerequisites_of_calc=prerequisites)
            return port
        port = self.DeclareVectorInputPort(name, size)
        default = _DEFAULTS.get(name, np.zeros(size))
        self.DeclareVectorOutputPort(name, size, self._output(index, slot, default, expiry, abstract=False),
                                     prerequisites_of_calc=prerequisites)
        return port

    def _output(self, index, slot, default, expiry, *, abstract):
        def calc(context, output):
            now = context.get_time()
            channel = context.get_abstract_state(self._link).get_value().channels[index]
            held = _receive(channel.held, channel.in_flight, now)
            live = held is not None and (expiry is None or not expired(now - held.released, expiry, tolerance=TIME_TOLERANCE))
            value = held.values[slot] if live else default
            if abstract:
                output.set_value(value)
            else:
                output.SetFromVector(value)
        return calc

    def _sample(self, context, port):
        value = port.Eval(context)
        if isinstance(value, RigidTransform):
            return RigidTransform(value)
        value = np.array(value, dtype=float)
        value.setflags(write=False)
        return value

    def _tick(self, context, state):
        link = context.get_abstract_state(self._link).get_value()
        now = context.get_time()
        self._rng.bit_generator.state = link.rng_state_dict()
        pushed = link.pushed
        channels = []
        for channel, ports in zip(link.channels, self._inputs):
            arrived = 0
            while arrived < len(channel.in_flight) and channel.in_flight[arrived].released <= now + TIME_TOLERANCE:
                arrived += 1
            held = _receive(channel.held, channel.in_flight[:arrived], now)
            values = tuple(self._sample(context, port) for port in ports)
            counts, releases = draw_fate(self._faults, self._rng, now, channel.counts.delivering(arrived),
                                         self._period)
            sent = []
            for released in releases:
                sent.append(_Message(now, released, pushed, values))
                pushed += 1
            in_flight = channel.in_flight[arrived:]
            if sent:
                in_flight = tuple(sorted(in_flight + tuple(sent), key=_RELEASE_ORDER))
            channels.append(_Channel(counts, in_flight, held))
        state.get_mutable_abstract_state(self._link).set_value(
            _Link(tuple(channels), self._rng.bit_generator.state, pushed))
