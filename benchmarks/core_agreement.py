"""The compiled kinematics core against the numpy core it replaced, on 100,000 poses.

The inputs are those of the reference fixture (``tests/kinematics/reference/
make_reference.py``), drawn ``--scale`` times as many (50: 100,000 poses, 25,000
whole-body q): uniform configurations, the five singular families, the
shoulder-wrist line along x_R and rigid poses mostly out of reach. The baseline tree
(``--baseline``, by default the last commit with the numpy core) is checked out with
``git worktree`` (as ``benchmarks/against.py`` does) and computes every output of the
fixture on them with its own code; this tree does the same; the two are compared
with the checks and limits of ``tests/kinematics/test_reference.py``.

    python benchmarks/core_agreement.py                  # about 3 min
    python benchmarks/core_agreement.py --scale 5 --json out.json
"""

import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _common import ROOT  # noqa: E402
from against import baseline_parser, baseline_tree, print_header, resolve_trees  # noqa: E402

DEFAULT_BASELINE = "63d9f8a"
REFERENCE = Path(ROOT) / "tests" / "kinematics" / "reference"

# Run in a tree: load the inputs, compute the fixture's outputs with that tree's code.
WORKER = textwrap.dedent("""
    import importlib.util, sys, time
    import numpy as np
    spec = importlib.util.spec_from_file_location("make_reference", "tests/kinematics/reference/make_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    with np.load(sys.argv[1]) as data:
        inputs = {k: data[k] for k in data.files}
    start = time.perf_counter()
    out = module.compute(inputs)
    print(f"{time.perf_counter() - start:.1f}")
    np.savez(sys.argv[2], **out)
""")


def _load(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def compute_in(root, python, inputs_file, out_file):
    result = subprocess.run([str(python), "-c", WORKER, str(inputs_file), str(out_file)], cwd=root,
                            capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"{root}: compute failed (exit {result.returncode}): {result.stderr[-2000:]}")
    with np.load(out_file) as data:
        return {k: data[k] for k in data.files}, float(result.stdout.strip().splitlines()[-1])


def worst_cases(reference, got, checks, count=5):
    """Lines naming the poses beyond a limit: what each tree returned there."""
    lines = []
    eps = np.finfo(float).eps
    ik = checks.angle_error(got["ik_q"], reference["ik_q"]).max(axis=(-1, -2))
    for i in np.argsort(-ik)[:count]:
        if ik[i] > checks.TOLERANCE:
            lines.append(f"ik_q pose {i}: {ik[i]:.3g} rad (valid branches {int(reference['ik_valid'][i].sum())}, "
                         f"c_mod {reference['ik_c_mod'][i].max():.3g})")
    c, ref = got["best_c_mod"], reference["best_c_mod"]
    allowance = checks.TOLERANCE + checks.GRAM_ROUNDING * eps / np.where(np.maximum(c, ref) > 0, np.maximum(c, ref),
                                                                          np.inf)
    ratio = np.abs(c - ref) / allowance
    for i in np.argsort(-ratio)[:count]:
        if ratio[i] > 1:
            lines.append(f"best_c_mod pose {i}: ours {c[i]:.15f} (branch {got['best_branch'][i]}, swivel "
                         f"{got['best_swivel'][i]:.9f}), baseline {ref[i]:.15f} (branch {reference['best_branch'][i]}, "
                         f"swivel {reference['best_swivel'][i]:.9f})")
    same = got["best_branch"] == reference["best_branch"]
    swivel = np.where(same, checks.angle_error(got["best_swivel"], reference["best_swivel"]), 0.0)
    over = np.flatnonzero(swivel > checks.BRACKET)
    if over.size:
        lines.append(f"best_swivel beyond {checks.BRACKET:g} rad on {over.size} poses, their c_mod differing by at "
                     f"most {np.abs(c - ref)[over].max():.3g}")
    return lines


def main(argv=None):
    parser = baseline_parser(__doc__, DEFAULT_BASELINE)
    parser.add_argument("--scale", type=int, default=50, help="times the fixture's 2,000 poses (50)")
    args = parser.parse_args(argv)
    if args.scale < 1:
        parser.error(f"--scale: expected a whole number >= 1, received {args.scale}")
    rev, head, dirty = resolve_trees(parser, args.baseline)
    generator = _load(REFERENCE / "make_reference.py", "make_reference")
    checks = _load(REFERENCE.parent / "test_reference.py", "test_reference")
    inputs = generator.make_inputs(args.scale)
    poses, whole = inputs["X"].shape[0], inputs["wb_q"].shape[0]
    info = print_header(rev, head, dirty, f"{poses:,} poses, {whole:,} whole-body q")
    began = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="agriq_agreement_") as tmp, baseline_tree(rev) as (folder, python):
        tmp = Path(tmp)
        np.savez(tmp / "inputs.npz", **inputs)
        reference, base_s = compute_in(folder, python, tmp / "inputs.npz", tmp / "baseline.npz")
        got, ours_s = compute_in(ROOT, sys.executable, tmp / "inputs.npz", tmp / "ours.npz")
    reference.update(inputs)
    errors = checks.agreement(reference, got)
    bad = checks.failures(errors)
    print(f"computed in {ours_s:.1f} s here, {base_s:.1f} s by the baseline ({time.perf_counter() - began:.0f} s "
          f"in all)\n")
    width = max(len(k) for k in errors)
    for name, value in errors.items():
        limit = checks.LIMITS.get(name)
        verdict = "" if limit is None else ("PASS" if value <= limit else "FAIL")
        shown = f"{value:.3g}" if limit is None or limit not in (0.0,) else f"{int(value)}"
        print(f"  {name:<{width}}  {shown:>10}  {'' if limit is None else f'limit {limit:g}':<14}  {verdict}")
    details = worst_cases(reference, got, checks)
    if details:
        print("\nthe poses beyond a limit:")
        for line in details:
            print(f"  {line}")
    print(f"\n{'all checks pass' if not bad else 'FAIL: ' + ', '.join(bad)}")
    if args.json:
        args.json.write_text(json.dumps({"commit": head, "baseline": rev, "machine": info, "poses": poses,
                                         "whole_body": whole, "errors": errors, "failures": bad,
                                         "seconds": {"ours": ours_s, "baseline": base_s}}, indent=1))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
