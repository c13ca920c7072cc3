"""Where the planners solve: inline (in the tick) or in a background worker process.

The planners' state machine around a solve in flight is tested with a deferred
executor whose jobs finish when the test says so; the real worker process, with
the jobs the controller gives it, against the inline results.
"""

import concurrent.futures
import os
import pickle

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator

from agriq_drake.collision import RobotCollisionChecker, shared_checker
from agriq_drake.kinematics import jaco2
from agriq_drake.planning.base_placement import plan_placement
from agriq_drake.systems.base_placement_planner import BasePlacementPlanner, PlacementJob
from agriq_drake.systems.planning_worker import (WORKER_NICENESS, BackgroundPlanning, InlinePlanning,
                                                 make_planning)
from agriq_drake.systems.swivel_ik_system import PickJob, SwivelIkSystem

Q_P = np.array([0.0, 0.0, np.pi / 2, 0.0, 0.1])
Q_STOW = np.radians([0, 180, 0, 90, 0, 180, 0])
# s: how long a test waits for the worker's answer before it fails (a hang guard).
WORKER_GUARD = 120.0


def side_target(position):
    X = np.eye(4)
    X[:3, :3] = np.column_stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]])
    X[:3, 3] = position
    return X


class Deferred:
    """An executor whose jobs run when the test finishes them (``finish()``), like a slow worker."""

    background = True

    def __init__(self):
        self.handles = []

    def submit(self, job, *args):
        handle = _Handle(job, args)
        self.handles.append(handle)
        return handle

    def warm(self, job):
        pass

    def close(self):
        pass

    def finish(self):
        for handle in self.handles:
            handle.finished = True


class _Handle:
    def __init__(self, job, args):
        self.job, self.args, self.finished = job, args, False

    def done(self):
        return self.finished

    def result(self):
        return self.job(*self.args)


class Failing:
    """A job that raises something other than a refusal (a bug in a solver)."""

    def __call__(self, *args):
        raise RuntimeError("solver broke")


def test_inline_planning_runs_the_job_at_once_and_raises_its_error_where_the_result_is_taken():
    planning = InlinePlanning()
    handle = planning.submit(lambda a, b: a + b, 2, 3)
    assert handle.done() and handle.result() == 5
    failed = planning.submit(Failing())
    assert failed.done()
    with pytest.raises(RuntimeError, match="solver broke"):
        failed.result()


def test_make_planning_names_a_bad_mode():
    assert isinstance(make_planning("inline"), InlinePlanning)
    with pytest.raises(ValueError, match=r"planning: expected one of \('inline', 'background'\), received 'thread'"):
        make_planning("thread")


def test_a_pickled_collision_checker_is_the_process_s_shared_one_with_the_same_arguments():
    checker = shared_checker(True, 0.01, 0.05)
    copy = pickle.loads(pickle.dumps(checker))
    assert copy is checker  # in this process: the cached one, not a second plant
    other = pickle.loads(pickle.dumps(RobotCollisionChecker(with_world=False, padding=0.02)))
    assert other is shared_checker(False, 0.02, other.edge_step)
    assert (other.padding, other.edge_step) == (0.02, RobotCollisionChecker.__init__.__kwdefaults__["edge_step"])


@pytest.fixture(scope="module")
def worker():
    planning = BackgroundPlanning()
    yield planning
    planning.close()


def test_the_background_worker_is_another_process_behind_the_control_loop(worker):
    pid = worker.worker_pid(timeout=120)
    assert pid != os.getpid()
    with open(f"/proc/{pid}/stat") as stat:
        niceness = int(stat.read().rsplit(")", 1)[1].split()[16])
    assert niceness == os.nice(0) + WORKER_NICENESS


def test_close_stops_the_worker_without_waiting_for_its_job():
    """Deploy closes the planning on its way out: a solve in flight must not hold the exit."""
    import signal
    import time

    planning = BackgroundPlanning()
    pid = planning.worker_pid(timeout=WORKER_GUARD)
    process = planning._pool._processes[pid]
    running = planning.submit(time.sleep, 3600.0)
    planning.close()
    # The pool's own thread may reap the worker first; then join returns at once and the exit
    # code appears when that thread has stored it: wait for the code, under the hang guard.
    deadline = time.monotonic() + WORKER_GUARD
    while process.exitcode is None and time.monotonic() < deadline:
        process.join(timeout=0.1)
        time.sleep(0.01)
    assert process.exitcode == -signal.SIGTERM, f"worker {pid} still running {WORKER_GUARD} s after close()"
    assert running.cancelled() or not running.done() or running.exception() is not None  # never returned


