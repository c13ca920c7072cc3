"""An in-process fault injector on the LCM link (docs/safety.md rule 8).

:class:`LcmFaultInjector` relays the contract's channels between two buses — the
controller's (the hardware station) and the robot's (the emulator) — and on the
way loses, delays (with jitter), duplicates and reorders datagrams, as a lossy
network or a busy driver would. It runs inside the Diagram (a periodic event every
``step``, in simulated time), so a faulty link is as reproducible as the rest of
the simulation: same seed, same faults.

The faults, per channel and per datagram, drawn from one seeded generator by
:func:`draw_fate` (which the injector between the controller and a simulated
station, :class:`~agriq_drake.stations.port_fault_injector.PortFaultInjector`,
shares):

- loss: a datagram is dropped with probability ``loss``; with probability
  ``burst`` a burst starts that drops it and the next datagrams of that channel,
  1..``burst_ticks`` (uniform) in all;
- delay: each datagram is released ``delay`` +- ``jitter`` (uniform) after it was
  sent;
- reordering: with probability ``reorder`` a datagram is held one extra
  ``reorder_lag``, so the next one overtakes it;
- duplication: with probability ``duplicate`` a datagram is released twice,
  ``step`` apart;
- outages: every datagram sent within one of the ``outages`` windows (start, end),
  s, is lost: the link is down, beyond any watchdog.
"""

import dataclasses
import heapq
import math
import typing

import numpy as np
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_SETPOINT, AGRIQ_BASE_STATUS, AGRIQ_ESTOP,
                                  AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS)

__all__ = ["ChannelCounts", "DOWN_CHANNELS", "LcmFaultInjector", "LinkFaults", "UP_CHANNELS", "draw_fate"]

# Controller -> robot, and robot (and operator) -> controller.
DOWN_CHANNELS = (KINOVA_JACO_COMMAND, AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST, AGRIQ_BASE_SETPOINT)
UP_CHANNELS = (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS, AGRIQ_TARGET, AGRIQ_ESTOP)


