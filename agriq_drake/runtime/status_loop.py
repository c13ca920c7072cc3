"""The status-driven real-time loop: the robot's statuses set the controller's pace.

When a status arrives the bus is drained, the statuses are taken into the station's
receivers, and the arm's and the base's commands of the current tick are published at
once, computed from them; only then do the tick's updates run (planners, supervisor,
moves, odometry), while the next status is on its way. So the time from a status in to
the command computed from it is the receivers', the SafetyLimiter's and the senders'
work, not the whole tick's. The controller's clock advances one tick per status burst,
never more than ``LEAD_LIMIT`` ticks ahead of the wall clock (:func:`next_tick`), and
catches up with it after a stall; with no status it ticks on the wall clock, at the next
tick's instant plus ``TICK_GRACE`` (:func:`tick_deadline`), so the watchdogs still run at
the controller's rate. A wait whose deadline has passed still takes in what is on the bus. The timing values are :data:`agriq_drake.timing.TIMING`'s.
"""

import math
import time

from agriq_drake.timing import TIMING

__all__ = ["StatusDrivenLoop", "LoopObserver", "next_tick", "on_grid", "tick_deadline", "LEAD_LIMIT", "PAIR_WAIT",
           "DRAIN_LIMIT", "TICK_GRACE"]

LEAD_LIMIT = TIMING.lead_limit
PAIR_WAIT = TIMING.pair_wait
DRAIN_LIMIT = TIMING.drain_limit
TICK_GRACE = TIMING.tick_grace


class LoopObserver:
    """What a :class:`StatusDrivenLoop` tells an ``observer`` (e.g. a benchmark's clock readings):
    each method is called at one point of a tick, in the loop's thread; these do nothing."""

    def woke(self, arrived):
        """:meth:`StatusDrivenLoop.wait` is returning ``arrived`` (True: a status came; False: the deadline)."""

    def published(self, time):
        """:meth:`StatusDrivenLoop.publish` has just published the commands of the context's ``time`` (s)."""


