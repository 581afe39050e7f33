"""Time to an answer: process CPU seconds to a threshold within +-10 % (95 %), per model, with
and without the levers, measured in the same run (issue 13).

Run by hand: ``.venv/bin/python benchmarks/bench_time_to_answer.py [--quick] [--json]
[--models vertex potts] [--parallel N]``, or through ``foam bench``: ``foam bench --json`` (the
full run) includes it on the ``default`` scene; ``foam bench --quick`` leaves it out (it is the
one benchmark that takes minutes even on the quick scene) unless it is named:
``foam bench --json --quick time_to_answer`` runs it on the ``quick`` scene. Each model's
search is ``foam threshold <scene> --model <m> --workers 1 --set compare.relative_precision=0.1``
as a child process, run as:

``without``
    the levers off: ``--no-cache``, ``compare.early_stop = "off"`` (every run its full
    window), ``$FOAMFLOW_RELAXED_REUSE=0`` (every run relaxes its own foam,
    :mod:`compare.relaxed`), and for the vertex model the paper's explicit gas step
    (``effects.pressure.scheme = "explicit"``);
``with``
    the scene as it is (its defaults: ``compare.early_stop``, ``effects.pressure.scheme``) and a
    fresh, empty run cache (the relaxed states are shared through it and the process's memory;
    nothing is read back from an earlier command);
``with_both``
    ``with`` and ``compare.early_stop = "both"``: settled plug runs stop too (opt-in; the
    flips below are its error rate);
``with_implicit`` (vertex only)
    ``with`` and ``effects.pressure.scheme = "implicit"``: the implicit gas step is an option
    of the scene, not its default; this search says what it would add.

The cost of a search is the CPU time (user + sys) of the command and every process it waited
for (``os.wait4``, per child), not its wall time: the machine's other tenants slow the wall
clock, not the CPU seconds of a search. ``--parallel`` searches run at once (default: the
machine's cores); two of them time-sharing a core may cost each a few per cent more CPU
(caches), on both sides of the ratio. Numba's disk cache is warmed first (a short run of the
measured scene per model and gas scheme, outside the timings), as for the README's figures.
With one worker the runs are done in the command's own process, so the kept worker pool
(compare/worker_pool.py) plays no part here.

Each search with levers is compared with "without" run by run (the same v0 and seed): a run
whose verdict differs is a flip; ``same_path`` says both searches ran the same (v0, seed) list,
so the levers changed no decision of the search; and whether the levers' threshold lies inside
the 95 % interval of the search without them. A flip in a run the levers stopped early is the
early-stop rule's error against the full-length run (``stopped_early_flips`` of
``stopped_early_compared``, and by rule).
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
# The search without the levers, per model, as `foam threshold` arguments (with --no-cache and
# $FOAMFLOW_RELAXED_REUSE=0): every run its full window, the vertex model's explicit gas step
# (the paper's; the scene's default at the time of writing, so a no-op unless that changes).
WITHOUT = {
    "vertex": ["--set", "compare.early_stop=off", "--set", "effects.pressure.scheme=explicit"],
    "potts": ["--set", "compare.early_stop=off"],
}
# Searches beyond "without" and "with" (the scene's defaults): the vertex model's implicit gas,
# an option of the scene, measured so that its share of the time to an answer is known.
# And "both" early-stop rules (the plug rule is opt-in: its error rate is what is measured).
EXTRA = {
    "vertex": {
        "with_both": ["--set", "compare.early_stop=both"],
        "with_implicit": ["--set", "effects.pressure.scheme=implicit"],
    },
    "potts": {"with_both": ["--set", "compare.early_stop=both"]},
}
# A warm-up run: the measured scene, shortened (the kernels are those of the full run).
SHORT = ["run.duration=1.5", "run.transient=0.5", "run.samples=15"]


def variants(model: str) -> dict[str, list[str]]:
    """Every search of one model: its name and its extra ``foam threshold`` arguments."""
    return {"without": WITHOUT[model], "with": [], **EXTRA[model]}


def warm_up(scene: str, model: str) -> None:
    """A short run of ``scene`` per gas scheme, in a child process, outside the timings, so
    that numba's disk cache holds every kernel the searches call (as for the README's
    figures: a search that compiled would be charged 15-20 CPU s for it)."""
    schemes = ("explicit", "implicit") if model == "vertex" else (None,)
    for scheme in schemes:
        overrides = SHORT + ([f"effects.pressure.scheme={scheme}"] if scheme else [])
        code = f"from compare import api; api.run({scene!r}, {model!r}, {overrides!r})"
        subprocess.run(
            [sys.executable, "-c", code],
            check=True,
            cwd=ROOT,
            env=_env({"FOAMFLOW_RELAXED_REUSE": "0"}),
        )


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    env.pop("FOAMFLOW_RELAXED_CACHE", None)  # no relaxed state from outside this benchmark
    env.update(extra)
    return env


def search_command(scene: str, model: str, variant: str, work: Path) -> tuple[list, dict, Path]:
    """``foam threshold`` for one search: the command, its environment and its output folder."""
    out = work / f"{model}-{variant}"
    command = [sys.executable, "-m", "compare.cli", "threshold", scene, "--model", model]
    command += ["--workers", "1", "--quiet", "--out", str(out)]
    command += ["--set", f"compare.relative_precision={PRECISION!r}"]
    if variant == "without":
        command += ["--no-cache", *WITHOUT[model]]
        extra = {"FOAMFLOW_RELAXED_REUSE": "0"}
    else:
        # A fresh, empty run cache: the relaxed states are shared through it and memory.
        command += [
            "--cache-dir",
            str(work / f"cache-{model}-{variant}"),
            *variants(model)[variant],
        ]
        extra = {}
    return command, _env(extra), out


def run_searches(jobs: list[tuple[str, str, str]], work: Path, parallel: int) -> dict:
    """Every search as a child process, at most ``parallel`` at a time; each one's CPU seconds
    (user + sys of the child and what it waited for, from ``os.wait4``: exact per child even
    when they overlap), wall seconds and threshold.json, by (model, variant)."""
    pending = list(jobs)
    running: dict[int, tuple] = {}
    found = {}
    while pending or running:
        while pending and len(running) < parallel:
            scene, model, variant = pending.pop(0)
            command, env, out = search_command(scene, model, variant, work)
            child = subprocess.Popen(command, cwd=ROOT, env=env, stdout=subprocess.DEVNULL)
            running[child.pid] = (child, model, variant, command, out, time.perf_counter())
        pid, status, usage = os.wait4(-1, 0)
        if pid not in running:
            continue
        child, model, variant, command, out, start = running.pop(pid)
        child.returncode = os.waitstatus_to_exitcode(status)
        if child.returncode:
            raise RuntimeError(f"{' '.join(command)} failed with status {child.returncode}")
        found[model, variant] = {
            "cpu_s": usage.ru_utime + usage.ru_stime,
            "wall_s": time.perf_counter() - start,
            "command": " ".join(command[1:]),
            "data": json.loads((out / "threshold.json").read_text()),
        }
    return found


def _summary(found: dict) -> dict:
    data = found["data"]
    runs = data["runs"]
    stopped = [r for r in runs if r.get("stopped_early_at") is not None]
    rules = [r.get("stopped_early_rule") or "?" for r in stopped]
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
        "stopped_early": len(stopped),
        "stopped_early_by_rule": {rule: rules.count(rule) for rule in sorted(set(rules))},
        "command": found["command"],
    }


def compare_searches(without: dict, with_: dict) -> dict:
    """The two searches run by run: flips, the same path, the threshold in the interval.

    A run the levers stopped early is compared with the same (v0, seed) run of the search
    without them, which ran its full window: a different verdict there is the early-stop
    rule's error (by rule: ``flips_by_rule``). A flip in a run not stopped early would be a
    change of the run itself (a shared relaxation, another gas step)."""
    base = {(r["v0"], r["seed"]): r for r in without["data"]["runs"]}
    fast = {(r["v0"], r["seed"]): r for r in with_["data"]["runs"]}
    common = sorted(set(base) & set(fast))
    flips = {k for k in common if base[k]["verdict"] != fast[k]["verdict"]}
    stopped = [k for k in common if fast[k].get("stopped_early_at") is not None]
    rules = [fast[k].get("stopped_early_rule") or "?" for k in stopped]
    v_th = with_["data"]["v_threshold"]
    inside = bool(without["data"]["measured"] and with_["data"]["measured"])
    if inside:
        lo, hi = without["data"]["interval_95"]
        inside = lo <= v_th <= hi
    return {
        "runs_compared": len(common),
        "same_path": [(r["v0"], r["seed"]) for r in without["data"]["runs"]]
        == [(r["v0"], r["seed"]) for r in with_["data"]["runs"]],
        "verdict_flips": len(flips),
        "stopped_early_compared": len(stopped),
        "stopped_early_flips": len([k for k in stopped if k in flips]),
        "stopped_early_compared_by_rule": {r: rules.count(r) for r in sorted(set(rules))},
        "flips_by_rule": {
            r: len([k for k, rk in zip(stopped, rules, strict=True) if rk == r and k in flips])
            for r in sorted(set(rules))
        },
        # Each flip: the run with the levers and the full-window run of the same foam and v0.
        "flips": [
            {
                "v0": k[0],
                "seed": k[1],
                "verdict_without": base[k]["verdict"],
                "verdict_with": fast[k]["verdict"],
                "stopped_early_at": fast[k].get("stopped_early_at"),
                "stopped_early_rule": fast[k].get("stopped_early_rule"),
                "lb_relative_displacement_without": base[k].get("lb_relative_displacement"),
                "lb_relative_displacement_with": fast[k].get("lb_relative_displacement"),
                "t1_lb_in_window_without": base[k].get("t1_lb_in_window"),
            }
            for k in sorted(flips)
        ],
        "same_threshold": without["data"]["v_threshold"] == v_th,
        "threshold_inside_interval_without": inside,
    }


def measure(scene: str, found: dict, model: str) -> dict:
    """One model's figures: every search's summary, and each one against "without"."""
    without = found[model, "without"]
    row: dict = {"scene": scene, "precision": PRECISION}
    for variant in variants(model):
        row[variant] = _summary(found[model, variant])
        if variant != "without":
            row[variant]["cpu_ratio"] = without["cpu_s"] / found[model, variant]["cpu_s"]
            row[variant]["against_without"] = compare_searches(without, found[model, variant])
    return row


def _threshold(summary: dict) -> str:
    """v_th [lo, hi], or why there is none."""
    if not summary["measured"] or summary["v_threshold"] is None:
        return f"not measured: {summary['reason']}"
    lo, hi = summary["interval_95"]
    return f"{summary['v_threshold']:.5g} [{lo:.5g}, {hi:.5g}]"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the quick scene, not default")
    parser.add_argument("--models", nargs="+", default=["vertex", "potts"])
    parser.add_argument(
        "--parallel",
        type=int,
        default=os.cpu_count() or 1,
        help="searches run at once (default: the cores; CPU seconds are per search either way)",
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="one JSON object on stdout, the table on stderr (foam bench --json)",
    )
    parser.add_argument(
        "--keep",
        type=Path,
        help="a new folder to keep every search's output and run cache in (default: deleted)",
    )
    args = parser.parse_args()
    table = sys.stderr if args.json else sys.stdout
    scene = "quick" if args.quick else "default"
    load_start = list(os.getloadavg())
    print(f"load average {load_start[0]:.2f} at the start", file=table, flush=True)
    for model in args.models:
        warm_up(scene, model)
    # The long searches (without the levers) first, so that the last to finish is not alone.
    order = ("without", "with", "with_both", "with_implicit")
    jobs = [(scene, m, v) for v in order for m in args.models]
    jobs = [job for job in jobs if job[2] in variants(job[1])]
    if args.keep:
        args.keep.mkdir(parents=True, exist_ok=False)
        found = run_searches(jobs, args.keep, args.parallel)
    else:
        with tempfile.TemporaryDirectory(prefix="foam-tta-") as folder:
            found = run_searches(jobs, Path(folder), args.parallel)
    print(
        "model    search          CPU s   ratio  runs  stopped  flips (stopped)  v_th [95 %]",
        file=table,
    )
    rows = {}
    for model in args.models:
        row = measure(scene, found, model)
        rows[model] = row
        for variant in variants(model):
            r = row[variant]
            against = r.get("against_without", {})
            ratio = f"{r['cpu_ratio']:5.2f}" if "cpu_ratio" in r else "    -"
            flips = (
                f"{against['verdict_flips']:2d} ({against['stopped_early_flips']}/"
                f"{against['stopped_early_compared']})"
                if against
                else "       -"
            )
            print(
                f"{model:8s} {variant:13s} {r['cpu_s']:7.1f}  {ratio}  {r['runs']:4d}  "
                f"{r['stopped_early']:7d}  {flips:>15s}  {_threshold(r)}",
                file=table,
                flush=True,
            )
    load_end = list(os.getloadavg())
    print(f"load average {load_end[0]:.2f} at the end", file=table)
    if args.json:
        out = {"load_average_at_start": load_start, "load_average_at_end": load_end, **rows}
        json.dump({"time_to_answer": out}, sys.stdout, indent=1)


if __name__ == "__main__":
    main()
