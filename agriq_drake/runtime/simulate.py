"""A simulation of the task, as ``agriq sim`` runs it: the Simulator of a scenario and the loop that watches the task.

:func:`make_simulator` is Drake's ``Simulator`` with the scenario's ``SimulatorConfig``
applied (``ApplySimulatorConfig``); :func:`simulate_task` advances a
:func:`agriq_drake.builders.MakeSimulation` Diagram until the supervisor is done and
measures, by the simulation's ground truth, where the end effector was at each grasp;
:func:`sample_truth` says where each sample ended: in the container, at rest, or not.
"""

import dataclasses

import numpy as np

__all__ = ["make_simulator", "simulate_task", "TaskTimeout", "sample_truth", "SampleTruth", "TASK_STEP", "AT_REST_SPEED"]

# m/s: a sample slower than this is at rest.
AT_REST_SPEED = 0.01

# s between two looks at the task's phase (the progress lines, the grasp's ground truth).
TASK_STEP = 0.1


def make_simulator(scenario, diagram):
    """A Simulator of ``diagram`` configured by ``scenario.simulator_config``."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    return simulator


class TaskTimeout(RuntimeError):
    """The task's wall-clock deadline passed before it was done (:func:`simulate_task`)."""


def simulate_task(diagram, poses, duration, progress=None, step=TASK_STEP, *, simulator=None, kinematics=None,
                  deadline=None):
    """Run the task of a MakeSimulation ``diagram`` over the targets ``poses`` (X_OT).

    Advances in ``step`` s until the supervisor is done or ``duration`` s passed,
    calling ``progress(time, target, phase)`` on every change of phase. ``simulator``
    runs ``diagram`` (:func:`make_simulator`); a Simulator with Drake's defaults when not
    given; ``kinematics`` (the scenario's AgriQKinematics; the shipped robot's when not
    given) places the true end effector. Returns ``(report, truth, phase, simulated time)``: the supervisor's list of
    TargetOutcome, {target index: (position error m, orientation error deg)} of the true
    end effector against the true target at the end of its grasp (the simulation's
    ground truth), and the last phase. ``deadline``: a ``time.monotonic()`` instant after
    which the next step raises :class:`TaskTimeout` (a campaign's bound on one run).
    """
    import time

    from pydrake.systems.analysis import Simulator

    from agriq_drake.kinematics.whole_body import default_kinematics
    from agriq_drake.systems.pick_supervisor import Phase

    simulator = simulator if simulator is not None else Simulator(diagram)
    context = simulator.get_mutable_context()
    kinematics = kinematics if kinematics is not None else default_kinematics()
    truth, last = {}, None
    while context.get_time() < duration:
        if deadline is not None and time.monotonic() > deadline:
            raise TaskTimeout(f"the task was not done after its wall-clock bound, at {context.get_time():.1f} s "
                              f"of simulated time")
        simulator.AdvanceTo(min(context.get_time() + step, duration))
        phase = Phase(int(diagram.GetOutputPort("phase").Eval(context)[0]))
        current = int(diagram.GetOutputPort("target").Eval(context)[0])
        if phase == Phase.GRASP:  # the last sample of the dwell stays
            X = kinematics.X_OE(diagram.GetOutputPort("state.q").Eval(context))
            target = poses[current]
            R = X[:3, :3].T @ target[:3, :3]
            truth[current] = (float(np.linalg.norm(X[:3, 3] - target[:3, 3])),
                              float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))))
        if progress is not None and (current, phase) != last:
            progress(context.get_time(), current, phase)
            last = (current, phase)
        if phase == Phase.DONE:
            break
    return diagram.GetOutputPort("report").Eval(context), truth, phase, context.get_time()


@dataclasses.dataclass(frozen=True)
class SampleTruth:
    """Where a sample (a grape bunch) is, by the simulation's ground truth."""

    position: tuple  # (x, y, z) of its centre in {O}, m
    in_container: bool  # inside the container's walls, floor to rim, and at rest
    at_rest: bool


def sample_truth(diagram, context, *, kinematics, parameters):
    """A :class:`SampleTruth` per target of a MakeSimulation ``diagram`` in ``context``: its
    sample's position (``samples.position``), whether it is at rest (``samples.velocity``
    below AT_REST_SPEED, where the station gives one; a kinematic sample is at rest unless
    held) and inside the container of the robot at ``state.q``."""
    from agriq_drake.stations.kinematic_samples import inside_container

    positions = np.asarray(diagram.GetOutputPort("samples.position").Eval(context), dtype=float).reshape(-1, 3)
    speeds = np.zeros(len(positions))
    if diagram.HasOutputPort("samples.velocity"):
        velocities = np.asarray(diagram.GetOutputPort("samples.velocity").Eval(context), dtype=float)
        speeds = np.linalg.norm(velocities.reshape(-1, 3), axis=1)
    q = diagram.GetOutputPort("state.q").Eval(context)
    truths = []
    for position, speed in zip(positions, speeds):
        at_rest = bool(speed < AT_REST_SPEED)
        inside = inside_container(kinematics, parameters, q, position)
        truths.append(SampleTruth(tuple(float(x) for x in position), inside and at_rest, at_rest))
    return truths
