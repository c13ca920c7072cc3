"""The controller's behaviour in four hashes: a refactoring that changes none of them changes nothing.

Each part runs a fixed, deterministic simulation and hashes (SHA-256, first 16 hex digits)
what the controller did in it, byte for byte:

- ``lcm``: the controller on the hardware station and the kinematic emulator on one
  ``memq://`` bus (``MakeLcmSimulation``), target ``grape_0``, the first 15 s: every message
  on the bus (simulated delivery time, channel, bytes): the command stream and the
  statuses it answered.
- ``lcm_faults``: the same over a faulty link (``LinkFaults``: 5 % loss, 10 ms delay with
  5 ms jitter, 2 % duplicates, 2 % reordering, seed 3).
- ``kinematic``: ``MakeSimulation`` on the kinematic station, the whole row, to the end of
  the task: the true state ``q`` every 0.1 s and the supervisor's report.
- ``dynamic``: the same on the dynamic station (MultibodyPlant, SAP), targets ``grape_0``
  and ``grape_5`` (one sampled, one refused), the first 40 s.

Floats are hashed as their IEEE-754 bytes, so a change in the last bit shows. Run it on two
commits (``git worktree``) and compare the lines::

    python benchmarks/fingerprint.py              # every part, about 1 min on 2 cores
    python benchmarks/fingerprint.py --part lcm   # one part
"""

import argparse
import hashlib
import logging
import struct
import sys
import time

import numpy as np

PARTS = ("lcm", "lcm_faults", "kinematic", "dynamic")
LCM_DURATION = 15.0  # s
DYNAMIC_DURATION = 40.0  # s
FAULTS = dict(loss=0.05, delay=0.01, jitter=0.005, duplicate=0.02, reorder=0.02, seed=3)


def _grasp_poses(targets):
    from agriq_drake.stations.perception import vineyard_grasp_poses

    names, poses = vineyard_grasp_poses()
    if not targets:
        return names, list(poses)
    return targets, [poses[names.index(name)] for name in targets]


def _digest(chunks):
    h = hashlib.sha256()
    for chunk in chunks:
        h.update(chunk)
    return h.hexdigest()[:16]


def _floats(values):
    values = np.asarray(values, dtype=float).ravel()
    return struct.pack(f"<{values.size}d", *values)


def lcm_part(faults=None):
    """Hash of every message on the bus of MakeLcmSimulation over LCM_DURATION s (grape_0)."""
    from pydrake.lcm import DrakeLcm
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeLcmSimulation
    from agriq_drake.scenario import load_scenario
    from agriq_drake.testing.link_faults import LinkFaults

    scenario = load_scenario(scenario_name="Kinematic", scenario_text="{task: {targets: [grape_0]}}")
    _, poses = _grasp_poses(["grape_0"])
    bus = DrakeLcm("memq://")
    diagram = MakeLcmSimulation(scenario, poses, lcm=bus, faults=None if faults is None else LinkFaults(**faults)).diagram
    simulator = Simulator(diagram)
    context = simulator.get_context()
    chunks = []
    bus.SubscribeAllChannels(lambda channel, data: chunks.append(
        struct.pack("<q", int(round(context.get_time() * 1e6))) + channel.encode() + b"\0" + bytes(data)))
    simulator.Initialize()
    period = scenario.controller.control_period
    for k in range(1, int(round(LCM_DURATION / period)) + 1):
        simulator.AdvanceTo(k * period)
    return _digest(chunks), f"{len(chunks)} messages"


def direct_part(station, targets, duration=None):
    """Hash of the true q every 0.1 s and of the report of MakeSimulation on ``station``."""
    from pydrake.systems.analysis import Simulator

    from agriq_drake.builders import MakeSimulation
    from agriq_drake.scenario import load_scenario

    scenario = load_scenario(scenario_name="Default", scenario_text=f"{{station: !{station.capitalize()} {{}}}}")
    names, poses = _grasp_poses(targets)
    diagram = MakeSimulation(scenario, poses).diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    duration = scenario.simulation_duration if duration is None else duration
    chunks, k = [], 0
    from agriq_drake.systems.pick_supervisor import Phase
    while context.get_time() < duration:
        k += 1
        simulator.AdvanceTo(min(k * 0.1, duration))
        chunks.append(_floats(diagram.GetOutputPort("state.q").Eval(context)))
        if Phase(int(diagram.GetOutputPort("phase").Eval(context)[0])) == Phase.DONE:
            break
    report = diagram.GetOutputPort("report").Eval(context)
    for outcome in report:
        chunks.append(repr(outcome).encode())
    placed = sum(bool(outcome.placed) for outcome in report)
    return _digest(chunks), f"{len(names)} targets, {placed} placed, {context.get_time():.1f} s simulated"


def run_part(name):
    if name == "lcm":
        return lcm_part()
    if name == "lcm_faults":
        return lcm_part(FAULTS)
    if name == "kinematic":
        return direct_part("kinematic", [])
    return direct_part("dynamic", ["grape_0", "grape_5"], DYNAMIC_DURATION)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--part", action="append", choices=PARTS, help="one part (repeatable); default: all")
    args = parser.parse_args(argv)
    # The faulty link's rejections are the behaviour hashed, not news.
    logging.getLogger("agriq_drake.lcm").setLevel(logging.ERROR)
    for name in args.part or PARTS:
        start = time.perf_counter()
        digest, what = run_part(name)
        print(f"{name:11} {digest}  ({what}; {time.perf_counter() - start:.1f} s)", flush=True)


if __name__ == "__main__":
    sys.exit(main())
