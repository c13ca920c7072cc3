"""The common machinery of the status and target receivers: validate, keep the last valid, age it.

A receiver takes what a tolerant ``LcmSubscriberSystem`` outputs (a
:class:`~agriq_drake.stations.lcm.messages.Datagrams` batch: every datagram since the last
batch, examined one by one in order, so a rejected one never displaces a valid one before
it), one
datagram (``bytes``) or a decoded message, and applies the contract of docs/safety.md rules 4 and 5: a message
is accepted only if it passes its type's check and its ``utime`` is newer than the
last accepted one; anything else is rejected, counted once, with a reason naming
the field, and leaves the outputs on the last accepted message. Ordering by ``utime``
covers small reorderings only: a message more than ``TIMING.stream_jump_back`` older than
the last accepted one, or more than ``TIMING.stream_jump_ahead`` ahead of the stream's
clock, starts a new stream (a restarted driver, a stepped wall clock) once a second
message confirms it, and is reported once with its size. Before the first
accepted message the outputs say so (``valid`` = 0, ``status_age`` = inf): their
values are placeholders, never a measurement.
"""

import dataclasses
import logging
import math
import numbers

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem, ValueProducer

from agriq_drake.stations.lcm.messages import (LOG_PERIOD, Datagrams, MessageRejected, decode_message, message_key,
                                               reject)
from agriq_drake.systems.port_reads import value_or
from agriq_drake.timing import TIMING, expired
from agriq_drake.values import FrozenValue, freeze

__all__ = ["ReceiverMemory", "ValidatingReceiver"]



@dataclasses.dataclass(frozen=True)
class ReceiverMemory(FrozenValue):
    """Abstract state of a receiver (and the cached result of examining its input): a
    :class:`~agriq_drake.values.FrozenValue`, so ``values`` is held read-only."""

    values: object = None            # what the subclass extracted from the last accepted message; None before any
    utime: int | None = None         # utime of the last accepted message, us
    accepted_time: float = -math.inf  # context time stamped on the last accepted message, s
    seen_time: float = -math.inf     # context time at which the last accepted message was examined, s
    examined_key: object = None      # message_key of the message last examined
    examined_batch: int = 0          # Datagrams.serial of the batch last examined
    accepted_key: object = None      # message_key of the last accepted message
    examined_time: float = 0.0       # context time of the last commit of this memory, s
    accepted: int = 0                # messages accepted
    rejections: int = 0              # messages rejected
    last_rejection: str = ""         # why the last rejected message was rejected
    pending: tuple | None = None     # (utime, context time when examined) of a held jumped message
    restarts: int = 0                # new streams latched (restarted driver or stepped clock)
    clock: tuple | None = None       # (utime us, context time s): the accepted message that puts the
                                     # sender's clock furthest on, read from it (see _accept)
    last_restart: str = ""           # what the last new stream was: the jump's size


