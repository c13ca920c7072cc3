"""Part B of the malformed-input campaign: malformed datagrams injected into the running loop
(``MakeLcmSimulation`` on memq), compared with a reference run without injection.
"""

import collections
import contextlib
import dataclasses
import io
import logging
import random
import time
import traceback

from agriq_drake.testing.fuzz.wire import _doubles, _nonfinite
from agriq_drake.testing.fuzz.logs import RECEIVER_LOGGER, _LogCount, log_period, log_rate_problems, receiver_log
from agriq_drake.testing.fuzz.part_a import Generator, is_estop_stop

KNOWN_UNDECODABLE_BUT_DECODED = {"string without NUL terminator", "string not UTF-8"}


COMMAND_CHANNELS = ("KINOVA_JACO_COMMAND", "AGRIQ_BASE_COMMAND", "AGRIQ_PERCEPTION_REQUEST")


class Monitor:
    """Every datagram on the loop's channels, except the ones this campaign injected."""

    def __init__(self, lcm, channels):
        self.real = {ch: [] for ch in channels}
        self.pending = {ch: collections.Counter() for ch in channels}
        for ch in channels:
            lcm.Subscribe(ch, lambda data, ch=ch: self._on(ch, data))

    def _on(self, channel, data):
        data = bytes(data)
        pending = self.pending[channel]
        if pending[data] > 0:
            pending[data] -= 1
            return
        self.real[channel].append(data)

    def injecting(self, channel, data):
        self.pending[channel][data] += 1


def _loop_receivers(simulation, channels):
    """(channel, receiver, queue) of every channel of ``channels`` that a receiver of
    ``simulation`` (a :class:`~agriq_drake.builders.LcmSimulation`) takes in: the hardware
    station's for the controller's side, the emulator's for the emulator's."""
    sides = {"controller": simulation.station, "emulator": simulation.emulator}
    loop = []
    for ch in channels:
        holder = sides.get(ch.side)
        if ch.in_loop and holder is not None and ch.name in holder.receivers:
            loop.append((ch, holder.receivers[ch.name], holder.queues[ch.name]))
    return loop


@dataclasses.dataclass
class LoopRun:
    end_time: float = 0.0
    wall_seconds: float = 0.0
    phase: str = ""
    report: list = dataclasses.field(default_factory=list)
    exception: str = ""
    real: dict = dataclasses.field(default_factory=dict)
    injected: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    injected_kinds: dict = dataclasses.field(default_factory=dict)
    expected: dict = dataclasses.field(default_factory=dict)  # channel -> Counter(decode_failure, reject, unchanged)
    skipped_known: int = 0
    counts: dict = dataclasses.field(default_factory=dict)    # channel -> serializer and receiver counts
    receiver_names: dict = dataclasses.field(default_factory=dict)  # channel -> its receiver's system name
    last_rejection: dict = dataclasses.field(default_factory=dict)
    log_records: list = dataclasses.field(default_factory=list)
    printed: str = ""
    stopped_samples: int = 0
    samples: int = 0


