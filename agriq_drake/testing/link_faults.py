"""Link faults (docs/safety.md rule 8): what a faulty link does to each message, and the seeded draw.

Both fault injectors, :class:`~agriq_drake.testing.lcm_fault_injector.LcmFaultInjector`
on the LCM link and :class:`~agriq_drake.testing.port_fault_injector.PortFaultInjector`
between the controller and a simulated station wired directly, take a :class:`LinkFaults`
and draw each message's fate with :func:`draw_fate` from one seeded generator.

The faults, per channel and per message:

- loss: a datagram is dropped with probability ``loss``; with probability
  ``burst`` a burst starts that drops it and the next datagrams of that channel,
  1..``burst_ticks`` (uniform) in all;
- delay: each datagram is released ``delay`` +- ``jitter`` (uniform) after it was
  sent;
- reordering: with probability ``reorder`` a datagram is held one extra
  ``reorder_lag``, so the next one overtakes it;
- duplication: with probability ``duplicate`` a datagram is released twice,
  ``duplicate_gap`` apart (the injector's step or period);
- outages: every datagram sent within one of the ``outages`` windows (start, end),
  s, is lost: the link is down, beyond any watchdog.
"""

import dataclasses
import math
import typing

__all__ = ["ChannelCounts", "LinkFaults", "draw_fate"]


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