def test_the_background_worker_solves_as_inline_does(worker):
    placement = PlacementJob("exact", (("c_mod_min", 0.3),))
    X = side_target([0.5, 0.3, 0.7])
    there = worker.submit(placement, X, Q_P).result(timeout=120)
    here = plan_placement(X, Q_P, mode="exact", c_mod_min=0.3)
    assert there.feasible and here.feasible
    assert (there.s, there.gamma, there.c_mod) == (here.s, here.gamma, here.c_mod)
    # the IK job with a collision checker: the worker builds its own from models/
    pick = PickJob(jaco2.default_model(), shared_checker())
    X_RT = jaco2.forward_kinematics(np.radians([10, 150, 20, 100, 30, 120, 40]))
    there = worker.submit(pick, X_RT, Q_P, Q_STOW).result(timeout=120)
    here = pick(X_RT, Q_P, Q_STOW)
    assert there.feasible == here.feasible
    np.testing.assert_array_equal(there.q_grasp, here.q_grasp)
    assert (there.c_mod, there.candidates, there.collisions) == (here.c_mod, here.candidates, here.collisions)


def test_the_background_worker_refuses_and_fails_as_inline_does(worker):
    refused = worker.submit(PlacementJob("exact"), side_target([0.5, 0.3, 0.7]), [0.0, 0.0, 1.5, 0.0, 2.0])
    assert not refused.result(timeout=120).feasible and "gamma" in refused.result().reason
    assert "X_RT" in worker.submit(PickJob(jaco2.default_model()), np.full((4, 4), np.nan), Q_P, Q_STOW).result(
        timeout=120)
    with pytest.raises(RuntimeError, match="solver broke"):
        worker.submit(Failing()).result(timeout=120)


def planner_with(planning):
    dut = BasePlacementPlanner(mode="exact", c_mod_min=0.3, planning=planning)
    context = dut.CreateDefaultContext()
    dut.GetInputPort("target.X_OT").FixValue(context, RigidTransform(side_target([0.5, 0.3, 0.7])))
    dut.GetInputPort("q_P_estimated").FixValue(context, Q_P)
    return dut, context


def out(dut, context, name):
    return dut.GetOutputPort(name).Eval(context)[0]


def test_the_planner_holds_its_last_result_and_is_not_ready_while_a_solve_is_in_flight():
    planning = Deferred()
    dut, context = planner_with(planning)
    simulator = Simulator(dut, context)
    simulator.Initialize()
    assert len(planning.handles) == 1 and out(dut, context, "placement.ready") == 0.0
    assert dut.GetOutputPort("placement").Eval(context) is None  # nothing solved yet
    simulator.AdvanceTo(0.35)  # three more updates: the solve is still in flight, none is started again
    assert len(planning.handles) == 1 and out(dut, context, "placement.ready") == 0.0
    planning.finish()
    simulator.AdvanceTo(0.45)
    expected = plan_placement(side_target([0.5, 0.3, 0.7]), Q_P, mode="exact", c_mod_min=0.3)
    assert out(dut, context, "placement.ready") == 1.0 and out(dut, context, "placement.feasible") == 1.0
    assert out(dut, context, "placement.s") == expected.s and out(dut, context, "placement.gamma") == expected.gamma
    # a new target: not ready at once (the input changed), then a new solve; the first result holds
    dut.GetInputPort("target.X_OT").FixValue(context, RigidTransform(side_target([0.5, 5.0, 0.7])))
    assert out(dut, context, "placement.ready") == 0.0
    simulator.AdvanceTo(0.55)
    assert len(planning.handles) == 2 and out(dut, context, "placement.s") == expected.s
    planning.finish()
    simulator.AdvanceTo(0.65)
    assert out(dut, context, "placement.ready") == 1.0 and out(dut, context, "placement.feasible") == 0.0


