"""An in-process fault injector on the LCM link (docs/safety.md rule 8).

:class:`LcmFaultInjector` relays the contract's channels between two buses — the
controller's (the hardware station) and the robot's (the emulator) — and on the
way loses, delays (with jitter), duplicates and reorders datagrams, as a lossy
network or a busy driver would. It runs inside the Diagram (a periodic event every
``step``, in simulated time), so a faulty link is as reproducible as the rest of
the simulation: same seed, same faults.

The faults are :mod:`agriq_drake.testing.link_faults`' (:class:`LinkFaults`, drawn per
datagram by :func:`draw_fate`).
"""

import heapq

import numpy as np
from pydrake.systems.framework import LeafSystem

from agriq_drake.checks import check_time
from agriq_drake.lcmtypes import (AGRIQ_BASE_COMMAND, AGRIQ_BASE_SETPOINT, AGRIQ_BASE_STATUS, AGRIQ_ESTOP,
                                  AGRIQ_PERCEPTION_REQUEST, AGRIQ_TARGET, KINOVA_JACO_COMMAND, KINOVA_JACO_STATUS)
from agriq_drake.testing.link_faults import ChannelCounts, LinkFaults, draw_fate

__all__ = ["DOWN_CHANNELS", "LcmFaultInjector", "UP_CHANNELS"]

# Controller -> robot, and robot (and operator) -> controller.
DOWN_CHANNELS = (KINOVA_JACO_COMMAND, AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST, AGRIQ_BASE_SETPOINT)
UP_CHANNELS = (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS, AGRIQ_TARGET, AGRIQ_ESTOP)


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
