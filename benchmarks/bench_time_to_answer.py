"""Time to an answer: process CPU seconds to a threshold within +-10 % (95 %), per model, with
and without the levers, measured in the same run (issue 13).

Run by hand: ``.venv/bin/python benchmarks/bench_time_to_answer.py [--quick] [--json]
[--models vertex potts]`` (or ``foam bench time_to_answer``). Each model's search is
``foam threshold <scene> --model <m> --workers 1 --set compare.relative_precision=0.1`` run
twice as a child process, on the ``default`` scene (``quick`` with ``--quick``):

``without``
    the levers off: ``--no-cache``, ``compare.early_stop = "off"`` (every run its full
    window), ``$FOAMFLOW_RELAXED_REUSE=0`` (every run relaxes its own foam,
    :mod:`compare.relaxed`), and for the vertex model the paper's explicit gas step
    (``effects.pressure.scheme = "explicit"``);
``with``
    the scene as it is (its defaults: ``compare.early_stop``, ``effects.pressure.scheme``) and a
    fresh, empty run cache (the relaxed states are shared through it; nothing is read back
    from an earlier command).

The cost of a search is the CPU time (user + sys) of the command and every process it waited
for (``os.wait4``, per child), not its wall time: the machine's other tenants slow the wall
clock, not the CPU seconds of a search. The searches run at once (``--parallel``, default all
four), which shortens the wall time on a shared machine; two of them time-sharing a core may
cost each a few per cent more CPU (caches), on both sides of the ratio. Numba's disk cache is
warmed first (one ``quick`` run per model, outside the timings), as for the README's figures.
With one worker the runs are done in the command's own process, so the kept worker pool
(compare/worker_pool.py) plays no part here.

For each model the two searches are compared run by run (the same v0 and seed): a run whose
verdict differs is a flip; ``same_path`` says both searches ran the same (v0, seed) list, so the
levers changed no decision of the search; and whether the levers' threshold lies inside the
95 % interval of the search without them. A flip in a run the levers stopped early is the
early-stop rule's error, against the full-length run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRECISION = 0.1
# What the levers are, per model, as `foam threshold` arguments and environment.
WITHOUT = {
    "vertex": ["--set", "compare.early_stop=off", "--set", "effects.pressure.scheme=explicit"],
    "potts": ["--set", "compare.early_stop=off"],
}


def warm_up(model: str) -> None:
    """One quick run in a child process, so that numba's disk cache holds every kernel."""
    code = f"from compare import api; api.run('quick', {model!r}, [])"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, env=_env({}))


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    env.update(extra)
    return env


def search_command(scene: str, model: str, levers: bool, work: Path) -> tuple[list, dict, Path]:
    """``foam threshold`` for one search: the command, its environment and its output folder."""
    out = work / f"{model}-{'with' if levers else 'without'}"
    command = [sys.executable, "-m", "compare.cli", "threshold", scene, "--model", model]
    command += ["--workers", "1", "--quiet", "--out", str(out)]
    command += ["--set", f"compare.relative_precision={PRECISION!r}"]
    if levers:
        command += ["--cache-dir", str(work / f"cache-{model}")]
        extra = {}
    else:
        command += ["--no-cache", *WITHOUT[model]]
        extra = {"FOAMFLOW_RELAXED_REUSE": "0"}
    return command, _env(extra), out


def run_searches(jobs: list[tuple[str, str, bool]], work: Path, parallel: int) -> dict:
    """Every search as a child process, at most ``parallel`` at a time; each one's CPU seconds
    (user + sys of the child and what it waited for, from ``os.wait4``: exact per child even
    when they overlap), wall seconds and threshold.json, by (model, levers)."""
    pending = list(jobs)
    running: dict[int, tuple] = {}
    found = {}
    while pending or running:
        while pending and len(running) < parallel:
            scene, model, levers = pending.pop(0)
            command, env, out = search_command(scene, model, levers, work)
            child = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
            running[child.pid] = (child, model, levers, command, out, time.perf_counter())
        pid, status, usage = os.wait4(-1, 0)
        if pid not in running:
            continue
        child, model, levers, command, out, start = running.pop(pid)
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode:
            raise RuntimeError(f"{' '.join(command)} failed with status {child.returncode}")
        found[model, levers] = {
            "cpu_s": usage.ru_utime + usage.ru_stime,
            "wall_s": time.perf_counter() - start,
            "command": " ".join(command[1:]),
            "data": json.loads((out / "threshold.json").read_text()),
        }
    return found


