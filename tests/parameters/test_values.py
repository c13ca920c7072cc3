"""FrozenValue: a value Drake may share between state copies, because nothing can change it."""

import copy
import dataclasses

import numpy as np
import pytest

from agriq_drake.values import FrozenValue, freeze, sealed


@dataclasses.dataclass(frozen=True)
class Memory(FrozenValue):
    q: np.ndarray = None
    history: tuple = ()
    table: dict = dataclasses.field(default_factory=dict)
    name: str = ""


def test_its_arrays_lists_and_dicts_become_read_only_copies_and_the_callers_stay_as_they_were():
    q = np.arange(3.0)
    memory = Memory(q=q, history=[np.ones(2), (np.zeros(1),)], table={"a": np.ones(2), "b": [1, 2]})
    q[0] = 7.0  # the caller's array is its own
    assert memory.q[0] == 0.0 and q.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        memory.q[1] = 1.0
    assert isinstance(memory.history, tuple) and not memory.history[0].flags.writeable
    assert not memory.history[1][0].flags.writeable
    with pytest.raises(TypeError):
        memory.table["c"] = 1
    assert memory.table["b"] == (1, 2) and not memory.table["a"].flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        memory.name = "changed"


def test_a_copy_is_the_value_itself_and_an_array_already_read_only_is_not_copied_again():
    memory = Memory(q=np.arange(3.0))
    assert copy.copy(memory) is memory and copy.deepcopy(memory) is memory
    again = dataclasses.replace(memory, name="next")
    assert again.q is memory.q and again.name == "next"
    assert freeze(memory.q) is memory.q


def test_a_tuple_of_frozen_items_is_kept_and_one_mutable_item_makes_a_new_tuple():
    frozen = freeze(np.ones(2))
    kept = (1.0, "a", frozen, (frozen, None))
    assert freeze(kept) is kept
    mixed = (frozen, np.zeros(2), 3)
    again = freeze(mixed)
    assert again is not mixed and again[0] is frozen and again[2] == 3
    assert not again[1].flags.writeable and mixed[1].flags.writeable  # the caller's array is its own


def test_a_sealed_array_is_the_same_array_made_read_only_and_freeze_keeps_it():
    q = np.arange(3.0)
    assert sealed(q) is q and not q.flags.writeable
    assert Memory(q=q).q is q
    with pytest.raises(ValueError, match="read-only"):
        q[0] = 1.0


def test_a_subclass_that_is_not_frozen_is_refused():
    @dataclasses.dataclass
    class Loose(FrozenValue):
        x: int = 0

    with pytest.raises(TypeError, match=r"Loose: expected a @dataclasses.dataclass\(frozen=True\) subclass"):
        Loose()


def test_the_controllers_memories_are_frozen_values():
    from agriq_drake.planning.arm_moves import Activity
    from agriq_drake.planning.pick_sequence import State
    from agriq_drake.stations.lcm.receiver import ReceiverMemory

    for value in (State(stow=np.zeros(7)), Activity(goal=np.zeros(7)), ReceiverMemory(values={"q": np.zeros(7)})):
        assert isinstance(value, FrozenValue) and copy.deepcopy(value) is value
    with pytest.raises(ValueError, match="read-only"):
        State(stow=np.zeros(7)).stow[0] = 1.0


def test_replace_gives_what_dataclasses_replace_gives_freezing_only_the_changed_fields():
    memory = Memory(q=np.arange(3.0), history=(1, 2), name="a")
    history = [np.ones(2)]
    again = memory.replace(history=history, name="b")
    expected = dataclasses.replace(memory, history=history, name="b")
    assert np.array_equal(again.history[0], expected.history[0]) and (again.name, again.table) == ("b", expected.table)
    assert again.q is memory.q and memory.history == (1, 2) and memory.name == "a"
    assert isinstance(again.history, tuple) and not again.history[0].flags.writeable
    assert history[0].flags.writeable  # the caller's array is its own
    with pytest.raises(TypeError, match="expected a field name"):
        memory.replace(nmae="c")
    with pytest.raises(dataclasses.FrozenInstanceError):
        again.name = "changed"


@dataclasses.dataclass(frozen=True)
class Defaulted(FrozenValue):
    q: np.ndarray = None

    def __post_init__(self):
        if self.q is None:
            object.__setattr__(self, "q", np.zeros(2))
        super().__post_init__()


def test_replace_runs_a_subclass_own_post_init():
    assert np.array_equal(Defaulted(q=np.ones(2)).replace(q=None).q, np.zeros(2))
