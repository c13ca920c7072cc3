"""Malformed-input campaign (docs/safety.md rule 5): every subscribed LCM channel, both sides.

Part A, decode and validation. For each subscribed channel, N generated payloads
(random bytes, random bodies behind the right fingerprint, bit flips and byte
overwrites of valid encodings, truncation, extension, wrong fingerprints, another
type's message, negative or huge counts, NaN/Inf in every double field,
timestamps going backwards, same timestamp with other content, duplicates right
behind and late, wrong frame names, strings without their terminator, non-unit
quaternions, out-of-range ids, requests, e-stop commands and set-points, and
valid-but-unusual messages: extreme finite values, quaternions at the tolerance,
utime jumps) go three ways:

- pure: ``decode_message`` + the channel's ``check_*`` function;
- as the running code does: on the controller's side the datagram heard by the
  receiver's ``DatagramQueue`` and taken in (``take_in``, as the hardware station's
  receivers are), on the emulator's the subscriber's ``TolerantSerializer.Deserialize``
  into the subscriber's value and ``FixValue`` on the receiver's input; then ``Eval`` of
  every output and ``ExecuteForcedEvents`` (the per-step commit);
- raw: the datagram itself ``FixValue``'d on a second receiver (which decodes it).

``AGRIQ_BASE_SETPOINT`` goes through ``BaseBridge.handle_datagram`` of the base
bridge instead (fake serial port, fake clock: one datagram per 10 ms), and its
rate-limited refusal log is checked.

Every verdict is compared with an independent oracle: a struct-level reference
decoder of each type (strict LCM wire format: exact length, counts >= 0, strings
with a NUL terminator and UTF-8 text) and the rules of docs/lcm_contract.md
(counts, finiteness, frame "arm_base", | |q| - 1 | <= 1e-6, target_id >= -1,
request >= 0, e-stop 1 or 2, the bridge's ranges, utime newer than the last
accepted, R3 duplicates). Checked on every payload: no exception other than
MessageRejected; every rejection reads ``<field>: expected <...>, received <...>``
and names a field that is actually wrong; no malformed message accepted; no
valid one refused; every output finite (``status_age`` inf only while nothing
was accepted) and equal to what the last accepted message says.

Part B, the running loop. ``MakeLcmSimulation`` (kinematic scenario, one
target) on memq, with an extra publisher injecting M malformed datagrams (only
ones the oracle says must be rejected) half-way between two 10 ms ticks on every
channel the controller subscribes to and every channel the emulator subscribes
to, while the Simulator advances. Then the same loop again with no injection,
the same step schedule, as the reference. Checked: no exception out of
``AdvanceTo``; every command the controller publishes (KINOVA_JACO_COMMAND,
AGRIQ_BASE_COMMAND, AGRIQ_PERCEPTION_REQUEST) decodes with the right counts and
is finite; each injected datagram is counted exactly once, by the subscriber's
serializer (undecodable) or the receiver (rejected), or changes nothing (an exact
copy of the message held); the task completes as in the reference; the published
streams of both sides are byte-identical to the reference's; log lines emitted.

    python benchmarks/safety_fuzz.py           # full size: N = 100,000 per channel, M = 10,000
    python benchmarks/safety_fuzz.py --quick   # CI size (tests/testing/test_safety_fuzz.py)
    python benchmarks/safety_fuzz.py --part A --channel AGRIQ_TARGET --n 5000 --seed 3

Exit code 0 when every check holds, 1 otherwise. Known findings are listed in
benchmarks/SAFETY_RESULTS.md. The campaign itself (the oracle, both parts) is the library
:mod:`agriq_drake.testing.fuzz`; this file is its command line and report.
"""

import argparse
import datetime
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import _common  # noqa: E402

from agriq_drake.testing.fuzz.campaign import FULL_M, FULL_N, QUICK_DURATION, QUICK_M, QUICK_N, run  # noqa: E402


