"""The crop-sampling task end to end: the controller on the dynamic station, default scenario.

Every feasible grape of the default row must be grasped within 1 cm and 2 degrees of
the TRUE target (simulation ground truth, not the controller's own view) and its
sample, a free body held by the fingers' contact alone, must lie in the container at
the end, each in a cell of its own; the infeasible one is reported with no arm motion
and still hangs. Once without and once with 5 mm (RMS) of perception noise.

Two simulations, both on the dynamic station, run once for the module (fixture
``runs``) and read by the tests:

- without noise, the whole default row (six targets): the main job;
- with 5 mm of noise, four targets of the row (NOISY_TARGETS): first MOVED, a bunch
  10 cm along the row from where perception saw it (it moved after the second
  perception; 3 cm is not enough: the fingers, closing, push the bunch between them and
  grasp it), which the hand must report missed, untouched, before the next target is
  placed; then grape_2 and grape_4,
  the lowest and the highest feasible grape (the noise-free row's largest grasp error
  is at grape_2, 0.7 mm), and grape_5, out of reach by 13 to 16 mm only (from where
  the base stands), which the noise must not make look reachable. What the noise
  tests, the aim at the mean of the four observations taken after the base motion
  (off by 2.5 mm RMS), is the same for every feasible target, so two of them exercise
  it; the noise-free run has every target of the row.

The noisy simulation runs in a worker process while this one runs the noise-free
row: on two otherwise idle cores (CI's) the module takes about as long as the row
alone. The worker is a fresh interpreter ("spawn": no fork of a process holding
Drake's threads) that imports this module by name: pytest's default "prepend" import
mode puts its folder on sys.path, which the worker inherits.

On the kinematic station over 12 seeds, NOISY_TARGETS' true grasp error was 2.3 mm
on average and 4.0 mm at most (none above 1 cm), the mean of the two above 1 mm for
every seed (1.45 mm at least); over 12 seeds x 5 targets of the whole row 3.4 mm on
average and 6.4 mm at most: the seeded run below is a fair sample, not a lucky one.
"""

import concurrent.futures
import multiprocessing

import numpy as np
import pytest

from agriq_drake.builders import MakeSimulation
from agriq_drake.runtime.simulate import make_simulator, sample_truth, simulate_task
from agriq_drake.scenario import Dynamic, load_scenario, load_scenario_files
from agriq_drake.systems.pick_supervisor import Phase
from agriq_drake.world import load_vineyard

INFEASIBLE = "grape_5"  # 1.5 m high: out of reach with a horizontal approach
NOISE = 0.005
# A bunch that moved along the row after the second perception: the hand closes where it was.
MOVED, MOVED_BY = "grape_1", np.array([0.0, 0.10, 0.0])
NOISY_TARGETS = [MOVED, "grape_2", "grape_4", INFEASIBLE]


def run_default(scenario_text, moved=None):
    """(names, report, truth, phase, samples) of the Default scenario with
    ``scenario_text`` (at module level: the worker process runs it too). ``moved``: {name:
    (3,) m}, bunches that are that far from where perception sees them (moved after it
    looked)."""
    scenario = load_scenario(scenario_name="Default", scenario_text=scenario_text)
    assert isinstance(scenario.station, Dynamic)
    files = load_scenario_files(scenario)
    seen = [np.array(X, dtype=float) for X in files.target_poses]
    for name, offset in (moved or {}).items():
        seen[files.target_names.index(name)][:3, 3] -= offset
    diagram = MakeSimulation(scenario, target_poses=seen, target_names=files.target_names, files=files).diagram
    simulator = make_simulator(scenario, diagram)
    report, truth, phase, _ = simulate_task(diagram, files.target_poses, scenario.simulation_duration,
                                            simulator=simulator, kinematics=files.kinematics)
    samples = sample_truth(diagram, simulator.get_context(), kinematics=files.kinematics,
                           parameters=files.parameters)
    return files.target_names, report, truth, phase, samples


@pytest.fixture(scope="module")
def runs():
    """{noise: (names, report, truth, phase)}: the noisy run in a worker process, the whole row here."""
    spawn = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=1, mp_context=spawn) as pool:
        noisy = pool.submit(run_default,
                            f"{{station: {{perception_noise: {NOISE}}}, random_seed: 7, "
                            f"task: {{targets: [{', '.join(NOISY_TARGETS)}]}}}}", {MOVED: MOVED_BY})
        clean = run_default("{station: {perception_noise: 0.0}, random_seed: 7}")
        return {0.0: clean, NOISE: noisy.result()}


@pytest.mark.slow
@pytest.mark.parametrize("noise", [0.0, NOISE])
def test_every_feasible_target_is_grasped_within_1_cm_and_2_degrees_and_lies_in_the_container(runs, noise):
    names, report, truth, phase, samples = runs[noise]
    assert phase == Phase.DONE
    if noise == 0.0:
        assert len(names) >= 6  # the whole row
    else:
        assert names == NOISY_TARGETS
    assert INFEASIBLE in names
    errors, cells = [], []
    for name, outcome in zip(names, report):
        sample = samples[outcome.index]
        if name == INFEASIBLE:
            assert not outcome.reached and outcome.reason.startswith("infeasible:")
            assert "move_arm" not in outcome.phase_times and outcome.index not in truth
            assert not sample.in_container and sample.at_rest  # still hanging where it was
            continue
        if name == MOVED and noise:
            continue  # test_a_bunch_that_moved_after_the_second_perception_is_missed_and_the_next_placed
        assert outcome.reached and outcome.placed and outcome.hand == "released", (name, outcome.reason)
        assert sample.in_container and sample.at_rest, (name, sample)  # the ground truth
        position, orientation = truth[outcome.index]
        assert position <= 0.01 and orientation <= 2.0, (name, position, orientation)
        errors.append(position)
        cells.append(np.array(sample.position))
    if noise == 0.0:
        assert max(errors) < 0.003  # what is left is the controller's own error
    else:
        assert np.mean(errors) > 0.001  # the noise is really applied
    # Each sample in a cell of its own: no two closer than a bunch's diameter.
    gaps = [np.linalg.norm(a - b) for k, a in enumerate(cells) for b in cells[k + 1:]]
    assert min(gaps) >= 2 * load_vineyard().grapes.radius - 1e-3, gaps


@pytest.mark.slow
def test_a_bunch_that_moved_after_the_second_perception_is_missed_and_the_next_placed(runs):
    names, report, truth, phase, samples = runs[NOISE]
    moved, after = report[names.index(MOVED)], report[names.index(MOVED) + 1]
    assert moved.reached and not moved.placed and moved.hand == "missed", moved.reason
    assert moved.reason == "reached; the fingers closed on nothing (missed)"
    assert "place" not in moved.phase_times and "release" not in moved.phase_times  # straight home
    # The bunch was never carried: it still hangs where it moved to.
    where = load_vineyard().grapes.targets
    hung = np.array(next(t.position for t in where if t.name == MOVED), dtype=float)
    sample = samples[moved.index]
    assert not sample.in_container and np.linalg.norm(np.array(sample.position) - hung) < 0.01, sample
    assert after.placed and samples[after.index].in_container
