"""The timing rules of the controller, the stations and the real-time loop, in one place.

The controller's and the stations' periods, the watchdogs, the status timeout, the drivers'
command expiry and the real-time loop's limits are the fields of :class:`Timing`, and
``TIMING`` holds the values in force; the systems that apply a rule take their default from
it (the base's own control period is the parameter file's, ``base.control_period``). The
rules themselves are docs/safety.md's (watchdogs, status validity) and
docs/lcm_contract.md's (what a driver does when commands stop).
"""

import dataclasses

__all__ = ["Timing", "TIMING", "expired"]


@dataclasses.dataclass(frozen=True)
class Timing:
    # s, the controller's tick: the Jaco2 expects its commands streamed at 100 Hz.
    control_period: float = 0.01
    # s between two looks of the base placement planner and the IK system at their inputs.
    planning_period: float = 0.1
    # s: a status older than this is not valid (docs/safety.md rule 3).
    status_timeout: float = 0.05
    # s: how far back a message's utime may be from the last accepted one and still be a
    # reordering of the stream; further back it is a new stream (a restarted driver, a clock
    # stepped back; docs/lcm_contract.md R6). A reordering larger than the status timeout could
    # only bring a status too old to use.
    stream_jump_back: float = 0.05
    # s: how far a message's utime may run ahead of the last accepted one, beyond the time the
    # receiver has run since, and still be the same stream; further ahead it is held until a
    # second message confirms a new stream (a clock stepped forward, a stray stamp). Larger than
    # a stall of the controller's loop, during which its clock does not run while the driver's does.
    stream_jump_ahead: float = 0.5
    # s without a valid arm request before the SafetyLimiter stops the arm (docs/safety.md rules 1-2).
    arm_watchdog: float = 0.05
    # s without a valid base request before the SafetyLimiter stops wheels and pitch (rules 1-2).
    base_watchdog: float = 0.1
    # s without a valid command after which the arm driver stops the arm: the Jaco2's own
    # behaviour when velocity commands stop streaming (its buffer runs out "shortly after":
    # the README of drake-jaco-driver). A choice equal to the controller's arm watchdog.
    arm_command_expiry: float = 0.05
    # s without a valid command after which the base firmware stops wheels and pitch
    # (docs/safety.md rule 1, driver rule B of docs/lcm_contract.md).
    base_command_expiry: float = 0.1
    # Zero-velocity commands ``agriq deploy`` publishes on the way out, one control period apart.
    stop_repeats: int = 5
    # Ticks the status-driven loop's clock may lead the wall clock by. In steady state it leads
    # by up to one tick plus the statuses' jitter (their phase against the wall clock's grid is
    # whatever the start made it), so a limit of one tick made an early status wait for the next
    # one; two hold off only the bursts a driver sends when it catches up after a stall.
    lead_limit: int = 2
    # s the status-driven loop waits for the other status of a period (the arm and base drivers
    # publish apart).
    pair_wait: float = 0.001
    # Bus polls after the first datagram of a tick, before the tick runs (a flood must not stall it).
    drain_limit: int = 20
    # s past a tick's wall-clock instant that the status-driven loop waits for a status before
    # it runs the tick without one: with no robot on the bus it still ticks every control period
    # (docs/lcm_contract.md: "every 10 ms, never more than 20 ms apart"), and a status a little
    # late still starts its own tick.
    tick_grace: float = 0.0025


TIMING = Timing()


def expired(age, limit, *, tolerance=0.0):
    """The rule of every watchdog and expiry of :class:`Timing`: what was received ``age`` s ago
    has expired when it is older than ``limit`` s by more than ``tolerance`` (a NaN age has).

    The drivers' command expiry, the hardware station's status validity and the port fault
    injector's receivers all apply it."""
    return not age <= limit + tolerance