class StatusDrivenLoop:
    """Answers the robot's statuses as soon as they arrive: take them in, publish, then update.

    ``simulator``'s Diagram holds the hardware ``station``, built with
    ``publish_commands="forced"``, and the controller wired to it; the station's LCM
    systems are on ``lcm``, which this loop pumps itself. :meth:`wait` blocks
    until the next status (at most until its deadline, deploy's :func:`tick_deadline`;
    other datagrams do not end the wait), then takes the rest of the bus's queue without waiting, and waits
    (up to ``PAIR_WAIT`` s) only for the other status of the same period (of
    those the station subscribes to) if it has not come yet. :meth:`tick` then, at the context's current instant t (a
    control tick whose updates have not run yet):

    1. takes the new statuses and e-stop messages into the station's receivers
       (their ``take_in``), so that everything evaluated at t reads them;
    2. publishes the arm's and the base's commands of t (:meth:`publish`): the
       controller's outputs at t, computed from its state and the statuses just
       taken in. The arm's velocity command closes on the measured position
       (ArmTrajectory's position gain) and the base's law reads the measured
       pitch and articulation through the odometry, both by direct feedthrough,
       so the status is in the command that leaves right after it (pipeline
       depth 0, benchmarks/lcm.py (1b));
    3. takes the other messages in (the perception's target, which no command of t
       reads: the planners do, in the updates), and advances the Diagram to
       ``until``: the updates at t (the SafetyLimiter
       commits the very decision that was published, since no input changed
       in between; the planners, the supervisor, the moves and the odometry
       step), which prepare the state of the next tick while the robot's next
       status is on its way.

    The status-to-command path is thus steps 1 and 2 only: the receivers, the
    limiter's decision, the two senders and their encoding, not the whole tick.

    ``observer`` (a :class:`LoopObserver`, optional) is told when each wait ends and
    each publish is done; without one the loop calls nothing more.
    """

    def __init__(self, simulator, lcm, station, period, *, observer=None):
        from agriq_drake.lcmtypes import AGRIQ_BASE_STATUS, AGRIQ_ESTOP, KINOVA_JACO_STATUS

        if getattr(station, "publish_commands", None) != "forced":
            raise ValueError("station: expected a HardwareStation built with publish_commands='forced' (this "
                             f"loop publishes the commands itself), received publish_commands="
                             f"{getattr(station, 'publish_commands', None)!r}")
        self._simulator, self._lcm, self._period = simulator, lcm, float(period)
        self._observer = observer
        context = simulator.get_mutable_context()
        # The messages a command of this tick answers (the statuses, the e-stop) are taken in before
        # the publish; the others (the target) after it.
        answered = {KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS, AGRIQ_ESTOP}
        self._receivers = [(system, system.GetMyContextFromRoot(context))
                           for channel, system in station.receivers.items() if channel in answered]
        self._later = [(system, system.GetMyContextFromRoot(context))
                       for channel, system in station.receivers.items() if channel not in answered]
        self._publishers = [(system, system.GetMyContextFromRoot(context)) for system in station.command_publishers]
        # Which statuses came in since the last wait (our own handlers, on the same bus).
        self._arrived = set()
        channels = set(station.receivers)
        self._statuses = tuple(channel for channel in (KINOVA_JACO_STATUS, AGRIQ_BASE_STATUS) if channel in channels)
        self._subscriptions = [lcm.Subscribe(channel, lambda _data, channel=channel: self._arrived.add(channel))
                               for channel in self._statuses]

    def wait(self, deadline=None):
        """Block until a status arrives (at most until ``deadline``, a ``time.monotonic()``
        instant; without one, ``2 * period`` s) and drain the bus. True if one did.

        Other datagrams on the bus (targets, the e-stop, and on a multicast bus every
        message of every process, this loop's own commands included) are taken by
        their receivers' queues but do not end the wait: only a status or the
        deadline starts a tick."""
        arrived = self._wait(time.monotonic() + 2.0 * self._period if deadline is None else deadline)
        if self._observer is not None:
            self._observer.woke(arrived)
        return arrived

    def _wait(self, deadline):
        self._arrived.clear()
        polls = 0
        while not self._arrived:
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                # Past the deadline (a late tick): still take what is on the bus, without waiting,
                # so a loop that runs behind never stops taking its statuses in.
                polls += 1
                if polls > DRAIN_LIMIT or self._lcm.HandleSubscriptions(0) == 0:
                    return bool(self._arrived)
                continue
            self._lcm.HandleSubscriptions(max(1, math.ceil(1000.0 * remaining)))
        polls = 0
        deadline = time.monotonic() + PAIR_WAIT
        while polls < DRAIN_LIMIT:  # a flood must not stall the tick
            polls += 1
            if self._lcm.HandleSubscriptions(0) > 0:
                continue
            if not self._arrived or self._arrived.issuperset(self._statuses) or time.monotonic() >= deadline:
                break
            # One status of the period is here and the other is not yet: wait a little for it.
            if self._lcm.HandleSubscriptions(max(1, int(1000 * PAIR_WAIT))) == 0:
                break
        return True

    def publish(self):
        """Publish the commands of the context's instant (step 2)."""
        for publisher, context in self._publishers:
            publisher.ForcedPublish(context)
        if self._observer is not None:
            self._observer.published(self._simulator.get_context().get_time())

    def tick(self, until):
        """Steps 1-3 above: take the messages in, publish the commands of now, advance to ``until``.

        A loop that fell behind (``until`` more than a period ahead: a stall) first runs the
        ticks in between, unpublished, with what it had; the messages are then taken in at
        the last of them, one period before ``until``, so a receiver sees the sender's clock
        and its own advance alike across the stall (not a jump of the stream)."""
        late = on_grid(until - self._period, self._period)
        if late > self._simulator.get_context().get_time() + 1e-9:
            self._simulator.AdvanceTo(late)
        for receiver, context in self._receivers:
            receiver.take_in(context)
        self.publish()
        for receiver, context in self._later:
            receiver.take_in(context)
        self._simulator.AdvanceTo(until)


def tick_deadline(started, time_, period, realtime_rate=1.0, grace=TICK_GRACE):
    """The ``time.monotonic()`` instant until which the loop waits for a status before it runs
    the tick after ``time_`` without one: that tick's wall-clock instant (the run ``started``
    at controller time 0, paced at ``realtime_rate``) plus ``grace`` s."""
    return started + (time_ + period) / realtime_rate + grace


def on_grid(time_, period):
    """The tick instant nearest ``time_``: ``k * period`` for an integer k, the very float at which
    Drake schedules a periodic event of that period (``LeafSystem``'s next update time is
    ``offset + k * period``). A sum of periods drifts off it (0.01 added six times is not
    ``6 * 0.01``), and a context a few ulps before an event's instant runs that event's updates at
    another time than its publish, invalidating every cache the publish filled."""
    return round(time_ / period) * period


def next_tick(now, time_, period, lead_limit=LEAD_LIMIT):
    """Where a tick at ``time_`` advances to, the wall clock being at ``now`` (both in the
    controller's seconds): None if the controller is more than ``lead_limit`` ticks ahead of the
    wall clock (a burst of statuses: what came waits for its tick), else the next tick, or, if
    the loop has fallen behind, the last tick time not after the wall clock (the ticks in
    between run their updates unpublished); always a tick instant (:func:`on_grid`)."""
    if time_ > now + lead_limit * period + 1e-9:
        return None
    return max(round(time_ / period) + 1, math.floor(now / period + 1e-9)) * period