class ValidatingReceiver(LeafSystem):
    """Base class: one abstract input port of ``lcm_type`` named ``input_name``,
    and the outputs ``time_measured`` (1), ``valid`` (1) and ``status_age`` (1).

    Subclasses implement ``_check(message) -> values`` (raise
    :class:`MessageRejected` via :func:`reject`), declare their outputs from
    :meth:`_accepted_values` with ``prerequisites_of_calc={self._memory_ticket}``,
    then call ``_declare_status_outputs()``.

    How a message is examined: its :func:`message_key` is compared with the key of
    the message examined last; an equal key is the subscriber still holding the
    same message (indistinguishable from an exact duplicate right behind it), and
    changes nothing. A new key is checked once: accepted, or counted as a
    rejection, which includes a duplicate of the last accepted message arriving
    after another one (its ``utime`` is not newer).

    The examination is a cache entry over the input and the memory, so outputs
    follow the input without waiting for an event (direct feedthrough, like Drake's
    receivers). A per-step unrestricted update (also declared as an initialization
    and a forced event, so ``ExecuteForcedEvents(context)`` commits by hand)
    commits the examined memory to the state, which is what makes counts and the
    last valid message persist; when it commits new rejections it logs them on
    the ``agriq_drake.lcm`` logger, at most once per LOG_PERIOD of context time.
    The examination depends on the input alone (its cache entry reads the state without
    declaring it): the state is what the last commit wrote, the examination of the same
    input and the commit's time, which only the next message's examination reads. So a
    commit leaves the examination, the outputs and everything computed from them as they
    were (Drake applies every update of a step once any system's update did something,
    so a state prerequisite would make them all be computed again after each step), and a
    message is examined once, when it arrives. Code that writes a receiver's memory by
    hand must also change its input for the outputs to follow.

    A new stream: a message more than ``stream_jump_back`` s older than the last accepted
    one, or ahead of it by more than the receiver's time since plus ``stream_jump_ahead``
    s, is not ordered against the old stream. It is held (rejected, "held until a second
    message confirms a new stream") and the next message decides: one that follows it
    (newer, and not itself off its clock) confirms the new stream, which is latched from it
    (accepted; :meth:`restarts` counts, :meth:`last_restart` says the jump, logged once);
    one that follows the old stream is accepted as usual and the held one was a stray. So
    a driver restarted from 0, or a clock stepped back by more than ``stream_jump_back``
    or forward by more than ``stream_jump_ahead``, costs one message; a clock stepped back
    by less is a reordering (its messages are older until its clock passes the last
    accepted one, at most ``stream_jump_back``); a single datagram stamped far off costs
    nothing but its own rejection. Two messages delayed alike by more than
    ``stream_jump_back`` behind newer ones are a stream of their own: latched, and left
    again for the live one by the same rule.

    ``always_accept``, optional: values -> bool; a valid message for which it is true is
    accepted whatever its ``utime`` (the e-stop's stop: never held, never refused as old).

    With ``ordered=False`` every valid message is accepted as it arrives, whatever its
    ``utime`` (drake-jaco-driver executes every command it receives: ``HandleCommandMessage``
    in ``src/kinova_driver.cc`` reads neither ``utime`` nor ``joint_position``).

    With a ``queue`` (a :class:`~agriq_drake.stations.lcm.messages.DatagramQueue` heard on the
    bus; the hardware station's receivers) there is no input port: the receiver takes
    the queue's batches itself, with no subscriber system in between. Then the memory is
    the state alone, and the outputs follow it: :meth:`take_in` (a loop taking the
    statuses in by hand) examines what the queue holds and commits at once; the per-step
    commit takes in what came since as well. With ``commit_each_step=False`` there is no
    per-step commit: the loop's take-in at each tick is the commit (the hardware station
    built for a status-driven loop, ``publish_commands="forced"``).

    ``status_age`` = context time - the stamp of the last accepted message, or inf
    before one. A newly accepted message is stamped with the time of the last
    commit before it was seen: the latest instant it is known to have been absent,
    so the age is never under-estimated and never jumps back (it may
    over-estimate by up to one simulator step). ``time_measured`` is the message's
    own ``utime`` in seconds (the sender's clock; 0 before any message), as in
    Drake's JacoStatusReceiver. ``sender_time`` is the sender's clock now, as far as
    the receiver knows it: ``time_measured`` plus the time since the message was
    examined (0 before any message, as ``time_measured``: never a number that is not
    finite); the stations stamp their commands with it, so a driver that compares a
    command's ``utime`` with its own last status (drake-jaco-driver's
    ``max_timestamp_offset``, 0.1 s) finds them within a control period or two.
    """

    def __init__(self, lcm_type, input_name, *, stream_jump_back=TIMING.stream_jump_back,
                 stream_jump_ahead=TIMING.stream_jump_ahead, ordered=True, always_accept=None, queue=None,
                 commit_each_step=True):
        super().__init__()
        if queue is not None and getattr(queue, "lcm_type", None) is not lcm_type:
            raise ValueError(f"queue: expected a DatagramQueue of {lcm_type.__name__}, received {queue!r}")
        if queue is None and not commit_each_step:
            raise ValueError("commit_each_step: expected True for a receiver that reads its input port (only a "
                             "receiver on a queue is taken in by hand), received False")
        self._queue = queue
        self._lcm_type = lcm_type
        if queue is not None:
            queue.inspect_with(self._inspect)  # each message checked where its queue examines it
        self._ordered = bool(ordered)
        self._always_accept = always_accept
        for name, value in (("stream_jump_back", stream_jump_back), ("stream_jump_ahead", stream_jump_ahead)):
            if not (math.isfinite(float(value)) and float(value) > 0.0):
                raise ValueError(f"{name}: expected a finite time > 0 s, received {value!r}")
        self._back, self._ahead = float(stream_jump_back), float(stream_jump_ahead)
        # With a queue there is no input: nothing could be fed to it that the receiver would read.
        self._message = (None if queue is not None
                         else self.DeclareAbstractInputPort(input_name, AbstractValue.Make(lcm_type())))
        # Before any message the subscriber outputs a default-constructed one: that is
        # "nothing received", not a rejection.
        initial = ReceiverMemory(examined_key=message_key(lcm_type()))
        self._memory_index = self.DeclareAbstractState(AbstractValue.Make(initial))
        if queue is None:
            self._memory = self.DeclareCacheEntry(
                "the receiver memory after examining the current input",
                ValueProducer(allocate=AbstractValue.Make(initial).Clone, calc=self._calc_memory),
                prerequisites_of_calc={self.input_port_ticket(self._message.get_index())})
        else:
            self._memory = self.DeclareCacheEntry(
                "the receiver memory, as the last take-in or commit wrote it",
                ValueProducer(allocate=AbstractValue.Make(initial).Clone, calc=self._calc_held),
                prerequisites_of_calc={self.abstract_state_ticket(self._memory_index)})
        self._memory_ticket = self._memory.ticket()
        self.DeclareInitializationUnrestrictedUpdateEvent(self._commit)
        if commit_each_step:
            self.DeclarePerStepUnrestrictedUpdateEvent(self._commit)
        self.DeclareForcedUnrestrictedUpdateEvent(self._commit)  # ExecuteForcedEvents(context): tests, tools

    def _declare_status_outputs(self):
        """Declare ``time_measured``, ``valid``, ``status_age``, ``sender_time`` and ``restarts`` (the
        new streams latched so far; subclasses call it after their own outputs, so the port order
        reads like the docstrings)."""
        self.DeclareVectorOutputPort("time_measured", 1, self._output_time_measured,
                                     prerequisites_of_calc={self._memory_ticket})
        self.DeclareVectorOutputPort("valid", 1, self._output_valid, prerequisites_of_calc={self._memory_ticket})
        self.DeclareVectorOutputPort("status_age", 1, self._output_status_age,
                                     prerequisites_of_calc={self._memory_ticket, self.time_ticket()})
        self.DeclareVectorOutputPort("sender_time", 1, self._output_sender_time,
                                     prerequisites_of_calc={self._memory_ticket, self.time_ticket()})
        self.DeclareVectorOutputPort("restarts", 1, lambda c, o: o.SetAtIndex(0, self.memory(c).restarts),
                                     prerequisites_of_calc={self._memory_ticket})

    def _declare_status_valid(self, timeout):
        """Declare ``status_valid``: 1 while a message has been accepted and is younger than
        ``timeout`` s (:func:`~agriq_drake.timing.expired`), else 0 (the status watchdog of
        docs/safety.md rule 3; the status receivers call it)."""
        timeout = float(timeout)
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f"status_timeout: expected a finite time > 0 s, received {timeout!r}")
        self._status_timeout = timeout
        self.DeclareVectorOutputPort("status_valid", 1, self._output_status_valid,
                                     prerequisites_of_calc={self._memory_ticket, self.time_ticket()})

    # --- queries -------------------------------------------------------------------------
    def memory(self, context):
        """The :class:`ReceiverMemory` after examining the current input (with a queue: as the last
        take-in or commit wrote it)."""
        return self._memory.Eval(context)

    def committed(self, context):
        """The :class:`ReceiverMemory` as the last update committed it (reads the state: no
        examination, nothing recomputed)."""
        return context.get_abstract_state(self._memory_index).get_value()

    def rejections(self, context):
        """How many distinct messages this context has rejected."""
        return self.memory(context).rejections

    def last_rejection(self, context):
        """Why the last rejected message was rejected ("" if none was): ``field: expected ..., received ...``."""
        return self.memory(context).last_rejection

    def accepted(self, context):
        """How many messages this context has accepted."""
        return self.memory(context).accepted

    def take_in(self, context):
        """Examine what the queue holds (at the context's time) and write the memory at once, so
        that everything evaluated next reads it; True if anything came. Only with a ``queue``.

        A take-in is a commit: everything that came so far has been examined, so what comes
        next was absent at this instant (its ``examined_time``). A receiver built with
        ``commit_each_step=False`` is committed by its take-ins alone (and at initialization
        and a forced event): the loop that runs it takes it in at every tick."""
        if self._queue is None:
            raise ValueError(f"{self.get_name() or type(self).__name__}: expected a receiver built with a queue to "
                             "take in, received one that reads its input port")
        batch = self._queue.take()
        state = context.get_mutable_abstract_state(self._memory_index)
        before, now = state.get_value(), context.get_time()
        memory = self._committed_with(before, batch, now)
        state.set_value(memory)
        if batch is not None:
            self._report(now, before, memory)
        return batch is not None

    @property
    def ordered(self):
        """Whether messages are ordered by ``utime`` (False: each valid one is taken as it arrives)."""
        return self._ordered

    def restarts(self, context):
        """How many new streams (a restarted driver, a stepped clock) this context has latched."""
        return self.memory(context).restarts

    def last_restart(self, context):
        """The last new stream's jump ("" if none): ``utime jumped ... s``."""
        return self.memory(context).last_restart

    # --- for subclasses ------------------------------------------------------------------
    def _check(self, message):
        raise NotImplementedError

    def _accepted_values(self, context):
        """The values of the last accepted message, or None before one."""
        return self.memory(context).values

    def _vector_copier(self, key):
        """An output calc copying ``values[key]`` of the last accepted message (zeros before one)."""
        def calc(context, output):
            values = self._accepted_values(context)
            if values is None:
                output.SetZero()
            else:
                output.SetFromVector(values[key])
        return calc

    # --- machinery -----------------------------------------------------------------------
    def _inspect(self, message):
        """What a message says, ordering aside: (its utime, the values its check extracted), or
        the reason (a str) it is rejected whatever came before it. ``message`` is a datagram or
        a message. It depends on the message alone, so a queue runs it as the message arrives
        (:meth:`DatagramQueue.inspect_with`)."""
        try:
            if isinstance(message, (bytes, bytearray, memoryview)):
                message = decode_message(self._lcm_type, message)
            if not isinstance(message, self._lcm_type):
                reject("message", f"a {self._lcm_type.__name__}", f"a {type(message).__name__}")
            utime = message.utime
            if not isinstance(utime, numbers.Integral) or isinstance(utime, bool):
                reject("utime", "an integer (us)", repr(utime))
            return int(utime), freeze(self._check(message))  # frozen once, not at each memory made from it
        except MessageRejected as error:
            return str(error)
        except Exception as error:  # noqa: BLE001 - a malformed object must not stop the loop
            return self._unchecked(error)

    def _unchecked(self, error):
        return (f"message: expected a {self._lcm_type.__name__} that can be checked, received one that raised "
                f"{type(error).__name__}: {error}")

    def _examine(self, memory, message, now, decoded=None, inspected=None):
        """The memory after ``message`` (a datagram or a message), examined at ``now``;
        ``decoded``: the message a datagram decodes to, as :func:`decode_message` verified it
        (a :class:`Datagrams` item's), used as it is; ``inspected``: what :meth:`_inspect` said
        of it (a batch's, from a queue that inspected it as it arrived)."""
        key = message_key(message)  # a subscriber gives the datagram itself: its own key
        if key == memory.examined_key or key == b"":  # the same message again, or an empty (default) datagram
            return memory
        if inspected is None:
            inspected = self._inspect(decoded if decoded is not None else message)
        if isinstance(inspected, str):
            return memory.replace(examined_key=key, rejections=memory.rejections + 1, last_rejection=inspected)
        utime, values = inspected
        try:
            if not self._ordered or (self._always_accept is not None and self._always_accept(values)):
                return self._accept(memory, key, values, utime, now)  # whatever its utime
            if memory.utime is not None:
                jumped = self._jumped(memory, utime, now)
                if jumped is not None:
                    return jumped(key, values)
            if memory.utime is not None and utime <= memory.utime:
                if utime < memory.utime:
                    kind = "an older message"
                elif key == memory.accepted_key:
                    kind = "a duplicate of the last accepted message"
                else:
                    kind = "the same timestamp with other content"
                reject("utime", f"> {memory.utime} us (newer than the last accepted message)", f"{utime} ({kind})")
        except MessageRejected as error:
            reason = str(error)
        except Exception as error:  # noqa: BLE001 - a malformed object must not stop the loop
            reason = self._unchecked(error)
        else:
            return self._accept(memory, key, values, utime, now)
        return memory.replace(examined_key=key, rejections=memory.rejections + 1, last_rejection=reason)

    @staticmethod
    def _accept(memory, key, values, utime, now, **changes):
        # The sender's clock as the stream shows it: the accepted message that puts it furthest
        # on. A message that waited in a queue (taken in late, after a stall) is behind that
        # clock and leaves it; a new stream starts it again.
        clock = memory.clock
        since = memory.examined_time  # the last commit before the message was seen
        if clock is None or "restarts" in changes or utime / 1e6 > clock[0] / 1e6 + (since - clock[1]):
            clock = (utime, since)
        return memory.replace(values=values, utime=utime, accepted_time=since, seen_time=now, examined_key=key,
                              accepted_key=key, accepted=memory.accepted + 1, pending=None, clock=clock, **changes)

    def _jumped(self, memory, utime, now):
        """None when ``utime`` belongs to the current stream (ordered as usual); else a function
        (key, values) -> the memory after it: held as a candidate new stream, or latched as one
        when it confirms the candidate held before. Back: older than the last accepted utime by
        more than ``stream_jump_back`` (a delayed message is not older than the one before
        it). Forward: ahead of the stream's clock (``memory.clock``: the accepted message that
        put it furthest on, plus the receiver's time since) by more than ``stream_jump_ahead``
        (a delay only makes it less ahead)."""
        if not self._off(utime, memory.utime, memory.accepted_time, now, memory.clock):
            return None
        if memory.pending is not None:
            held_utime, held_time = memory.pending
            if utime > held_utime and not self._off(utime, held_utime, held_time, now):
                jump = (held_utime - memory.utime) / 1e6 - (held_time - memory.accepted_time)
                what = (f"utime jumped {jump:+.6g} s against the last accepted message's clock (from {memory.utime} "
                        f"to {held_utime} us): a restarted sender or a stepped clock; a new stream from {utime} us")
                return lambda key, values: self._accept(memory, key, values, utime, now,
                                                        restarts=memory.restarts + 1, last_restart=what)
        jump = (utime - memory.utime) / 1e6 - (now - memory.accepted_time)
        reason = (f"utime: expected at most {self._back:g} s before and {self._ahead:g} s ahead of the stream's "
                  f"clock ({memory.utime} us plus the time since), received {utime} ({jump:+.6g} s off: held until "
                  f"a second message confirms a new stream)")
        return lambda key, values: memory.replace(examined_key=key, rejections=memory.rejections + 1,
                                                  last_rejection=reason, pending=(utime, now))

    def _off(self, utime, since_utime, since_time, now, clock=None):
        """Whether ``utime`` is off the clock that read ``since_utime`` at receiver time ``since_time``
        (ahead of it: of ``clock``, (utime, time), if given)."""
        if (utime - since_utime) / 1e6 < -self._back:
            return True
        ahead_utime, ahead_time = clock if clock is not None else (since_utime, since_time)
        return (utime - ahead_utime) / 1e6 - (now - ahead_time) > self._ahead

    def _calc_memory(self, context, value):
        memory = context.get_abstract_state(self._memory_index).get_value()
        message = value_or(self._message, context)
        if message is None:  # unconnected: nothing received
            value.set_value(memory)
            return
        # The context time is read, not declared: a message is examined once, when the input
        # changes to it (a per-step dependency would recompute every output each step).
        now = context.get_time()
        if isinstance(message, Datagrams):
            if message.serial != memory.examined_batch:
                memory = self._examine_batch(memory, message, now)
            value.set_value(memory)
            return
        value.set_value(self._examine(memory, message, now))

    def _examine_batch(self, memory, batch, now, **changes):
        """The memory after each datagram of ``batch`` (a :class:`Datagrams`), in order, with
        ``changes`` (field -> value) made with the batch's own in one replace."""
        inspected = batch.inspected or (None,) * len(batch.items)
        for item, decoded, inspection in zip(batch.items, batch.decoded, inspected):
            memory = self._examine(memory, item, now, decoded, inspection)
        return memory.replace(examined_batch=batch.serial, **changes)

    def _committed_with(self, memory, batch, now):
        """The memory a commit at ``now`` writes: ``memory`` after ``batch`` (a queue's take, None
        if nothing came), stamped with ``now`` as its last commit."""
        if batch is None:
            return memory.replace(examined_time=now)
        return self._examine_batch(memory, batch, now, examined_time=now)

    def _calc_held(self, context, value):
        value.set_value(context.get_abstract_state(self._memory_index).get_value())

    def _commit(self, context, state):
        before = context.get_abstract_state(self._memory_index).get_value()
        now = context.get_time()
        if self._queue is None:
            memory = self._memory.Eval(context).replace(examined_time=now)
        else:
            memory = self._committed_with(before, self._queue.take(), now)
        state.get_mutable_abstract_state(self._memory_index).set_value(memory)
        self._report(now, before, memory)

    def _report(self, now, before, memory):
        """Log what ``memory`` holds new against ``before``: rejections (at a bounded rate), a new stream."""
        if memory.rejections > before.rejections:
            self._log_rejections(now, memory)
        if memory.restarts > before.restarts:
            logging.getLogger("agriq_drake.lcm").warning("%s: a new stream: %s", self.get_name() or type(self).__name__,
                                                         memory.last_restart)

    def _log_rejections(self, now, memory):
        """One warning per LOG_PERIOD at most: how many were rejected since the last line, and the latest reason."""
        last_time, last_count = getattr(self, "_logged", (-math.inf, 0))
        if now < last_time:  # another Context (or a restarted one): its own clock
            last_time, last_count = -math.inf, 0
        if 0.0 <= now - last_time < LOG_PERIOD:
            return
        logging.getLogger("agriq_drake.lcm").warning("%s: %d message(s) rejected since the last report; the latest: %s",
                        self.get_name() or type(self).__name__, memory.rejections - last_count, memory.last_rejection)
        self._logged = (now, memory.rejections)

    def _output_valid(self, context, output):
        output.SetAtIndex(0, 0.0 if self.memory(context).values is None else 1.0)

    def _output_status_valid(self, context, output):
        memory = self.memory(context)
        fresh = memory.values is not None and not expired(context.get_time() - memory.accepted_time,
                                                          self._status_timeout)
        output.SetAtIndex(0, 1.0 if fresh else 0.0)

    def _output_status_age(self, context, output):
        memory = self.memory(context)
        age = math.inf if memory.values is None else max(0.0, context.get_time() - memory.accepted_time)
        output.SetAtIndex(0, age)

    def _output_sender_time(self, context, output):
        memory = self.memory(context)
        if memory.utime is None:
            output.SetAtIndex(0, 0.0)
        else:
            output.SetAtIndex(0, memory.utime / 1e6 + max(0.0, context.get_time() - memory.seen_time))

    def _output_time_measured(self, context, output):
        memory = self.memory(context)
        output.SetAtIndex(0, 0.0 if memory.utime is None else memory.utime / 1e6)