def test_a_target_changed_during_a_solve_is_solved_for_after_it():
    planning = Deferred()
    dut, context = planner_with(planning)
    simulator = Simulator(dut, context)
    simulator.Initialize()
    dut.GetInputPort("target.X_OT").FixValue(context, RigidTransform(side_target([0.5, 0.2, 0.7])))
    planning.finish()
    simulator.AdvanceTo(0.05)  # the first solve is taken in, and the changed target is submitted at once
    assert len(planning.handles) == 2 and out(dut, context, "placement.ready") == 0.0
    planning.finish()
    simulator.AdvanceTo(0.15)
    expected = plan_placement(side_target([0.5, 0.2, 0.7]), Q_P, mode="exact", c_mod_min=0.3)
    assert out(dut, context, "placement.ready") == 1.0 and out(dut, context, "placement.s") == expected.s


def test_inline_the_planner_is_ready_at_the_update_that_solved():
    dut, context = planner_with(None)
    Simulator(dut, context).Initialize()
    assert out(dut, context, "placement.ready") == 1.0 and out(dut, context, "placement.feasible") == 1.0


def test_a_failing_solve_is_a_fault_of_the_planner_in_either_mode():
    from agriq_drake.systems.faults import FaultLog

    for planning in (InlinePlanning(), Deferred()):
        dut, context = planner_with(planning)
        dut._job = Failing()  # a solver bug, whichever process it ran in
        log = FaultLog()
        dut.set_fault_log(log)
        simulator = Simulator(dut, context)
        simulator.Initialize()
        if isinstance(planning, Deferred):
            planning.finish()
        simulator.AdvanceTo(0.15)
        assert [f.message for f in log.faults()] == ["RuntimeError: solver broke"]
        assert out(dut, context, "placement.ready") == 0.0


def test_the_ik_system_holds_its_last_goal_and_is_not_ready_while_a_solve_is_in_flight():
    planning = Deferred()
    dut = SwivelIkSystem(period=0.1, planning=planning)
    context = dut.CreateDefaultContext()
    X = jaco2.forward_kinematics(np.radians([10, 150, 20, 100, 30, 120, 40]))
    dut.GetInputPort("target.X_RT").FixValue(context, RigidTransform(X))
    dut.GetInputPort("q_P_estimated").FixValue(context, np.zeros(5))
    dut.GetInputPort("arm.position_measured").FixValue(context, Q_STOW)
    simulator = Simulator(dut, context)
    simulator.Initialize()
    assert out(dut, context, "grasp.ready") == 0.0 and out(dut, context, "grasp.feasible") == 0.0
    np.testing.assert_array_equal(dut.GetOutputPort("grasp.q_goal").Eval(context), np.zeros(7))  # no goal yet
    planning.finish()
    simulator.AdvanceTo(0.15)
    assert out(dut, context, "grasp.ready") == 1.0 and out(dut, context, "grasp.feasible") == 1.0
    goal = np.array(dut.GetOutputPort("grasp.q_goal").Eval(context))
    np.testing.assert_allclose(jaco2.forward_kinematics(goal), X, atol=1e-9)
    far = X.copy()
    far[:3, 3] += [2.0, 0.0, 0.0]
    dut.GetInputPort("target.X_RT").FixValue(context, RigidTransform(far))
    simulator.AdvanceTo(0.25)
    assert out(dut, context, "grasp.ready") == 0.0 and dut.reason(context) == "solving"
    np.testing.assert_array_equal(dut.GetOutputPort("grasp.q_goal").Eval(context), goal)  # the last goal holds
    planning.finish()
    simulator.AdvanceTo(0.35)
    assert out(dut, context, "grasp.ready") == 1.0 and out(dut, context, "grasp.feasible") == 0.0
    assert "too far" in dut.reason(context)
    np.testing.assert_array_equal(dut.GetOutputPort("grasp.q_goal").Eval(context), goal)