def _summary(found: dict) -> dict:
    data = found["data"]
    runs = data["runs"]
    return {
        "cpu_s": found["cpu_s"],
        "wall_s": found["wall_s"],
        "v_threshold": data["v_threshold"],
        "interval_95": data["interval_95"],
        "relative_uncertainty": data["relative_uncertainty"],
        "measured": data["measured"],
        "converged": data["converged"],
        "reason": data["reason"],
        "runs": len(runs),
        "stopped_early": sum(r.get("stopped_early_at") is not None for r in runs),
        "stopped_early_rules": sorted(
            {r.get("stopped_early_rule") for r in runs if r.get("stopped_early_at") is not None}
        ),
        "command": found["command"],
    }


def compare_searches(without: dict, with_: dict) -> dict:
    """The two searches run by run: flips, the same path, the threshold in the interval."""
    base = {(r["v0"], r["seed"]): r for r in without["data"]["runs"]}
    fast = {(r["v0"], r["seed"]): r for r in with_["data"]["runs"]}
    common = sorted(set(base) & set(fast))
    flips = [k for k in common if base[k]["verdict"] != fast[k]["verdict"]]
    stopped = [k for k in common if fast[k].get("stopped_early_at") is not None]
    lo, hi = without["data"]["interval_95"]
    v_th = with_["data"]["v_threshold"]
    inside = bool(without["data"]["measured"] and with_["data"]["measured"] and lo <= v_th <= hi)
    return {
        "runs_compared": len(common),
        "same_path": [(r["v0"], r["seed"]) for r in without["data"]["runs"]]
        == [(r["v0"], r["seed"]) for r in with_["data"]["runs"]],
        "verdict_flips": len(flips),
        "stopped_early_compared": len(stopped),
        "stopped_early_flips": len([k for k in stopped if k in flips]),
        "same_threshold": without["data"]["v_threshold"] == v_th,
        "threshold_inside_interval_without": inside,
    }


def measure(scene: str, found: dict, model: str) -> dict:
    without, with_ = found[model, False], found[model, True]
    return {
        "scene": scene,
        "precision": PRECISION,
        "without_levers": _summary(without),
        "with_levers": _summary(with_),
        "cpu_ratio": without["cpu_s"] / with_["cpu_s"],
        **compare_searches(without, with_),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the quick scene, not default")
    parser.add_argument("--models", nargs="+", default=["vertex", "potts"])
    parser.add_argument(
        "--parallel",
        type=int,
        default=4,
        help="searches run at once (default 4: all; CPU seconds are per search either way)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="one JSON object on stdout, the table on stderr (foam bench --json)",
    )
    args = parser.parse_args()
    table = sys.stderr if args.json else sys.stdout
    scene = "quick" if args.quick else "default"
    print(f"load average {os.getloadavg()[0]:.1f} at the start", file=table)
    for model in args.models:
        warm_up(model)
    rows = {}
    print(
        "model    scene     without [CPU s]  with [CPU s]  ratio  runs   stopped  flips  "
        "v_th without / with",
        file=table,
    )
    # The long searches (without the levers) first, so that the last to finish is not alone.
    jobs = [(scene, m, levers) for levers in (False, True) for m in args.models]
    with tempfile.TemporaryDirectory(prefix="foam-tta-") as folder:
        found = run_searches(jobs, Path(folder), args.parallel)
    for model in args.models:
        row = measure(scene, found, model)
        rows[model] = row
        a, b = row["without_levers"], row["with_levers"]
        print(
            f"{model:8s} {scene:8s}  {a['cpu_s']:15.1f}  {b['cpu_s']:12.1f}  "
            f"{row['cpu_ratio']:5.2f}  {a['runs']:2d}/{b['runs']:<2d}  {b['stopped_early']:7d}"
            f"  {row['verdict_flips']:5d}  {a['v_threshold']:.5g} / {b['v_threshold']:.5g}",
            file=table,
            flush=True,
        )
    print(f"load average {os.getloadavg()[0]:.1f} at the end", file=table)
    if args.json:
        json.dump({"time_to_answer": rows}, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
