"""value_or: an optional input's value in one read, its default when the input has no value."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from agriq_drake.systems.port_reads import value_or


class Reader(LeafSystem):
    def __init__(self):
        super().__init__()
        self.u = self.DeclareVectorInputPort("u", 2)


class Source(LeafSystem):
    def __init__(self, calc):
        super().__init__()
        self.DeclareVectorOutputPort("y", 2, calc)


def connected(calc):
    builder = DiagramBuilder()
    source, reader = builder.AddSystem(Source(calc)), builder.AddSystem(Reader())
    builder.Connect(source.get_output_port(), reader.u)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return reader, reader.GetMyContextFromRoot(context)


def test_an_input_with_no_value_reads_as_the_default():
    reader = Reader()
    context = reader.CreateDefaultContext()
    default = np.array([7.0, 8.0])
    assert value_or(reader.u, context, default) is default
    assert value_or(reader.u, context) is None


def test_a_fixed_or_connected_input_reads_its_value():
    reader = Reader()
    context = reader.CreateDefaultContext()
    reader.u.FixValue(context, [1.0, 2.0])
    assert value_or(reader.u, context, np.zeros(2)).tolist() == [1.0, 2.0]
    reader, context = connected(lambda c, o: o.SetFromVector([3.0, 4.0]))
    assert value_or(reader.u, context).tolist() == [3.0, 4.0]


def test_an_upstream_error_is_raised_not_taken_for_no_value():
    def broken(context, output):
        raise RuntimeError("the upstream calc failed")

    reader, context = connected(broken)
    with pytest.raises(RuntimeError, match="the upstream calc failed"):
        value_or(reader.u, context, np.zeros(2))
