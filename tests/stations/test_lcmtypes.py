"""The committed Python of agriq_drake/lcmtypes is what lcm-gen makes of the .lcm sources,
and every type survives an encode/decode round trip."""

import importlib.resources
import math
import shutil
import subprocess
import sys
from pathlib import Path

import lcm
import pytest

import agriq_drake.lcmtypes as mut
from agriq_drake.lcmtypes import (
    lcmt_agriq_base_command,
    lcmt_agriq_base_setpoint,
    lcmt_agriq_base_status,
    lcmt_agriq_estop,
    lcmt_agriq_perception_request,
    lcmt_agriq_target,
)

LCMTYPES = Path(mut.__file__).parent
REGENERATE = "lcm-gen -p --ppath agriq_drake/lcmtypes agriq_drake/lcmtypes/*.lcm (in a fresh agriq_drake/lcmtypes/agriq)"


def lcm_gen():
    """The lcm-gen of the installed lcm package (its wheel ships the binary next to
    the package), else the one on PATH."""
    candidates = [Path(lcm.__file__).resolve().parent.parent / "bin" / "lcm-gen",
                  Path(sys.executable).parent / "lcm-gen"]
    found = shutil.which("lcm-gen")
    candidates += [Path(found)] if found else []
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate)
    pytest.fail("lcm-gen not found: it comes with the lcm package, a dependency of agriq_drake")


def test_generated_python_is_what_lcm_gen_makes_of_the_sources(tmp_path):
    sources = sorted(LCMTYPES.glob("*.lcm"))
    assert [s.stem for s in sources] == ["lcmt_agriq_base_command", "lcmt_agriq_base_setpoint",
                                         "lcmt_agriq_base_status", "lcmt_agriq_estop", "lcmt_agriq_perception_request",
                                         "lcmt_agriq_target"]
    subprocess.run([lcm_gen(), "-p", "--ppath", str(tmp_path), *map(str, sources)], check=True,
                   capture_output=True)
    generated = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.py"))
    committed = sorted(p.relative_to(LCMTYPES) for p in (LCMTYPES / "agriq").rglob("*.py"))
    assert generated == committed, f"the generated files differ from the committed ones; regenerate: {REGENERATE}"
    for name in generated:
        assert (tmp_path / name).read_bytes() == (LCMTYPES / name).read_bytes(), (
            f"{name} is not what lcm-gen makes of the .lcm sources; regenerate: {REGENERATE}")


def test_the_lcm_sources_are_installed_as_package_data():
    names = {entry.name for entry in importlib.resources.files("agriq_drake.lcmtypes").iterdir()}
    assert {"lcmt_agriq_base_command.lcm", "lcmt_agriq_base_status.lcm", "lcmt_agriq_target.lcm",
            "lcmt_agriq_base_setpoint.lcm", "lcmt_agriq_perception_request.lcm"} <= names


def filled(message_type, **fields):
    message = message_type()
    for name, value in fields.items():
        setattr(message, name, value)
    return message


EXAMPLES = [
    filled(lcmt_agriq_base_command, utime=1_700_000_000_000_000, left_wheel_velocity=-1.5,
           right_wheel_velocity=6.32, pitch_rate=-0.1),
    filled(lcmt_agriq_base_status, utime=10_000, left_wheel_angle=123.25, right_wheel_angle=-4.5,
           left_wheel_velocity=0.25, right_wheel_velocity=-0.125, articulation_angle=math.radians(-40.0),
           pitch_angle=math.radians(33.0)),
    filled(lcmt_agriq_target, utime=42, target_id=3, frame_name="arm_base", position=(0.5, -0.25, 0.75),
           quaternion=(0.5, 0.5, -0.5, 0.5)),
    filled(lcmt_agriq_base_setpoint, utime=7, pitch_ref=0.3, roll_ref=0.0, advance_ref=-1.25),
    filled(lcmt_agriq_perception_request, utime=8, request=3),
    filled(lcmt_agriq_estop, utime=9, command=1),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_encode_decode_round_trip(message):
    data = message.encode()
    assert data[:8] == type(message)._get_packed_fingerprint()
    decoded = type(message).decode(data)
    for slot in message.__slots__:
        sent, received = getattr(message, slot), getattr(decoded, slot)
        assert (list(received) if isinstance(sent, (list, tuple)) else received) == (
            list(sent) if isinstance(sent, (list, tuple)) else sent), slot
    assert decoded.encode() == data


def test_the_types_have_distinct_fingerprints():
    fingerprints = {type(m)._get_packed_fingerprint() for m in EXAMPLES}
    assert len(fingerprints) == len(EXAMPLES)


def test_channel_names_are_unique():
    channels = [getattr(mut, name) for name in mut.__all__ if name.isupper() and name != "LCM_PERIOD"]
    assert len(channels) == 8 and len(set(channels)) == 8
    assert mut.LCM_PERIOD == 0.01
