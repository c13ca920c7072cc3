"""GrapeStems: the bunches hang from stems that pull, never push, and break for good."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from agriq_drake.stations.stems import GrapeStems
from agriq_drake.world import GRAVITY, add_vineyard, bunch_bodies, load_vineyard

VINEYARD = load_vineyard()
GRAPES = VINEYARD.grapes
STEM = GRAPES.stem


def hanging_world():
    """The vineyard with free bunches and their stems, nothing else; (diagram, plant, stems, bunches)."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.002, discrete_contact_approximation="sap"),
                                 builder)
    world = add_vineyard(plant, bunches="free")
    plant.Finalize()
    bunches = bunch_bodies(plant, world)
    stems = builder.AddSystem(GrapeStems(plant, bunches, GRAPES, period=plant.time_step()))
    builder.Connect(plant.get_state_output_port(), stems.GetInputPort("state"))
    builder.Connect(stems.GetOutputPort("applied_generalized_force"), plant.get_applied_generalized_force_input_port())
    for name in ("samples.stem_intact", "samples.position", "samples.velocity"):
        builder.ExportOutput(stems.GetOutputPort(name), name)
    return builder.Build(), plant, stems, bunches


def moved(plant, root, body, offset):
    """Put ``body`` ``offset`` (3, m, in {O}) from its target, at rest."""
    context = plant.GetMyMutableContextFromRoot(root)
    target = np.asarray(GRAPES.targets[[b.index() for b in bunch_bodies(plant, body.model_instance())].index(
        body.index())].position)
    plant.SetFreeBodyPose(context, body, RigidTransform(target + np.asarray(offset, dtype=float)))


def test_every_bunch_hangs_still_at_its_target():
    diagram, plant, stems, bunches = hanging_world()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(1.0)
    context = simulator.get_context()
    positions = diagram.GetOutputPort("samples.position").Eval(context).reshape(-1, 3)
    np.testing.assert_allclose(positions, [t.position for t in GRAPES.targets], rtol=0, atol=1e-4)
    assert np.max(np.abs(diagram.GetOutputPort("samples.velocity").Eval(context))) < 1e-3
    np.testing.assert_array_equal(diagram.GetOutputPort("samples.stem_intact").Eval(context), np.ones(len(bunches)))


def test_the_stem_holds_the_bunchs_weight_pulls_when_stretched_and_never_pushes():
    diagram, plant, stems, bunches = hanging_world()
    root = diagram.CreateDefaultContext()

    def pull(k):
        """The force on bunch k; its torque is that of the force at the bunch's top."""
        tau = stems.pulls(stems.GetMyContextFromRoot(root))[1]
        start = bunches[k].floating_velocities_start_in_v()
        torque, f = tau[start:start + 3], tau[start + 3:start + 6]
        X = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(root), bunches[k])
        np.testing.assert_allclose(torque, np.cross(X.rotation() @ [0.0, 0.0, GRAPES.radius], f), atol=1e-12)
        bunch_dofs = np.concatenate([b.floating_velocities_start_in_v() + np.arange(6) for b in bunches])
        assert not np.any(np.delete(tau, bunch_dofs))  # nothing on any other body
        return f

    weight = GRAPES.mass * GRAVITY
    np.testing.assert_allclose(pull(0), [0.0, 0.0, weight], atol=1e-9)  # at its target: its weight, up
    moved(plant, root, bunches[0], [0.0, 0.0, -0.003])
    np.testing.assert_allclose(pull(0), [0.0, 0.0, weight + STEM.stiffness * 0.003], atol=1e-9)
    moved(plant, root, bunches[0], [0.0, 0.0, 0.01])  # lifted: the stem is slack
    np.testing.assert_allclose(pull(0), np.zeros(3), atol=1e-12)


def test_the_plant_is_given_the_pulls_of_the_last_step():
    diagram, plant, stems, bunches = hanging_world()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    force = stems.GetOutputPort("applied_generalized_force")
    simulator.Initialize()  # the pulls of the initial state: each bunch's weight
    stem_context = stems.GetMyContextFromRoot(root)
    np.testing.assert_array_equal(force.Eval(stem_context), stems.pulls(stem_context)[1])
    moved(plant, root, bunches[0], [0.0, 0.0, -0.003])  # stretched after the last step: not yet pulled harder
    start = bunches[0].floating_velocities_start_in_v() + 5
    assert force.Eval(stem_context)[start] == pytest.approx(GRAPES.mass * GRAVITY, abs=1e-9)
    stretched = stems.pulls(stem_context)[1]
    assert stretched[start] == pytest.approx(GRAPES.mass * GRAVITY + STEM.stiffness * 0.003, abs=1e-9)
    simulator.AdvanceTo(plant.time_step() / 2)  # one step: the pulls of the state it stepped from
    np.testing.assert_allclose(force.Eval(stem_context), stretched, rtol=0, atol=1e-12)


def test_a_pull_past_the_break_tension_breaks_the_stem_for_good_and_the_bunch_falls():
    diagram, plant, stems, bunches = hanging_world()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    stretch = (STEM.break_tension - GRAPES.mass * GRAVITY) / STEM.stiffness  # beyond the hanging stretch
    # 1 N above and below the break tension (the spring lifts either by 0.1 mm in a step).
    moved(plant, root, bunches[1], [0.0, 0.0, -(stretch + 1e-3)])
    moved(plant, root, bunches[2], [0.0, 0.0, -(stretch - 1e-3)])
    simulator.AdvanceTo(0.01)
    intact = diagram.GetOutputPort("samples.stem_intact").Eval(root)
    np.testing.assert_array_equal(intact, [1.0, 0.0, 1.0, 1.0, 1.0, 1.0])
    simulator.AdvanceTo(0.3)  # falling freely since its stem broke
    v = diagram.GetOutputPort("samples.velocity").Eval(root).reshape(-1, 3)
    assert v[1, 2] == pytest.approx(-GRAVITY * 0.3, abs=0.1)
    assert np.max(np.abs(np.delete(v, 1, axis=0))) < 0.1  # the others hang on
    moved(plant, root, bunches[1], [0.0, 0.0, 0.0])  # back where it hung: a broken stem stays broken
    simulator.AdvanceTo(0.4)
    assert diagram.GetOutputPort("samples.stem_intact").Eval(root)[1] == 0.0
    # A clone of the context carries the broken stem.
    clone = root.Clone()
    assert diagram.GetOutputPort("samples.stem_intact").Eval(clone)[1] == 0.0


def test_bad_bunches_are_refused():
    diagram, plant, stems, bunches = hanging_world()
    with pytest.raises(ValueError, match=r"bunches: expected one body per target \(6\), received 5"):
        GrapeStems(plant, bunches[:5], GRAPES, period=0.002)
    with pytest.raises(ValueError, match=r"bunches: expected the free body 'grape_0', received 'grape_1'"):
        GrapeStems(plant, bunches[1:] + bunches[:1], GRAPES, period=0.002)