class _Patient:
    """A worker's Future that is not done the first time it is asked, and is done (once the
    worker has answered) every time after: the solve is in flight for one update, whatever
    the speeds of the simulation (which runs faster than real time) and of the worker (which
    runs behind every ordinary task of the machine)."""

    def __init__(self, future):
        self._future, self._asked = future, False

    def done(self):
        if not self._asked:
            self._asked = True
            return False
        if not concurrent.futures.wait([self._future], timeout=WORKER_GUARD).done:
            pytest.fail(f"the planning worker did not answer within {WORKER_GUARD} s")
        return True

    def result(self):
        return self._future.result()


class PatientPlanning(BackgroundPlanning):
    """The real worker, its answers waited for by the simulation (``_Patient``)."""

    def submit(self, job, *args):
        return _Patient(super().submit(job, *args))


def run_task(planning):
    """One target of the row on the kinematic station, the controller planning ``planning``
    (``background``: in the real worker, its answers waited for): its report."""
    from agriq_drake.builders import MakeSimulation
    from agriq_drake.scenario import load_scenario
    from agriq_drake.stations.perception import vineyard_grasp_poses
    from agriq_drake.systems.pick_supervisor import Phase

    scenario = load_scenario(scenario_name="Kinematic", scenario_text=f"{{task: {{targets: [grape_1]}}, controller: {{planning: !{planning.capitalize()} {{}}}}}}")
    names, poses = vineyard_grasp_poses()
    executor = PatientPlanning() if planning == "background" else make_planning(planning)
    simulation = MakeSimulation(scenario, [poses[names.index("grape_1")]], planning=executor)
    assert simulation.controller.planning is executor
    assert executor.background == (planning == "background")
    controller = simulation.controller.diagram
    simulator = Simulator(simulation.diagram)
    context = simulator.get_mutable_context()
    own = controller.GetMyContextFromRoot(context)
    try:
        simulator.Initialize()
        while context.get_time() < 90.0 and controller.GetOutputPort("phase").Eval(own)[0] != Phase.DONE:
            simulator.AdvanceTo(context.get_time() + 0.1)
        return controller.GetOutputPort("report").Eval(own)[0], simulation.controller.fault_log.describe()
    finally:
        executor.close()


def test_the_task_planned_in_the_background_reaches_the_same_grasp_as_planned_inline():
    inline, inline_faults = run_task("inline")
    background, background_faults = run_task("background")
    assert inline_faults == background_faults == []
    assert inline.reached and inline.placed and background.reached and background.placed
    # the same plans (solved by the same jobs), so the same placement and the same grasp
    assert (background.s, background.gamma, background.c_mod) == (inline.s, inline.gamma, inline.c_mod)
    assert background.position_error == pytest.approx(inline.position_error, abs=1e-4)
    # ... taken in later (a tick or more), which the supervisor waits for (inline: the settle time exactly)
    assert inline.phase_times["plan_base"] == pytest.approx(0.25, abs=0.011)
    assert background.phase_times["plan_base"] >= inline.phase_times["plan_base"]


def test_a_dead_worker_is_a_fault_of_the_planner_that_waits_for_it():
    """docs/safety.md: an exception in a controller system is a fault report (and a safe stop); a planning
    worker that died (killed, out of memory) must not leave the planner waiting for ever."""
    import signal

    from agriq_drake.systems.faults import FaultLog

    planning = BackgroundPlanning()
    try:
        os.kill(planning.worker_pid(timeout=WORKER_GUARD), signal.SIGKILL)
        # The pool notices the death in a thread of its own: until it has, a job is accepted and
        # then fails; after, submit raises. Either way, wait for it before the planner is built.
        with pytest.raises(concurrent.futures.process.BrokenProcessPool):
            planning.submit(os.getpid).result(timeout=WORKER_GUARD)
        dut, context = planner_with(planning)  # its warm() leaves the dead worker to the first solve
        log = FaultLog()
        dut.set_fault_log(log)
        simulator = Simulator(dut, context)
        simulator.Initialize()
        simulator.AdvanceTo(0.1)
        assert [f.message.split(":")[0] for f in log.faults()] == ["BrokenProcessPool"]
        assert out(dut, context, "placement.ready") == 0.0
        with pytest.raises(concurrent.futures.process.BrokenProcessPool):
            planning.submit(PlacementJob("exact"), side_target([0.5, 0.3, 0.7]), Q_P).result(timeout=10)
    finally:
        planning.close()
