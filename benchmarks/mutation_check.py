"""Mutation check: do the model-level tests fail when the physics is deliberately broken?

Run from the repository root::

    .venv/bin/python benchmarks/mutation_check.py                 # all five bugs, then a table
    .venv/bin/python benchmarks/mutation_check.py tension_sign    # some of them
    .venv/bin/python benchmarks/mutation_check.py --list          # the bugs and the tests

Each bug is applied in a fresh ``pytest`` subprocess, one at a time, by monkeypatching the
package at interpreter start-up (a ``sitecustomize`` module in a temporary folder put first on
``PYTHONPATH``, switched on by ``FOAMFLOW_MUTATION``), so it also reaches the worker processes a
sweep spawns. No source file is edited: the working tree is never left mutated, whatever
happens to the run. First the same tests run unmutated and must pass, otherwise a failure would
prove nothing. A bug is *caught* when at least one test fails (an error or a time-out counts);
each mutated run stops at its first failure (``-x``), so the table names that test.

The bugs, each a plausible slip in one line:

- ``tension_sign``: the film line tension enters the forces with the wrong sign (films push);
- ``friction_exponent``: the plate friction uses 1/exponent (v ~ F^(2/3) instead of F^(3/2));
- ``t1_length_ratio``: a T1's new film gets epsilon / ratio instead of epsilon x ratio;
- ``area_stiffness``: the Potts area constraint's lambda is 20 % too large;
- ``drive``: the Potts flux feedback steers the foam to 1.2 v0 instead of v0.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# The model-level tests every mutation runs against (about 75 s of CPU unmutated), the smallest
# first: a broken model can be slow (a relaxation that never converges runs its 200 000 steps).
TESTS = [
    "tests/vertex/test_relax.py",
    "tests/vertex/test_flow.py",
    "tests/vertex/test_threshold_validation.py",
    "tests/potts/test_physics.py",
    "tests/potts/test_flow.py",
    "tests/compare/test_velocity_laws.py::test_vertex_velocities_fit_the_paper_law_at_d_over_d_3",
]

BUGS = {
    "tension_sign": "line tension with the wrong sign",
    "friction_exponent": "plate friction exponent inverted",
    "t1_length_ratio": "T1 new film epsilon / ratio",
    "area_stiffness": "Potts area stiffness x 1.2",
    "drive": "Potts flux target x 1.2",
}

# Applied at start-up of every Python process of the run (the parent pytest and its workers).
SITECUSTOMIZE = """
import os

_BUG = os.environ.get("FOAMFLOW_MUTATION", "")


def _apply(bug):
    import dataclasses

    if bug == "tension_sign":
        from vertex.forces import LineTension

        checked = LineTension.__post_init__

        def post_init(self):
            checked(self)
            object.__setattr__(self, "line_tension", -self.line_tension)

        LineTension.__post_init__ = post_init
    elif bug == "friction_exponent":
        from vertex.friction import PlateFriction

        checked = PlateFriction.__post_init__

        def post_init(self):
            checked(self)
            object.__setattr__(self, "exponent", 1.0 / self.exponent)

        PlateFriction.__post_init__ = post_init
    elif bug == "t1_length_ratio":
        from vertex.integrate import T1Settings

        T1Settings.new_length = property(lambda self: self.epsilon / self.new_length_ratio)
    elif bug == "area_stiffness":
        from potts.terms import AreaConstraint

        original = AreaConstraint.__init__

        def init(self, target_area, stiffness=1.0, free_label=None):
            original(self, target_area, 1.2 * stiffness, free_label)

        AreaConstraint.__init__ = init
    elif bug == "drive":
        from potts.model import PottsModel

        original = PottsModel.__init__

        def init(self, labels, parameters, *args, **kwargs):
            if parameters.flow_velocity is not None:
                parameters = dataclasses.replace(
                    parameters, flow_velocity=1.2 * parameters.flow_velocity
                )
            original(self, labels, parameters, *args, **kwargs)

        PottsModel.__init__ = init
    elif bug:
        raise SystemExit(f"FOAMFLOW_MUTATION = {bug!r} is not a known bug")


