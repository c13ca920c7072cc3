"""A simulation of the task, as ``agriq sim`` runs it: the Simulator of a scenario and the loop that watches the task.

:func:`make_simulator` is Drake's ``Simulator`` with the scenario's ``SimulatorConfig``
applied (``ApplySimulatorConfig``); :func:`simulate_task` advances a
:func:`agriq_drake.builders.MakeSimulation` Diagram until the supervisor is done and
measures, by the simulation's ground truth, where the end effector was at each grasp.
"""

import numpy as np

__all__ = ["make_simulator", "simulate_task", "TASK_STEP"]

# s between two looks at the task's phase (the progress lines, the grasp's ground truth).
TASK_STEP = 0.1


def make_simulator(scenario, diagram):
    """A Simulator of ``diagram`` configured by ``scenario.simulator_config``."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator_config, simulator)
    return simulator


def simulate_task(diagram, poses, duration, progress=None, step=TASK_STEP, *, simulator=None, kinematics=None):
    """Run the task of a MakeSimulation ``diagram`` over the targets ``poses`` (X_OT).

    Advances in ``step`` s until the supervisor is done or ``duration`` s passed,
    calling ``progress(time, target, phase)`` on every change of phase. ``simulator``
    runs ``diagram`` (:func:`make_simulator`); a Simulator with Drake's defaults when not
    given; ``kinematics`` (the scenario's AgriQKinematics; the shipped robot's when not
    given) places the true end effector. Returns ``(report, truth, phase, simulated time)``: the supervisor's list of
    TargetOutcome, {target index: (position error m, orientation error deg)} of the true
    end effector against the true target at the end of its grasp (the simulation's
    ground truth), and the last phase.
    """
    from pydrake.systems.analysis import Simulator

    from agriq_drake.kinematics.whole_body import default_kinematics
    from agriq_drake.systems.pick_supervisor import Phase

    simulator = simulator if simulator is not None else Simulator(diagram)
    context = simulator.get_mutable_context()
    kinematics = kinematics if kinematics is not None else default_kinematics()
    truth, last = {}, None
    while context.get_time() < duration:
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