def _fields_text(counter, limit=8):
    items = counter.most_common()
    text = ", ".join(f"{field} {count}" for field, count in items[:limit])
    if len(items) > limit:
        text += f", {len(items) - limit} more fields ({sum(c for _, c in items[limit:])})"
    return text or "-"


def format_tally(t):
    lines = [f"{t.key}  ({t.side} side)"]

    def row(label, value, detail=""):
        lines.append(f"  {label:<34}{value:>10}   {detail}".rstrip())
    row("payloads", t.payloads, "kinds: " + ", ".join(f"{k} {n}" for k, n in sorted(t.kinds.items())))
    if t.side == "bridge":
        row("refused, not decodable", sum(t.decode_failures.values()), _fields_text(t.decode_failures))
        row("refused, decodable", sum(t.rejections.values()), _fields_text(t.rejections))
        row("forwarded", t.accepted, f"of which valid-but-unusual {t.accepted_unusual}")
        row("duplicates ignored", t.unchanged)
        e = t.extra
        if e:
            row("refusal log lines", e["refusal_log_lines"], f"at most 1 per {e['log_interval_s']:g} s: bound "
                f"{e['log_bound']} over {e['elapsed_s']:.0f} s of clock; {e['refusals_mentioned_in_log']} more "
                "counted in them")
    else:
        row("decode failures (DatagramQueue)", sum(t.decode_failures.values()), _fields_text(t.decode_failures))
        row("rejections (receiver)", sum(t.rejections.values()), _fields_text(t.rejections))
        row("accepted", t.accepted, f"of which valid-but-unusual {t.accepted_unusual}")
        row("unchanged (same message held)", t.unchanged)
        row("raw datagrams into a 2nd receiver", sum(t.raw.values()),
            ", ".join(f"{k} {n}" for k, n in sorted(t.raw.items())))
        row("decode_message + check", sum(t.pure.values()), ", ".join(f"{k} {n}" for k, n in sorted(t.pure.items())))
    row("crashes (must be 0)", t.problems["crash"])
    others = {k: v for k, v in t.problems.items() if k != "crash" and v}
    row("other problems (must be 0)", sum(others.values()), ", ".join(f"{k} {v}" for k, v in sorted(others.items())))
    notes = {k: v for k, v in t.notes.items() if v}
    if notes:
        row("notes", sum(notes.values()), ", ".join(f"{k} {v}" for k, v in sorted(notes.items())))
    if "log_lines" in t.extra:
        e = t.extra
        counts = ", ".join(f"{name.removeprefix('fuzz_').removesuffix('_receiver')}-fed {n}"
                           for name, n in sorted(e["log_lines"].items())) or "none"
        bound = ("the receivers do not log" if e["log_period_s"] is None else
                 f"at most 1 per {e['log_period_s']:g} s per receiver over {e['log_span_s']:g} s of context time")
        row("rejection log lines", sum(e["log_lines"].values()), f"{counts}; {bound}; longest line "
            f"{e['longest_log_line']} ch")
    if t.extra.get("longest_reason"):
        row("longest rejection reason", f"{t.extra['longest_reason']} ch", t.extra["longest_reason_example"][:90])
    row("time", f"{t.seconds:.1f} s", f"{1e6 * t.seconds / max(1, t.payloads):.0f} us per payload, all paths")
    for (category, signature), count in sorted(t.signatures.items()):
        lines.append(f"    ! {category}: {signature} (x{count})")
    return "\n".join(lines)


def format_summary(tallies):
    headers = ("channel", "side", "payloads", "decode fail", "rejected", "accepted", "unchanged", "crashes",
               "problems", "time s", "result")
    rows = [(t.key, t.side, t.payloads, sum(t.decode_failures.values()), sum(t.rejections.values()), t.accepted,
             t.unchanged, t.problems["crash"], sum(v for k, v in t.problems.items() if k != "crash"),
             f"{t.seconds:.1f}", "PASS" if t.ok else "FAIL") for t in tallies]
    return _common.format_table(rows, headers)


