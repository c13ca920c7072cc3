"""Tests of the parameter file and its loader (agriq_drake.params)."""

import math

import pytest

from agriq_drake import params as mut


def text():
    return mut.default_parameter_file().read_text()


def test_shipped_file_loads_with_the_architecture_values():
    arm = mut.load_robot_parameters().arm
    assert arm.model == "j2s7s300"
    L = arm.lengths
    assert (L.D1, L.D2, L.D3, L.D4, L.D5, L.D6, L.D7, L.e2) == (0.2755, 0.205, 0.205, 0.2073, 0.1038, 0.1038, 0.16, 0.0098)
    lower, upper = arm.position_limits_rad()
    assert [math.degrees(x) for x in lower[1::2]] == pytest.approx([47, 30, 65])
    assert [math.degrees(x) for x in upper[1::2]] == pytest.approx([313, 330, 295])
    assert all(math.isinf(x) for x in lower[0::2])
    assert [math.degrees(x) for x in arm.speed_limits_rad_per_s()] == pytest.approx([36] * 4 + [48] * 3)
    assert [j.name for j in arm.joints] == [f"arm_joint_{i}" for i in range(1, 8)]


def test_misspelt_key_is_named():
    with pytest.raises(mut.ParameterError, match=r"parameters.arm.lengths: unknown key 'D8' \(expected one of \['D1'"):
        mut.load_robot_parameters(data=text().replace("D7:", "D8:"))


def test_missing_keys_are_named_at_every_level():
    with pytest.raises(mut.ParameterError, match=r"parameters.arm.lengths: missing key 'e2'"):
        mut.load_robot_parameters(data=text().replace("    e2: 0.0098", "    #"))
    with pytest.raises(mut.ParameterError, match=r"parameters.arm.joints\[1\]: missing key 'upper_deg'"):
        mut.load_robot_parameters(data=text().replace("      upper_deg: 313.0\n", ""))


@pytest.mark.parametrize("old, new, message", [
    ("D1: 0.2755", "D1: -0.2755", r"arm.lengths.D1: expected a finite length >= 0 m, received -0.2755"),
    ("upper_deg: 313.0", "upper_deg: 30.0", r"arm.joints\[1\] \(arm_joint_2\): expected 0 <= lower_deg < upper_deg"),
    ("upper_deg: 313.0", "upper_deg: null", r"expected both limits or neither"),
    ("speed_limit_deg_per_s: 48.0", "speed_limit_deg_per_s: 0.0", r"speed_limit_deg_per_s: expected a finite speed > 0"),
    ("  closed_rad: 1.34", "  closed_rad: -1.0", r"hand.closed_rad: expected a finite number > 0, received -1.0"),
    ("  speed_limit: 1.0   #", "  speed_limit: .nan   #", r"hand.speed_limit: expected a finite number > 0, received nan"),
    ("cells: [5, 1]", "cells: [5, 0]", r"container.cells: expected 2 whole numbers >= 1 \(cells along i and j\), "
                                        r"received \[5, 0\]"),
    ("cells: [5, 1]", "cells: [5]", r"container.cells: expected 2 whole numbers >= 1"),
    ("D1: 0.2755", "D1: short", r"^parameters.arm.lengths.D1: expected a number, received 'short'$"),
    ("cells: [5, 1]", "cells: 5", r"^parameters.container.cells: expected a list, received 5$"),
])
def test_bad_values_are_named(old, new, message):
    with pytest.raises(mut.ParameterError, match=message):
        mut.load_robot_parameters(data=text().replace(old, new, 1))


def test_wrong_joint_count_is_named():
    data = text()
    start = data.index("    - name: arm_joint_7")
    end = data.index("\n\n", start)
    with pytest.raises(mut.ParameterError, match=r"arm.joints: expected 7 joints, received 6"):
        mut.load_robot_parameters(data=data[:start] + data[end:])


def test_base_pitch_and_mount_values_load_and_are_checked():
    p = mut.load_robot_parameters()
    assert p.base.wheel_radius == 0.2032 and p.base.track_width == 0.845 and p.base.module_distance == 0.90
    assert p.pitch.hinge_position == [0.0, 0.0, 0.45] and p.mount.offset == [0.0, 0.0, 0.08]
    assert [math.degrees(x) for x in p.pitch.limits] == pytest.approx([-5.44, 33.0])
    for old, new, message in [
        ("track_width: 0.845", "track_width: .nan", r"base.track_width: expected a finite number > 0"),
        ("hinge_position: [0.0, 0.0, 0.45]", "hinge_position: [0.0, 0.45]", r"pitch.hinge_position: expected 3"),
        ("lower_deg: -5.44", "lower_deg: 40.0", r"pitch: expected -90 < lower_deg < upper_deg < 90"),
        ("articulation_limit_deg: 40.0", "articulation_limit_deg: 95.0", r"base.articulation_limit_deg: expected < 90"),
        ("  rate_limit: 0.1", "  rate_limt: 0.1", r"parameters.pitch: unknown key 'rate_limt' \(did you mean 'rate_limit'\?\)"),
    ]:
        with pytest.raises(mut.ParameterError, match=message):
            mut.load_robot_parameters(data=text().replace(old, new, 1))