def run_loop(channels, *, m, seed, duration=None, end_time=None, expected_ticks=2700, progress=print):
    """One run of the task through LCM: inject ``m`` malformed datagrams (0: the reference run).

    Stops at ``end_time`` if given; otherwise when the task is done and all ``m`` are injected,
    or at ``duration`` (default: the scenario's)."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeLcmSimulation
    from agriq_drake.scenario import load_scenario
    from agriq_drake.stations.perception import vineyard_grasp_poses
    from agriq_drake.systems.pick_supervisor import Phase

    scenario = load_scenario(scenario_name="Kinematic")
    _, poses = vineyard_grasp_poses()
    poses = list(poses)[:1]
    lcm = DrakeLcm("memq://")
    simulation = MakeLcmSimulation(scenario, poses, lcm=lcm)
    diagram = simulation.diagram
    loop = _loop_receivers(simulation, channels)
    names = sorted({ch.name for ch, _, _ in loop} | set(COMMAND_CHANNELS))
    monitor = Monitor(lcm, names)
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    contexts = {ch.name: receiver.GetMyContextFromRoot(root) for ch, receiver, _ in loop}
    rng = random.Random(f"{seed}:loop")
    generators = {ch.name: Generator(ch, random.Random(f"{seed}:loop:{ch.key}"), channels, malformed_only=True)
                  for ch, _, _ in loop}
    period = scenario.controller.control_period
    duration = scenario.simulation_duration if duration is None else duration
    if duration < scenario.simulation_duration:
        expected_ticks = min(expected_ticks, int(duration / period))
    # 20 % more than an even spread, so that all m are in before the end; injection stops at m.
    probability = min(1.0, 1.2 * m / max(1, len(loop) * expected_ticks)) if m else 0.0
    run = LoopRun(injected_kinds={ch.name: collections.Counter() for ch, _, _ in loop},
                  expected={ch.name: collections.Counter() for ch, _, _ in loop})
    has_stopped = diagram.HasOutputPort("safety.stopped")
    handler = _LogCount(clock=root.get_time)
    root_logger = logging.getLogger()
    old_level = root_logger.level
    root_logger.addHandler(handler)
    root_logger.setLevel(logging.DEBUG)
    receiver_logger = logging.getLogger(RECEIVER_LOGGER)
    propagate = receiver_logger.propagate
    receiver_logger.addHandler(handler)
    receiver_logger.propagate = False  # counted here, not printed by the handlers of the root logger
    printed = io.StringIO()
    start = time.perf_counter()
    phase = None
    total = 0
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
            simulator.Initialize()
            k = 0
            while True:
                simulator.AdvanceTo(k * period + period / 2)
                done = phase == Phase.DONE
                if total < m:
                    p = 1.0 if done else probability
                    for ch, receiver, _ in loop:
                        if total >= m or rng.random() >= p:
                            continue
                        total += _inject(ch, receiver, contexts[ch.name], generators[ch.name], monitor, lcm, run)
                simulator.AdvanceTo((k + 1) * period)
                k += 1
                if k % 10 == 0:
                    phase = Phase(int(diagram.GetOutputPort("phase").Eval(root)[0]))
                    if has_stopped:
                        run.samples += 1
                        run.stopped_samples += diagram.GetOutputPort("safety.stopped").Eval(root)[0] > 0.5
                now = root.get_time()
                if end_time is not None:
                    if now >= end_time - 1e-9:
                        break
                elif (phase == Phase.DONE and total >= m) or now >= duration - 1e-9:
                    break
    except Exception:  # noqa: BLE001 - the campaign reports it
        run.exception = traceback.format_exc()
    finally:
        root_logger.removeHandler(handler)
        root_logger.setLevel(old_level)
        receiver_logger.removeHandler(handler)
        receiver_logger.propagate = propagate
    run.wall_seconds = time.perf_counter() - start
    run.end_time = root.get_time()
    run.printed = printed.getvalue()
    run.log_records = handler.records
    try:
        run.phase = Phase(int(diagram.GetOutputPort("phase").Eval(root)[0])).name
        run.report = [(o.reached, o.placed, o.reason) for o in diagram.GetOutputPort("report").Eval(root)]
    except Exception:  # noqa: BLE001
        run.phase = "?"
    run.real = monitor.real
    for ch, receiver, queue in loop:
        context = contexts[ch.name]
        run.receiver_names[ch.name] = receiver.get_name()
        run.counts[ch.name] = {"accepted": receiver.accepted(context), "rejections": receiver.rejections(context),
                               "decode_failures": queue.failures(), "duplicates": queue.duplicates()}
        run.last_rejection[ch.name] = receiver.last_rejection(context)
    return run


def _inject(channel, receiver, context, generator, monitor, lcm, run):
    """Publish one datagram the oracle says must be rejected; returns 1 (0 if none was found)."""
    memory = receiver.memory(context)
    history = monitor.real[channel.name][-8:]
    for _ in range(50):
        kind, payload = generator.next(memory.utime, history)
        parsed = channel.parse(payload)
        if not parsed.ok:
            if parsed.reason in KNOWN_UNDECODABLE_BUT_DECODED:
                run.skipped_known += 1  # the package decodes these (finding F1): their accounting differs
                continue
            expected = "decode_failure"
            break
        violations, ambiguous = channel.violations(parsed.fields)
        if ambiguous:
            continue
        if payload == memory.examined_key:
            expected = "unchanged"
            break
        stale = (receiver.ordered and not is_estop_stop(channel, parsed.fields) and memory.utime is not None
                 and parsed.fields["utime"] <= memory.utime)
        if violations or stale:
            expected = "reject"
            break
    else:
        return 0
    monitor.injecting(channel.name, payload)
    lcm.Publish(channel.name, payload)
    run.injected[channel.name] += 1
    run.injected_kinds[channel.name][kind] += 1
    run.expected[channel.name][expected] += 1
    return 1


def check_commands(channels_by_name, real):
    """Every command the controller published: decodes (strictly), right counts, finite."""
    out = {}
    for name in COMMAND_CHANNELS:
        ch = channels_by_name[name]
        stats = collections.Counter()
        largest = collections.defaultdict(float)
        examples = []
        for data in real.get(name, []):
            stats["published"] += 1
            parsed = ch.parse(data)
            if not parsed.ok:
                stats["undecodable"] += 1
                examples.append(f"undecodable: {parsed.field}: {parsed.reason}: {data[:80].hex()}")
                continue
            violations, _ = ch.violations(parsed.fields)
            nonfinite = _nonfinite(parsed.fields, _doubles(ch.schema))
            if nonfinite:
                stats["nonfinite"] += 1
                examples.append(f"non-finite {sorted(nonfinite)}: {data[:80].hex()}")
            elif violations:
                stats["malformed"] += 1
                examples.append(f"breaks {sorted(violations)}: {data[:80].hex()}")
            for f in ch.schema:
                if f.kind == "double" and not nonfinite:
                    value = parsed.fields[f.name]
                    largest[f.name] = max(largest[f.name], max(map(abs, value)) if isinstance(value, list)
                                          else abs(value))
        out[name] = {"published": stats["published"], "undecodable": stats["undecodable"],
                     "nonfinite": stats["nonfinite"], "malformed": stats["malformed"], "examples": examples[:3],
                     "largest_abs": dict(largest)}
    return out


def part_b(channels, m, seed, *, duration=None, progress=print):
    """The running loop with ``m`` injected datagrams, then the reference run; the record and its problems."""
    by_name = {ch.name: ch for ch in channels if ch.key == ch.name}
    progress(f"  [B] running the task with {m} malformed datagrams injected ...")
    fuzzed = run_loop(channels, m=m, seed=seed, duration=duration, progress=progress)
    progress(f"  [B] injected {sum(fuzzed.injected.values())} in {fuzzed.end_time:.2f} s simulated "
             f"({fuzzed.wall_seconds:.1f} s wall), phase {fuzzed.phase}; the reference run ...")
    clean = run_loop(channels, m=0, seed=seed, end_time=fuzzed.end_time, progress=progress)
    progress(f"  [B] reference: {clean.end_time:.2f} s simulated ({clean.wall_seconds:.1f} s wall), "
             f"phase {clean.phase}")
    problems, notes = [], []
    if fuzzed.exception:
        problems.append(f"exception out of AdvanceTo with injection:\n{fuzzed.exception}")
    if clean.exception:
        problems.append(f"exception out of AdvanceTo in the reference run:\n{clean.exception}")
    commands = check_commands(by_name, fuzzed.real)
    for name, stats in commands.items():
        if stats["nonfinite"] or stats["undecodable"] or stats["malformed"]:
            problems.append(f"{name}: {stats['nonfinite']} non-finite, {stats['undecodable']} undecodable, "
                            f"{stats['malformed']} malformed published commands: {stats['examples']}")
        if not stats["published"]:
            problems.append(f"{name}: nothing published")
    rows = []
    for name in fuzzed.injected_kinds:
        counts, reference, expected = fuzzed.counts[name], clean.counts[name], fuzzed.expected[name]
        injected = fuzzed.injected[name]
        decode_failures = counts["decode_failures"]
        rejections = counts["rejections"] - reference["rejections"]
        unchanged = injected - rejections - (decode_failures or 0)
        row = {"channel": name, "side": by_name[name].side, "injected": injected,
               "expected": dict(expected), "decode_failures": decode_failures, "rejections": rejections,
               "unchanged": unchanged, "accepted": counts["accepted"], "accepted_reference": reference["accepted"],
               "serializer_duplicates": counts["duplicates"], "last_rejection": fuzzed.last_rejection[name],
               "kinds": dict(fuzzed.injected_kinds[name])}
        rows.append(row)
        if counts["accepted"] != reference["accepted"]:
            problems.append(f"{name}: accepted {counts['accepted']} with injection, {reference['accepted']} without")
        if decode_failures is not None and decode_failures != expected["decode_failure"]:
            problems.append(f"{name}: {decode_failures} decode failures counted, {expected['decode_failure']} "
                            f"undecodable datagrams injected")
        if rejections != expected["reject"]:
            problems.append(f"{name}: {rejections} rejections counted, {expected['reject']} rejectable injected")
        if reference["rejections"] or (reference["decode_failures"] or 0):
            notes.append(f"{name}: the reference run rejected {reference['rejections']} and failed to decode "
                         f"{reference['decode_failures']}")
    identical = {}
    for name in sorted(set(fuzzed.real) | set(clean.real)):
        a, b = fuzzed.real.get(name, []), clean.real.get(name, [])
        same = a == b
        first = None if same else next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
        identical[name] = {"same": same, "published": len(a), "reference": len(b), "first_difference": first}
        if not same:
            problems.append(f"{name}: the published stream differs from the reference run's at message {first} "
                            f"({len(a)} vs {len(b)} messages)")
    if fuzzed.phase != clean.phase or fuzzed.report != clean.report:
        problems.append(f"the task ended {fuzzed.phase} {fuzzed.report} with injection, {clean.phase} {clean.report} "
                        f"without")
    if duration is None and fuzzed.phase != "DONE":
        problems.append(f"the task did not complete: phase {fuzzed.phase}")
    total_rejections = sum(r["rejections"] + (r["decode_failures"] or 0) for r in rows)
    period = log_period()
    lines, other_receiver_lines = receiver_log(fuzzed.log_records)
    log = {}
    for row in rows:
        name = row["channel"]
        receiver = fuzzed.receiver_names[name]
        mine = lines.get(receiver, [])
        times = [t for t, _, _ in mine]
        log[name] = {"receiver": receiver, "lines": len(mine), "reported": sum(c for _, c, _ in mine),
                     "rejections": row["rejections"], "decode_failures": row["decode_failures"],
                     "min_spacing_s": min((b - a for a, b in zip(times, times[1:])), default=None),
                     "longest_line": max((length for _, _, length in mine), default=0)}
        if period is not None:
            problems.extend(f"{name}: the log of {receiver}: {p}" for p in log_rate_problems(mine, fuzzed.end_time,
                                                                                             period))
            if row["rejections"] and not mine:
                problems.append(f"{name}: {row['rejections']} rejections and no log line")
        if log[name]["reported"] > row["rejections"]:
            problems.append(f"{name}: the log reports {log[name]['reported']} rejections, {row['rejections']} counted")

    def others(run):
        return ([f"{level}:{logger}:{message}"[:200] for _, logger, level, message in run.log_records
                 if logger != RECEIVER_LOGGER] + run.printed.splitlines())
    other_lines, reference_other = others(fuzzed), others(clean)
    if len(other_lines) > len(reference_other) or receiver_log(clean.log_records)[0]:
        notes.append(f"log lines other than the receivers' with injection: {other_lines[:3]}; without: "
                     f"{reference_other[:3]}")
    record = {"m": m, "injected": sum(fuzzed.injected.values()), "end_time_s": fuzzed.end_time,
              "wall_s": fuzzed.wall_seconds, "reference_wall_s": clean.wall_seconds, "phase": fuzzed.phase,
              "reference_phase": clean.phase, "report": fuzzed.report, "rows": rows, "commands": commands,
              "identical": identical, "skipped_known": fuzzed.skipped_known,
              "log_period_s": period, "log": log, "other_log_lines": len(other_lines),
              "reference_other_log_lines": len(reference_other),
              "reference_receiver_log_lines": sum(len(v) for v in receiver_log(clean.log_records)[0].values()),
              "log_examples": [m[:240] for _, logger, _, m in fuzzed.log_records if logger == RECEIVER_LOGGER][:3],
              "unparsed_receiver_log_lines": other_receiver_lines[:3],
              "rejections_counted": total_rejections,
              "safety_stopped_samples": [fuzzed.stopped_samples, fuzzed.samples],
              "reference_safety_stopped_samples": [clean.stopped_samples, clean.samples],
              "problems": problems, "notes": notes, "ok": not problems}
    record["ok"] = not problems
    return record


# ======================================================================================
# Report.
