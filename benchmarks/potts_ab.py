"""A/B of the Potts kernel against a commit: the 1024^2 order-2 MCS (issue 13's figure).

Run from the repository root::

    .venv/bin/python benchmarks/potts_ab.py --commit 3a78983            # CPU ms per MCS
    .venv/bin/python benchmarks/potts_ab.py --commit 3a78983 --valgrind # instructions per MCS

Two measures of the same configuration as ``potts_limits`` (1024^2 brick foam of 100-pixel
bubbles, neighbour order 2, 256^2 tiles, boundary + area + drive, connectivity on, T = 1):

* process CPU time per MCS, best of ``--rounds`` interleaved chunks of each kernel (on a
  shared machine the best chunk is the least disturbed; the interleaving puts the two kernels'
  chunks close in time), and the median over the rounds of the ratio of the two kernels' chunks
  of the same round (the same MCS of the chain: the cost per MCS grows by ~15 % over the first
  10 MCS as the brick boundaries roughen, which a best-of ratio mixes up with the kernels);
* instructions per MCS under ``valgrind --tool=callgrind``, repeatable whatever the load: two
  child processes per kernel run the same set-up and warm-up, one of them ``--mcs`` more MCS;
  the difference of their totals is the instructions of those MCS. Instructions are not
  cycles (a division or a mispredicted branch is one instruction): the CPU time is the figure,
  the count the repeatable cross-check.

The kernel of ``--commit`` is extracted with ``git archive`` into a folder kept between runs
(its numba cache too, so that valgrind's children load compiled code instead of compiling).
"""

from __future__ import annotations

import argparse
import importlib
import io
import json
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


def package_of(commit: str | None):
    """``potts`` of this tree (None) or of ``commit``, imported as ``potts_<commit>``."""
    if commit is None:
        import potts

        return potts
    name = f"potts_{commit}"
    folder = Path(tempfile.gettempdir()) / f"potts_ab_{commit}"
    if not (folder / name).is_dir():
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", commit, "potts"],
            capture_output=True,
            check=True,
        ).stdout
        folder.mkdir(exist_ok=True)
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(folder, filter="data")
        (folder / "potts").rename(folder / name)
    sys.path.insert(0, str(folder))
    return importlib.import_module(name)


def build(package, size=1024, order=2, tile_size=256, warm_mcs=0.0):
    """The potts_limits configuration on ``package``, after the same warm-up, and its rng."""
    from potts_limits import brick_foam

    lattice = package.lattice.Lattice(size, size, order, tile_size)
    state = package.state.PottsState.from_labels(brick_foam(size), lattice)
    target = state.area.astype(float)
    terms = package.terms
    sweep = package.sweep.Sweep(
        lattice,
        [
            terms.BoundaryEnergy(lattice, 1.0),
            terms.AreaConstraint(target, 1.0),
            terms.CentreOfMassDrive(target, 0.05, size),
        ],
        1.0,
    )
    rng = np.random.default_rng(1)
    sweep.run(state, rng, 20_000 / state.n_boundary)
    if warm_mcs > 0:
        sweep.run(state, rng, warm_mcs)
    return sweep, state, rng


def child(commit: str | None, warm_mcs: float, mcs: float) -> None:
    sweep, state, rng = build(package_of(commit), warm_mcs=warm_mcs)
    if mcs > 0:
        attempts, copies = sweep.run(state, rng, mcs)
        print(json.dumps({"attempts": attempts, "copies": copies}))


def instructions(commit: str | None, warm_mcs: float, mcs: float) -> int:
    """Instructions of ``mcs`` MCS under callgrind: the difference of two children's totals."""
    totals = []
    for run_mcs in (0.0, mcs):
        command = [
            "valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null",
            sys.executable, __file__, "--child", "--warm", str(warm_mcs), "--mcs", str(run_mcs),
        ] + ([] if commit is None else ["--commit", commit])  # fmt: skip
        # valgrind shows the program a CPU of its own: with the host's name and features
        # spelled out, numba's cache key is the host's, and the children load the kernels
        # compiled outside valgrind (compiled for the host) instead of compiling again.
        import llvmlite.binding as llvm
        from numba.core.codegen import get_host_cpu_features

        env = dict(
            os.environ,
            PYTHONHASHSEED="0",
            NUMBA_CPU_NAME=llvm.get_host_cpu_name(),
            NUMBA_CPU_FEATURES=get_host_cpu_features(),
        )
        result = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
        match = re.search(r"Collected : (\d+)", result.stderr)
        totals.append(int(match.group(1)))
    return totals[1] - totals[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", help="the kernel to compare with (default: none)")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--chunk", type=float, default=1.0, help="MCS per timed chunk")
    parser.add_argument("--valgrind", action="store_true", help="instructions per MCS instead")
    parser.add_argument("--warm", type=float, default=1.0, help="MCS before the measure")
    parser.add_argument("--mcs", type=float, default=1.0, help="MCS counted under valgrind")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.commit, args.warm, args.mcs)
        return
    kernels = {"this tree": None} | ({args.commit: args.commit} if args.commit else {})
    out: dict = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    out["load_average_start"] = list(os.getloadavg())
    if args.valgrind:
        for name, commit in kernels.items():
            child(commit, 0.0, 0.0)  # compile (and cache) outside valgrind
            out[name] = {
                "instructions_per_mcs": instructions(commit, args.warm, args.mcs) / args.mcs
            }
    else:
        runs = {
            name: build(package_of(commit), warm_mcs=args.warm) for name, commit in kernels.items()
        }
        seconds = {name: [] for name in runs}
        for _ in range(args.rounds):
            for name, (sweep, state, rng) in runs.items():
                start = time.process_time()
                sweep.run(state, rng, args.chunk)
                seconds[name].append((time.process_time() - start) / args.chunk)
        for name in runs:
            out[name] = {"cpu_ms_per_mcs": min(seconds[name]) * 1e3}
        if args.commit:
            # Chunk k of both kernels runs the same MCS of the same chain (when the change keeps
            # it) moments apart: their ratio compares like with like as B grows with the
            # boundaries' roughness, and the median is robust to a chunk another tenant slowed.
            paired = np.array(seconds[args.commit]) / np.array(seconds["this tree"])
            out["paired_ratio_median"] = float(np.median(paired))
            out["paired_ratio_quartiles"] = [float(q) for q in np.percentile(paired, [25, 75])]
    out["load_average_end"] = list(os.getloadavg())
    if args.commit:
        key = "instructions_per_mcs" if args.valgrind else "cpu_ms_per_mcs"
        out["ratio_before_over_after"] = out[args.commit][key] / out["this tree"][key]
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