_apply(_BUG)
"""


def run_tests(bug: str, tests: list[str], timeout: float) -> dict:
    """Run ``tests`` in a subprocess with ``bug`` applied ("" for none); failures and times."""
    with tempfile.TemporaryDirectory(prefix="foamflow-mutation-") as folder:
        Path(folder, "sitecustomize.py").write_text(SITECUSTOMIZE)
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            [folder, str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]
        )
        env["FOAMFLOW_MUTATION"] = bug
        # -x: one failing test is enough to catch a bug, and a broken model can be slow.
        command = [sys.executable, "-m", "pytest", "-q", "-x", "-rfE", "-p", "no:cacheprovider"]
        if not bug:
            command.remove("-x")
        start_wall, start_cpu = time.time(), _children_cpu()
        try:
            done = subprocess.run(
                command + tests,
                cwd=ROOT,
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout,
            )
            output, status = done.stdout + done.stderr, done.returncode
        except subprocess.TimeoutExpired as expired:
            output = (expired.stdout or b"").decode(errors="replace") + "\n(timed out)"
            status = "timeout"
    failed = sorted(set(re.findall(r"^(?:FAILED|ERROR) (\S+)", output, flags=re.M)))
    summary = re.findall(r"^=*\s*(\d+ (?:passed|failed).*?)\s*=*$", output, flags=re.M)
    return {
        "bug": bug,
        "status": status,
        "failed": failed,
        "summary": summary[-1] if summary else output.strip().splitlines()[-1:],
        "wall": time.time() - start_wall,
        "cpu": _children_cpu() - start_cpu,
        "output": output,
    }


def _children_cpu() -> float:
    usage = os.times()
    return usage.children_user + usage.children_system


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("bugs", nargs="*", help=f"a subset of {', '.join(BUGS)}")
    parser.add_argument("--list", action="store_true", help="list the bugs and tests, then stop")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per run")
    parser.add_argument("--skip-baseline", action="store_true", help="do not run unmutated")
    args = parser.parse_args(argv)
    unknown = [bug for bug in args.bugs if bug not in BUGS]
    if unknown:
        parser.error(f"unknown bug(s) {unknown}: choose from {', '.join(BUGS)}")
    if args.list:
        print("bugs:", *(f"  {name}: {text}" for name, text in BUGS.items()), sep="\n")
        print("tests:", *(f"  {test}" for test in TESTS), sep="\n")
        return 0
    if not args.skip_baseline:
        baseline = run_tests("", TESTS, args.timeout)
        print(f"unmutated: {baseline['summary']} ({baseline['cpu']:.0f} s CPU)", flush=True)
        if baseline["status"] != 0:
            print(baseline["output"][-3000:])
            print("the unmutated tests fail: a mutation check would prove nothing")
            return 1
    rows = []
    for bug in args.bugs or list(BUGS):
        result = run_tests(bug, TESTS, args.timeout)
        caught = result["status"] != 0
        rows.append((bug, result))
        print(
            f"{bug}: {'caught' if caught else 'NOT caught'}: {result['summary']} "
            f"({result['cpu']:.0f} s CPU)",
            flush=True,
        )
    print("\n| bug | caught | first failing test | CPU s |\n|---|---|---|---|")
    for bug, result in rows:
        names = ", ".join(f"`{name.split('::')[-1]}`" for name in result["failed"])
        if result["status"] == "timeout":
            names = f"timed out after {args.timeout:.0f} s; {names}"
        verdict = "yes" if result["status"] != 0 else "**no**"
        print(f"| {BUGS[bug]} | {verdict} | {names or '-'} | {result['cpu']:.0f} |")
    return 0 if all(result["status"] != 0 for _, result in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