def format_part_b(b):
    lines = [f"task: phase {b['phase']} at {b['end_time_s']:.2f} s simulated (reference run: {b['reference_phase']}), "
             f"report {b['report']}",
             f"injected {b['injected']} malformed datagrams (target {b['m']}) half-way between ticks; "
             f"{b['wall_s']:.1f} s wall (reference run {b['reference_wall_s']:.1f} s)"]
    headers = ("channel", "side", "injected", "decode fail", "rejected", "unchanged", "expected (d/r/u)",
               "accepted", "accepted ref", "last rejection")
    rows = [(r["channel"], r["side"], r["injected"], "n/a" if r["decode_failures"] is None else r["decode_failures"],
             r["rejections"], r["unchanged"], "/".join(str(r["expected"].get(k, 0)) for k in
                                                       ("decode_failure", "reject", "unchanged")),
             r["accepted"], r["accepted_reference"], (r["last_rejection"] or "-")[:70]) for r in b["rows"]]
    lines.append(_common.format_table(rows, headers))
    headers = ("published command channel", "messages", "non-finite", "undecodable", "malformed", "largest |value|")
    rows = [(name, s["published"], s["nonfinite"], s["undecodable"], s["malformed"],
             ", ".join(f"{k} {v:.3g}" for k, v in s["largest_abs"].items()) or "-")
            for name, s in b["commands"].items()]
    lines.append(_common.format_table(rows, headers))
    same = [name for name, v in b["identical"].items() if v["same"]]
    differ = [f"{name} (at {v['first_difference']})" for name, v in b["identical"].items() if not v["same"]]
    lines.append(f"published streams byte-identical to the reference run: {len(same)}/{len(b['identical'])}"
                 + (f"; differ: {', '.join(differ)}" if differ else f" ({', '.join(same)})"))
    stopped, samples = b["safety_stopped_samples"]
    if samples:
        rs, rn = b["reference_safety_stopped_samples"]
        lines.append(f"safety.stopped = 1 in {stopped}/{samples} samples (every 100 ms), reference {rs}/{rn}")
    period = b["log_period_s"]
    lines.append("rejection log (agriq_drake.lcm logger) while running: " + (
        "the receivers do not log (no LOG_PERIOD in agriq_drake.stations.lcm.receiver)" if period is None else
        f"at most one line per receiver per {period:g} s of context time"))
    headers = ("channel", "receiver", "log lines", "rejections reported", "rejections", "decode failures (not in "
               "the log)", "min spacing s", "longest line")
    rows = [(name, v["receiver"], v["lines"], v["reported"], v["rejections"],
             "n/a" if v["decode_failures"] is None else v["decode_failures"],
             "-" if v["min_spacing_s"] is None else f"{v['min_spacing_s']:.2f}", v["longest_line"])
            for name, v in b["log"].items()]
    lines.append(_common.format_table(rows, headers))
    lines.append(f"other log lines: {b['other_log_lines']} with injection, {b['reference_other_log_lines']} without; "
                 f"receiver lines in the reference run: {b['reference_receiver_log_lines']}")
    if b["log_examples"]:
        lines.append("  e.g. " + "\n       ".join(b["log_examples"][:2]))
    if b["skipped_known"]:
        lines.append(f"candidates skipped (strings the package decodes but the strict oracle does not, finding F1): "
                     f"{b['skipped_known']}")
    for problem in b["problems"]:
        lines.append(f"  ! {problem}")
    for note in b["notes"]:
        lines.append(f"  note: {note}")
    lines.append(f"result: {'PASS' if b['ok'] else 'FAIL'}")
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"CI size: N = {QUICK_N}, M = {QUICK_M}, Part B over "
                        f"the first {QUICK_DURATION:g} s of the task")
    parser.add_argument("--n", type=int, help=f"payloads per channel in Part A (default {FULL_N})")
    parser.add_argument("--m", type=int, help=f"malformed datagrams injected in Part B (default {FULL_M})")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--part", choices=("A", "B", "AB"), default="AB")
    parser.add_argument("--channel", action="append", help="Part A on this channel only (repeatable)")
    parser.add_argument("--json", metavar="PATH", help="also write the record as JSON")
    args = parser.parse_args(argv)
    started = datetime.datetime.now(datetime.timezone.utc)
    machine = _common.machine_info()
    code = _common.code_state(["agriq_drake/stations/lcm", "agriq_drake/base_bridge.py", "agriq_drake/testing/fuzz",
                              "benchmarks/safety_fuzz.py"])
    command = "python benchmarks/safety_fuzz.py" + "".join(f" {a}" for a in (sys.argv[1:] if argv is None else argv))
    size = "QUICK (CI) run" if args.quick else "full run"
    print(f"Malformed-input campaign (docs/safety.md rule 5), {size}"
          f", seed {args.seed}, {started:%Y-%m-%d %H:%M:%S} UTC")
    print(f"machine: {machine['cpu']}, {machine['cores']} cores ({machine['cores_usable']} usable), Python "
          f"{machine['python']}, numpy {machine['numpy']}, drake {machine['drake']}")
    changes = code["uncommitted"]
    print(f"code:    commit {code['commit']} ({code['commit_subject']}); {len(changes)} uncommitted file(s) under "
          f"agriq_drake/, models/, benchmarks/" + (f": {', '.join(c.split()[-1] for c in changes)}" if changes else ""))
    print(f"         receivers' sources sha256 {code['sources_sha256_12']} (agriq_drake/stations/lcm/, base_bridge.py, "
          "agriq_drake/testing/fuzz/, benchmarks/safety_fuzz.py)")
    print(f"command: {command}", flush=True)
    start = time.perf_counter()
    result = run(quick=args.quick, n=args.n, m=args.m, seed=args.seed, parts=args.part, only=args.channel)
    if result["schema"]:
        print("\nreference schemas disagree with the generated types:\n  " + "\n  ".join(result["schema"]))
    if result["part_a"]:
        print(f"\n=== Part A: decode and validation, N = {result['n']} payloads per channel ===")
        for tally in result["part_a"]:
            print()
            print(format_tally(tally))
        print("\nSummary, Part A")
        print(format_summary(result["part_a"]))
    if result["part_b"] is not None:
        print(f"\n=== Part B: the running loop (MakeLcmSimulation, kinematic scenario, one target, memq), "
              f"M = {result['m']} ===")
        print(format_part_b(result["part_b"]))
    if result["warnings"]:
        print("\nwarnings raised meanwhile: " + "; ".join(f"{w} (x{n})" for w, n in result["warnings"].items()))
    total = time.perf_counter() - start
    after = _common.code_state(["agriq_drake/stations/lcm", "agriq_drake/base_bridge.py", "agriq_drake/testing/fuzz",
                                "benchmarks/safety_fuzz.py"])
    if (after["commit"], after["sources_sha256_12"], after["diff_sha256_12"]) != (
            code["commit"], code["sources_sha256_12"], code["diff_sha256_12"]):
        print(f"\nNOTE: the tree changed while the campaign ran (now commit {after['commit']}, receivers' sources "
              f"sha256 {after['sources_sha256_12']}); every module was imported at the start, so the run measured "
              "the code of the header")
    print(f"\ncampaign {'PASS' if result['ok'] else 'FAIL'}; {total:.1f} s")
    if args.json:
        record = {"date_utc": started.isoformat(timespec="seconds"), "command": command, "machine": machine,
                  "code": code, "seconds": total, "n": result["n"], "m": result["m"], "seed": args.seed,
                  "quick": args.quick, "schema": result["schema"], "ok": result["ok"],
                  "part_a": [t.record() for t in result["part_a"]], "part_b": result["part_b"],
                  "warnings": dict(result["warnings"])}
        with open(args.json, "w") as fp:
            json.dump(record, fp, indent=1, default=str)
        print(f"wrote {args.json}")
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
