"""The receivers' rejection log (logger ``agriq_drake.lcm``), as the campaign reads it: records
kept, lines parsed, and the rate limit (at most one line per ``LOG_PERIOD``) checked.
"""

import collections
import logging
import re


class _LogCount(logging.Handler):
    """Keeps every record: (clock(), logger name, level, message)."""

    def __init__(self, clock=None):
        super().__init__(logging.DEBUG)
        self.records = []
        self.clock = clock

    def emit(self, record):
        try:
            message = record.getMessage()
        except Exception:  # noqa: BLE001
            message = str(record.msg)
        self.records.append((self.clock() if self.clock else None, record.name, record.levelname, message))


RECEIVER_LOGGER = "agriq_drake.lcm"
_LOG_LINE = re.compile(r"^(?P<name>[^:]+): (?P<count>-?\d+) message\(s\) rejected")


def log_period():
    """The receivers' LOG_PERIOD (s), or None if this version of the package does not log rejections."""
    try:
        from agriq_drake.stations.lcm.receiver import LOG_PERIOD
    except ImportError:
        return None
    return float(LOG_PERIOD)


def receiver_log(records):
    """{receiver name: [(time, count reported, line length)]} of the receivers' rejection lines, and the
    other records of that logger."""
    lines, others = collections.defaultdict(list), []
    for t, name, _, message in records:
        if name != RECEIVER_LOGGER:
            continue
        match = _LOG_LINE.match(message)
        if match:
            lines[match.group("name")].append((t, int(match.group("count")), len(message)))
        else:
            others.append(message[:200])
    return dict(lines), others


def log_rate_problems(lines, span, period, resets=()):
    """Lines of one receiver more often than once per ``period`` of context time (a reset, i.e. a
    new receiver of the same name, may log again at once)."""
    problems = []
    times = [t for t, _, _ in lines]
    allowed = span / period + 1 + len(resets)
    if len(times) > allowed:
        problems.append(f"{len(times)} lines in {span:.2f} s, more than {allowed:.0f}")
    for a, b in zip(times, times[1:]):
        if b - a < period - 1e-9 and not any(a < r <= b for r in resets):
            problems.append(f"two lines {b - a:.4f} s apart (at {a:.3f} s and {b:.3f} s)")
            break
    if any(count <= 0 for _, count, _ in lines):
        problems.append(f"a line reports {min(c for _, c, _ in lines)} rejections")
    return problems
