"""``python -m agriq_drake.description``: write (or ``--check``) the generated models."""

import argparse
import sys
from pathlib import Path

from agriq_drake.description.arm import arm_sdf
from agriq_drake.description.plant import arm_sdf_path, robot_sdf_path
from agriq_drake.description.robot import robot_sdf

def generated_files(robot_params):
    """(path, text) of every file this module writes, for ``main``."""
    return [(arm_sdf_path(), arm_sdf(robot_params)), (robot_sdf_path(), robot_sdf(robot_params))]


def write_or_check(outputs, check, regenerate_command):
    """Write each (path, text), or with ``check`` only report stale ones; exit code."""
    stale = 0
    for output, text in outputs:
        output = Path(output)
        if check:
            current = output.read_text() if output.exists() else None
            if current != text:
                print(f"{output} is stale: run {regenerate_command}", file=sys.stderr)
                stale += 1
            else:
                print(f"{output} is up to date")
        else:
            output.write_text(text)
            print(f"wrote {output}")
    return 1 if stale else 0


def main(argv=None) -> int:
    from agriq_drake.params import load_robot_parameters

    parser = argparse.ArgumentParser(
        prog="python -m agriq_drake.description",
        description="Regenerate models/jaco2_arm.sdf and models/agriq.sdf from the parameter file.")
    parser.add_argument("--parameters", type=Path, default=None,
                        help="parameter file (default: the shipped models/agriq_parameters.yaml)")
    parser.add_argument("--output", type=Path, default=None,
                        help="write (or check) only the arm model, to this file")
    parser.add_argument("--robot-output", type=Path, default=None,
                        help="write (or check) only the whole robot, to this file")
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if an output file differs from what would be written")
    args = parser.parse_args(argv)
    params = load_robot_parameters(args.parameters)
    if args.output is None and args.robot_output is None:
        outputs = generated_files(params)
    else:
        outputs = []
        if args.output is not None:
            outputs.append((args.output, arm_sdf(params)))
        if args.robot_output is not None:
            outputs.append((args.robot_output, robot_sdf(params)))
    return write_or_check(outputs, args.check, "python -m agriq_drake.description")