@dataclasses.dataclass(frozen=True)
class LinkFaults:
    """What the link does to each datagram (probabilities in [0, 1], times in s)."""

    loss: float = 0.0
    burst: float = 0.0
    burst_ticks: int = 3
    delay: float = 0.0
    jitter: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_lag: float = 0.01
    outages: tuple = ()
    seed: int = 0

    def __post_init__(self):
        for name in ("loss", "burst", "duplicate", "reorder"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name}: expected a probability in [0, 1], received {value!r}")
        for name in ("delay", "jitter", "reorder_lag"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: expected a finite time >= 0 s, received {value!r}")
        if self.jitter > self.delay:
            raise ValueError(f"jitter: expected at most delay ({self.delay!r} s), received {self.jitter!r}")
        for window in self.outages:
            if not (len(window) == 2 and all(math.isfinite(t) for t in window) and window[0] < window[1]):
                raise ValueError(f"outages: expected (start, end) windows with start < end, received {window!r}")
        if not (isinstance(self.burst_ticks, int) and self.burst_ticks >= 1):
            raise ValueError(f"burst_ticks: expected an integer >= 1, received {self.burst_ticks!r}")


class ChannelCounts(typing.NamedTuple):
    """What the link has done to one channel's messages so far (immutable: each change is a new one)."""

    sent: int = 0
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0
    burst_left: int = 0  # messages the current burst will still drop

    def statistics(self):
        """{"sent", "delivered", "lost", "duplicated", "reordered"}."""
        return {k: v for k, v in self._asdict().items() if k != "burst_left"}

    def delivering(self, count=1):
        """These counts after ``count`` more copies were delivered."""
        return self._replace(delivered=self.delivered + count) if count else self


def draw_fate(faults, rng, now, counts, duplicate_gap):
    """``(counts, releases)``: the faults of one message sent at ``now`` on a channel
    that has ``counts`` so far, drawn from ``rng`` (a numpy Generator) as the module
    docstring says. ``releases`` are the times its copies reach the receiver: empty
    when it is lost, two (``duplicate_gap`` apart) when it is duplicated. The draws
    come in a fixed order (burst, loss, jitter, reorder, duplicate; none in an outage
    or a running burst), so one seed gives one sequence of faults.
    """
    f = faults
    sent, lost = counts.sent + 1, counts.lost + 1
    if any(start <= now < end for start, end in f.outages):
        return counts._replace(sent=sent, lost=lost), ()
    if counts.burst_left > 0:
        return counts._replace(sent=sent, lost=lost, burst_left=counts.burst_left - 1), ()
    if rng.random() < f.burst:
        return counts._replace(sent=sent, lost=lost, burst_left=int(rng.integers(1, f.burst_ticks + 1)) - 1), ()
    if rng.random() < f.loss:
        return counts._replace(sent=sent, lost=lost), ()
    release = now + f.delay + (rng.uniform(-f.jitter, f.jitter) if f.jitter > 0.0 else 0.0)
    reordered = rng.random() < f.reorder
    if reordered:
        release += f.reorder_lag
    duplicated = rng.random() < f.duplicate
    counts = counts._replace(sent=sent, reordered=counts.reordered + reordered,
                             duplicated=counts.duplicated + duplicated)
    return counts, ((release, release + duplicate_gap) if duplicated else (release,))


class LcmFaultInjector(LeafSystem):
    """Relays ``DOWN_CHANNELS`` from ``controller_lcm`` to ``robot_lcm`` and ``UP_CHANNELS``
    back, with the faults of ``faults`` (a :class:`LinkFaults`).

    .. pydrake_system::

        name: LcmFaultInjector

    No ports: it works on the two buses. Every ``step`` s (a periodic publish
    event) it pumps both buses, draws the faults of each newly arrived datagram
    and publishes those whose release time has come. :meth:`statistics` gives the
    counts per channel. The relay's queue lives in the system, not in a Context:
    one injector serves one simulation.
    """

    def __init__(self, controller_lcm, robot_lcm, faults=LinkFaults(), *, step=0.002):
        super().__init__()
        if not isinstance(faults, LinkFaults):
            raise ValueError(f"faults: expected a LinkFaults, received {faults!r}")
        step = check_time("step", step)
        self._faults, self._step = faults, step
        self._rng = np.random.default_rng(faults.seed)
        self._lcms = {"down": (controller_lcm, robot_lcm), "up": (robot_lcm, controller_lcm)}
        self._channels = {}
        self._queue = []  # (release time, order, channel, data, bus)
        self._order = 0
        self._now = 0.0
        for direction, channels in (("down", DOWN_CHANNELS), ("up", UP_CHANNELS)):
            source, target = self._lcms[direction]
            for channel in channels:
                self._channels[channel] = ChannelCounts()
                source.Subscribe(channel, self._receiver(channel, target))
        self.DeclarePeriodicPublishEvent(step, 0.0, self._pump)

    def statistics(self):
        """{channel: {"sent", "delivered", "lost", "duplicated", "reordered"}}."""
        return {name: counts.statistics() for name, counts in self._channels.items()}

    def _receiver(self, channel, target):
        def receive(data):
            self._arrived(channel, bytes(data), target)
        return receive

    def _arrived(self, channel, data, target):
        self._channels[channel], releases = draw_fate(self._faults, self._rng, self._now, self._channels[channel],
                                                      self._step)
        for release in releases:
            self._push(release, channel, data, target)

    def _push(self, release, channel, data, target):
        self._order += 1
        heapq.heappush(self._queue, (release, self._order, channel, data, target))

    def _pump(self, context):
        self._now = context.get_time()
        for source, _ in self._lcms.values():
            source.HandleSubscriptions(0)
        while self._queue and self._queue[0][0] <= self._now + 1e-12:
            _, _, channel, data, target = heapq.heappop(self._queue)
            target.Publish(channel, data)
            self._channels[channel] = self._channels[channel].delivering()
