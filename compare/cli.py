"""The ``foam`` command: a thin layer over :mod:`compare.api`.

Bad input (unknown key, value out of range, unreadable scene, existing output folder) prints one
line naming the field and what is allowed, exits with status 2 and leaves no output behind.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from .outputs import OutputExists

EXIT_BAD_INPUT = 2
# The LB sizes of `foam study size` without --area-ratios (nor --extend).
DEFAULT_AREA_RATIOS = "4,7,12,20,35,60,100"


def _scene_args(parser: argparse.ArgumentParser, optional_scene: bool = False) -> None:
    parser.add_argument(
        "scene",
        nargs="?" if optional_scene else None,
        help="built-in scene name (default, quick, ...) or a TOML path",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a scene key (repeatable); SECTION=off removes an optional section",
    )
    parser.add_argument("--seed", type=int, help="shorthand for --set foam.seed=N")
    parser.add_argument("--out", type=Path, help="output folder (created atomically)")
    parser.add_argument("--force", action="store_true", help="replace an existing --out folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--progress",
        action="store_true",
        help="show progress bars even when the output is not a terminal",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``foam`` (exposed for tests and documentation)."""
    parser = argparse.ArgumentParser(
        prog="foam", description="Flowing 2D foams: vertex and Potts models that check each other"
    )
    commands = parser.add_subparsers(dest="command", required=True)
    run = commands.add_parser("run", help="run one model on one scene")
    _scene_args(run, optional_scene=True)
    run.add_argument("--model", choices=("vertex", "potts"), help="default: vertex")
    run.add_argument(
        "--checkpoint-every",
        type=float,
        metavar="N",
        help="save a checkpoint every N scene time units (run.duration_unit) into OUT.partial/",
    )
    run.add_argument(
        "--resume",
        type=Path,
        metavar="DIR",
        help="continue the killed run whose checkpoints are in DIR (OUT.partial or OUT)",
    )
    from .sweep import add_sweep_arguments

    compare = commands.add_parser("compare", help="both models on one foam: the main job")
    _scene_args(compare)
    compare.add_argument(
        "--quick", action="store_true", help="a coarse version (fewer, shorter runs)"
    )
    compare.add_argument(
        "--accuracy",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="add the output of an earlier `foam accuracy` to the report (repeatable)",
    )
    compare.add_argument(
        "--study",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="add the output of an earlier `foam study` (box, size, matched, prefactor) to the "
        "report, one section each (repeatable; after the scene's compare.studies)",
    )
    add_sweep_arguments(compare)
    threshold = commands.add_parser(
        "threshold", help="measure one model's threshold: p(v0) = 1/2 with its 95 %% interval"
    )
    _scene_args(threshold)
    threshold.add_argument("--model", choices=("vertex", "potts"), default="vertex")
    add_sweep_arguments(threshold)
    bench = commands.add_parser("bench", help="run the benchmarks in benchmarks/ (source tree)")
    bench.add_argument(
        "--quick",
        action="store_true",
        help="small sizes only; leaves out time_to_answer (minutes) unless it is named",
    )
    bench.add_argument(
        "names",
        nargs="*",
        help="benchmark names (default: all), e.g. vertex_step, time_to_answer",
    )
    bench.add_argument(
        "--json",
        action="store_true",
        help="one JSON object on stdout: every benchmark's figures by name (tables on stderr)",
    )
    scenes = commands.add_parser("scenes", help="list the built-in scenes")
    scenes.add_argument(
        "--show", metavar="NAME", help="print one scene resolved with its defaults (TOML)"
    )
    _add_keys_command(commands)
    _add_accuracy_command(commands)
    study = commands.add_parser(
        "study",
        help="long studies: box (threshold and velocity against box size), size (against LB "
        "size in boxes scaled with the LB), matched (vertex and Potts on matched physics), "
        "prefactor (Potts reduced threshold and prefactor against temperature and lattice)",
    )
    study.add_argument("kind", choices=("box", "size", "matched", "prefactor"), help="which study")
    _scene_args(study)
    study.add_argument(
        "--model",
        choices=("vertex", "potts"),
        default=None,
        help="default: potts for prefactor, vertex otherwise",
    )
    study.add_argument(
        "--boxes", default="24x14,36x20,48x28", help="the ladder, NXxNY,... smallest first"
    )
    study.add_argument(
        "--fixed-pressure",
        action="store_true",
        help="keep P0 (default: scale it with the box length)",
    )
    study.add_argument(
        "--area-ratios",
        default=None,
        help=f"size: LB areas in small-bubble areas, increasing (default: {DEFAULT_AREA_RATIOS}; "
        "with --extend: none, only the written studies are joined)",
    )
    study.add_argument(
        "--extend",
        action="append",
        default=[],
        type=Path,
        metavar="DIR",
        help="size: join the rows of the size study written in DIR (same scene, model, seed, "
        "box scaling) to the sizes computed now, one study fitted by today's rules; a size in "
        "both is kept from the computation and the two compared (repeatable; the first DIR "
        "that has a size keeps it)",
    )
    study.add_argument(
        "--box-per-diameter",
        type=float,
        default=None,
        metavar="K",
        help="size: box length in LB diameters (default: the scene's own)",
    )
    study.add_argument(
        "--check-box",
        type=float,
        default=None,
        metavar="F",
        help="size: also measure the smallest and largest LB in a box F times longer",
    )
    study.add_argument(
        "--knob",
        action="append",
        default=[],
        metavar="NAME[=S1,S2,...]",
        help="prefactor: potts.temperature, potts.neighbour_order or potts.pixels_per_bubble, "
        "optionally with at least 4 increasing settings (repeatable; default: all three)",
    )
    add_sweep_arguments(study)
    return parser


def _add_accuracy_command(commands) -> None:
    from .sweep import add_sweep_arguments

    accuracy = commands.add_parser(
        "accuracy", help="what accuracy costs: error against CPU seconds for each accuracy knob"
    )
    _scene_args(accuracy)
    accuracy.add_argument("--model", choices=("vertex", "potts"), default="vertex")
    accuracy.add_argument(
        "--knob",
        action="append",
        default=[],
        metavar="NAME[=S1,S2,...]",
        help="a knob to study (repeatable; default: all of the model's), optionally with its "
        "settings, coarsest first (at least 4)",
    )
    accuracy.add_argument(
        "--target", type=float, default=0.05, help="relative error to pick the cheapest setting for"
    )
    accuracy.add_argument(
        "--observable",
        action="append",
        choices=("threshold",),
        default=[],
        help="also measure the threshold at every setting (a threshold search each: expensive)",
    )
    accuracy.add_argument("--seeds", type=int, help="runs per setting (default: the scene's)")
    accuracy.add_argument(
        "--quick",
        action="store_true",
        help="4-setting ladders of the main knobs, v_th from the first bracket (minutes)",
    )
    add_sweep_arguments(accuracy)


def _add_keys_command(commands) -> None:
    from .keys import FORMATS

    keys = commands.add_parser(
        "keys", help="every scene key: type, default, units, allowed range, role, meaning"
    )
    keys.add_argument(
        "section", nargs="?", help="one section (foam, effects.t1, potts, ...) or 'effects'"
    )
    keys.add_argument("--format", choices=FORMATS, default="text", help="output format")


def _overrides(args: argparse.Namespace) -> list[str]:
    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"foam.seed={args.seed}")
    return overrides


def _progress_choice(args: argparse.Namespace) -> bool | None:
    """--quiet: no bar; --progress: a bar; neither: a bar only on a terminal (None)."""
    if args.quiet:
        return False
    return True if getattr(args, "progress", False) else None


# The run bar counts in the scene's duration unit; 3 significant digits, and the wall-time
# elapsed and remaining (tqdm's default prints the raw float and a rate in seconds per unit).
RUN_BAR_FORMAT = (
    "{desc}: {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} {unit} [{elapsed}<{remaining}]"
)
MODEL_TIME_UNITS = {"vertex": "s", "potts": "MCS"}


def _progress_bar(
    total: float, show: bool | None, label: str, unit: str = "", per_unit: float = 1.0
):
    """A run's progress bar: ``(update, close)``; ``update(model_time, total_model_time)``.

    Parameters
    ----------
    total : float
        Length of the run in the unit the bar counts (flow lengths, or s / MCS).
    show : bool or None
        True: always; False: never; None: only when standard error is a terminal.
    label : str
        Text before the bar.
    unit : str
        What the bar counts, printed after the numbers.
    per_unit : float
        Model time of one counted unit (the callback reports model time).
    """
    if show is None:
        show = sys.stderr.isatty()
    if not show:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        desc=label,
        unit=unit,
        leave=True,
        dynamic_ncols=True,
        bar_format=RUN_BAR_FORMAT,
        file=sys.stderr,
    )

    def update(current: float, _total: float) -> None:
        # tqdm redraws at most every mininterval (0.1 s) however often the run reports.
        bar.update(min(current / per_unit, total) - bar.n)

    return update, bar.close


_VERDICT_WORDS = {"plug": "plug flow", "migrating": "migrating", "invalid": "INVALID"}


def _run_target(args: argparse.Namespace):
    """(scene, model, out, checkpoint interval or None, resume folder or None) of ``foam run``."""
    from .checkpoints import CheckpointError, read_resume
    from .scene import SceneError, load_scene, resolve

    every = args.checkpoint_every
    if every is not None and not (every > 0 and math.isfinite(every)):
        raise SceneError(
            f"--checkpoint-every {every!r} is not allowed: expected a finite number > 0 "
            "(scene time units, run.duration_unit)"
        )
    if args.resume is None:
        if args.scene is None:
            raise SceneError("foam run needs a scene (default, quick, a TOML path) or --resume DIR")
        scene = load_scene(args.scene, _overrides(args))
        model = args.model or "vertex"
        out = args.out or Path("results") / f"{Path(args.scene).stem}-{model}"
        return scene, model, out, every, None
    from . import api

    saved = read_resume(args.resume)
    folder = Path(saved["folder"])
    if saved["version"] != api._version():
        raise CheckpointError(
            f"--resume {str(folder)!r} is not allowed: it was written by foamflow "
            f"{saved['version']}, this is {api._version()}; rerun the scene from the start"
        )
    scene = resolve(saved["scene"], saved["scene_source"])
    if args.scene is not None:
        scene = load_scene(args.scene, _overrides(args))
    elif _overrides(args):
        scene = scene.with_overrides(_overrides(args))
    if scene.content_hash() != saved["scene_hash"]:
        raise CheckpointError(
            f"--resume {str(folder)!r} is not allowed: its run is of another scene "
            f"({saved['scene_source']}, hash {saved['scene_hash'][:12]}) than "
            f"{scene.source} (hash {scene.content_hash()[:12]}); drop the scene and --set, "
            "or start a new run"
        )
    if args.model is not None and args.model != saved["model"]:
        raise CheckpointError(
            f"--resume {str(folder)!r} with --model {args.model} is not allowed: that run is "
            f"of the {saved['model']} model"
        )
    out = folder.with_name(folder.name.removesuffix(".partial"))
    if args.out is not None and Path(args.out).resolve() != out.resolve():
        raise CheckpointError(
            f"--out {str(args.out)!r} is not allowed with --resume {str(folder)!r}: that run "
            f"writes to {str(out)!r}"
        )
    return scene, saved["model"], out, every or saved["checkpoint_every"], folder


def _write_run(work: Path, result, model: str, name: str) -> None:
    from .outputs import write_figure, write_json

    write_json(work / "summary.json", result.summary)
    result.trajectory.to_csv(work / "trajectory.csv", index=False)
    result.t1_events.to_csv(work / "t1_events.csv", index=False)
    if result.model_run.draw is not None:
        units = result.summary["units"].get("velocity", "")
        title = (
            f"{model}: {name}, v0 = {result.summary['v0']:.4g} {units}, "
            + (_VERDICT_WORDS[result.summary["verdict"]])
        )
        write_figure(work / "final.png", result.model_run.draw, title)


def _interrupt(signum: int, _frame) -> None:
    from .worker_pool import interrupt_workers

    interrupt_workers()  # SIGTERM reaches only this process; Ctrl-C reached the workers too
    raise KeyboardInterrupt(f"signal {signum}")


def cmd_run(args: argparse.Namespace) -> int:
    from . import api
    from .checkpoints import partial_folder

    scene, model, out, every, resume = _run_target(args)
    api.check_scene(scene, model)
    # SIGTERM (a scheduler, `timeout`) unwinds like Ctrl-C: no temporary folder is left behind,
    # and a checkpointed run keeps its partial folder to resume.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        return _run(args, scene, model, out, every, resume)
    except KeyboardInterrupt as error:
        kept = ""
        if every is not None and (resume or partial_folder(out)).exists():
            folder = resume or partial_folder(out)
            kept = f"; its checkpoints are kept: continue with `foam run --resume {folder}`"
        print(f"foam: interrupted ({str(error) or 'Ctrl-C'}){kept}", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace, scene, model: str, out: Path, every, resume) -> int:
    from . import api
    from .checkpoints import checkpointed_directory
    from .outputs import atomic_directory
    from .scene import SceneError

    name = Path(scene.source).stem
    if every is None:
        directory = atomic_directory(out, force=args.force)
    else:
        from .api import RunStoppedError
        from .checkpoints import resume_record

        record = resume_record(scene, model, api._version(), every)
        directory = checkpointed_directory(
            out, record, args.force, resume, discard_on=(RunStoppedError, SceneError)
        )
    per_unit = api.model_time_scene(scene, model)[1]
    unit = scene["run.duration_unit"]
    unit = "flow lengths" if unit == "flow_length" else MODEL_TIME_UNITS[model]
    with directory as work:
        update, close = _progress_bar(
            scene["run.duration"], _progress_choice(args), f"{model} {name}", unit, per_unit
        )
        try:
            saving = {} if every is None else {"checkpoint_dir": work, "checkpoint_every": every}
            result = api.run(scene, model, progress=update, **saving)
        finally:
            close()
        _write_run(work, result, model, name)
    s = result.summary
    print(
        f"{model} on {name}: v0 = {s['v0']:.4g}, LB relative velocity = "
        f"{s['lb_relative_velocity']:.4g} +- {s['lb_relative_velocity_stderr'] or float('nan'):.2g}"
        f" {s['units'].get('velocity', '')}, {_VERDICT_WORDS[s['verdict']]}, "
        f"{s['t1_total']} T1 ({s['t1_lb']} with the LB), {s['wall_seconds']:.1f} s"
    )
    if s.get("t1_flip_backs"):
        print(f"{s['t1_flip_backs']} of the T1s flip straight back (docs/t1-flip-backs.md)")
    if s["verdict"] == "invalid":
        print(f"INVALID run, neither plug flow nor migrating: {s['invalid_reason']}")
    print(f"outputs in {out}/ (summary.json, trajectory.csv, t1_events.csv, final.png)")
    return 0


# What --quick changes: half the box, a coarser lattice, shorter runs, a coarser threshold and
# fewer velocity-curve points. Kept in one place so the report can say what a quick comparison was.
QUICK_SETTINGS = (
    "compare.relative_precision=0.3",
    "compare.max_runs=12",
    "compare.seeds_per_velocity=2",
    "compare.velocity_factors=[1.4, 2.0, 2.8, 4.0]",
    "run.duration=10.0",
    "run.transient=2.5",
    "potts.pixels_per_bubble=49",
)


def quick_overrides(scene) -> list[str]:
    """Overrides that make ``scene`` a coarse comparison (about 2 minutes on 2 cores)."""
    nx = max(12, scene["foam.nx"] // 2)
    ny = max(8, scene["foam.ny"] // 2)
    if scene["foam.kind"] == "hexagonal":
        ny += ny % 2
    out = [f"foam.nx={nx}", f"foam.ny={ny}", *QUICK_SETTINGS]
    if scene.has("large_bubble"):
        # The LB keeps at most 1/16 of the smaller box (an LB of 12 in 12 x 8 stays pinned up to
        # 1 m/s: it spans half the box across); the size scan takes it and half of it.
        ratio = min(scene["large_bubble.area_ratio"], nx * ny / 16)
        out.append(f"large_bubble.area_ratio={ratio}")
        # One size: an exponent needs 4 sizes over 3x in D/d, far beyond a quick comparison.
        out.append(f"compare.area_ratios={[ratio]}")
    if scene["run.duration_unit"] == "model_time":
        out = [o for o in out if not o.startswith("run.")]
    return out


def _sweep_options(args: argparse.Namespace):
    from .experiments import SweepOptions

    cache = None if args.no_cache else str(args.cache_dir)
    return SweepOptions(args.workers, args.scheduler, cache, progress=_progress_choice(args))


def cmd_compare(args: argparse.Namespace) -> int:
    from .experiments import compare_models
    from .outputs import atomic_directory
    from .report import write_report
    from .report.accuracy_section import AccuracyInputError, load_accuracy
    from .scene import SceneError, load_scene

    scene = load_scene(args.scene, _overrides(args))
    if args.quick:
        scene = scene.with_overrides(quick_overrides(scene))
    try:
        accuracy = [load_accuracy(path) for path in args.accuracy]
    except AccuracyInputError as error:
        raise SceneError(str(error)) from None
    studies = report_studies(scene["compare.studies"], args.study)
    # compare.studies only chooses report sections: the runs are of the scene without it, so
    # that adding a study to a report reuses every cached run (the cache key is the scene hash).
    scene = scene.with_overrides(["compare.studies=[]"])
    name = Path(args.scene).stem
    out = args.out or Path("results") / f"compare-{name}"
    with atomic_directory(out, force=args.force) as work:
        comparison = compare_models(scene, _sweep_options(args))
        write_report(comparison, work, accuracy, studies)
    for model, result in comparison.models.items():
        print(
            f"{model}: {threshold_sentence(result.threshold, result.units)}, {result.n_runs} runs"
        )
        if not result.threshold.measured:
            print(
                f"warning: {model}: no threshold measured ({result.threshold.reason}); "
                "the report shows its runs",
                file=sys.stderr,
            )
    print(f"report in {out}/index.html ({comparison.wall_seconds:.0f} s)")
    return 0


def report_studies(from_scene: list[str], from_command_line: list[Path]) -> list:
    """The study folders of ``foam compare``, read before any run (scene's first, no repeats).

    Raises
    ------
    SceneError
        For a folder that is missing or is no ``foam study`` output, naming the path and
        whether it came from ``compare.studies`` or ``--study`` (exit status 2).
    """
    from .report.study_inputs import StudyInputError, load_study
    from .scene import SceneError

    named = [(Path(p), "compare.studies entry") for p in from_scene]
    named += [(Path(p), "--study") for p in from_command_line]
    seen, studies = set(), []
    for path, origin in named:
        if path.resolve() in seen:
            continue
        seen.add(path.resolve())
        try:
            studies.append(load_study(path, origin))
        except StudyInputError as error:
            raise SceneError(str(error)) from None
    return studies


def cmd_threshold(args: argparse.Namespace) -> int:
    from .experiments import model_threshold
    from .outputs import atomic_directory, write_json
    from .scene import load_scene

    scene = load_scene(args.scene, _overrides(args))
    name = Path(args.scene).stem
    out = args.out or Path("results") / f"threshold-{name}-{args.model}"
    with atomic_directory(out, force=args.force) as work:
        result = model_threshold(scene, args.model, _sweep_options(args))
        data = {
            "model": args.model,
            "scene_source": scene.source,
            "scene_hash": scene.content_hash(),
            "seed": scene["foam.seed"],
            **result.to_dict(),
            "scene": scene.to_dict(),
        }
        write_json(work / "threshold.json", data)
    print(f"{args.model} on {name}: {threshold_sentence(result)}; {out}/threshold.json")
    return 0


def threshold_sentence(result, units: dict | None = None) -> str:
    """One line: v_th with its 95 % interval and width, or why it was not measured."""
    unit = (units or {}).get("velocity", "")
    unit = f" {unit}" if unit else ""
    runs = f"{len(result.runs)} threshold runs"
    if not result.measured:
        return f"threshold not measured: {result.reason} ({runs})"
    lo, hi = result.interval
    fit = result.fit
    width = (
        f"a step (width factor <= {math.exp(2 * fit.log_width_upper):.3g})"
        if fit.separated
        else f"width factor {fit.width_ratio:.3g} from p = 0.16 to 0.84"
    )
    return (
        f"v_threshold = {result.v_threshold:.4g}{unit}, 95 % interval {lo:.4g} .. {hi:.4g} "
        f"(+-{_percent(result.relative_uncertainty)} %), {width}, {runs}"
    )


# Benchmarks that `foam bench --quick` leaves out unless named: they take minutes even with
# --quick. The full run (`foam bench`, `foam bench --json`) runs them.
FULL_RUN_ONLY = {
    "time_to_answer": "seven threshold searches: ~3 CPU minutes on the quick scene, ~25 on default",
}


def cmd_bench(args: argparse.Namespace) -> int:
    import subprocess

    from .scene import SceneError

    folder = Path(__file__).resolve().parents[1] / "benchmarks"
    scripts = sorted(folder.glob("bench_*.py"))
    if not scripts:
        raise SceneError(f"no benchmarks found in {folder}: foam bench runs from a source tree")
    known = {s.stem.removeprefix("bench_"): s for s in scripts}
    for name in args.names:
        if name not in known:
            raise SceneError(
                f"benchmark {name!r} is not allowed: expected one of {', '.join(known)}"
            )
    chosen = [known[n] for n in args.names] if args.names else scripts
    skipped = {}
    if args.quick and not args.names:
        skipped = {n: why for n, why in FULL_RUN_ONLY.items() if n in known}
        chosen = [s for s in chosen if s.stem.removeprefix("bench_") not in skipped]
    if args.json:
        return _bench_json(chosen, args.quick, skipped)
    for name, why in skipped.items():
        print(f"== bench_{name}.py: skipped with --quick ({why}); name it to run it", flush=True)
    status = 0
    for script in chosen:
        print(f"== {script.name}", flush=True)
        command = [sys.executable, str(script)] + (["--quick"] if args.quick else [])
        status = max(status, subprocess.call(command))
    return status


def _bench_json(scripts: list[Path], quick: bool, skipped: dict[str, str] | None = None) -> int:
    """``foam bench --json``: each benchmark run with ``--json``, their objects in one.

    A benchmark prints its table on stderr and one JSON object on stdout; its figures appear
    under its name (``vertex_step``, ``potts_sweep``). One that fails or prints no object is
    listed with its exit status under ``"error"``, and the command's status is then non-zero.
    ``skipped`` (name: why) are listed under ``"skipped"``: left out of a ``--quick`` run
    (:data:`FULL_RUN_ONLY`), so the JSON says which figures it does not hold.
    """
    import json
    import os
    import platform
    import subprocess
    from datetime import UTC, datetime

    model = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = [line for line in cpuinfo.read_text().splitlines() if line.startswith("model name")]
        model = names[0].split(":", 1)[1].strip() if names else model
    report: dict = {
        "command": "foam bench --json" + (" --quick" if quick else ""),
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "machine": f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}",
        "load_average_at_start": list(os.getloadavg()),
        "benchmarks": {},
    }
    if skipped:
        report["skipped"] = dict(skipped)
    status = 0
    for script in scripts:
        command = [sys.executable, str(script), "--json"] + (["--quick"] if quick else [])
        done = subprocess.run(command, stdout=subprocess.PIPE, text=True)
        name = script.stem.removeprefix("bench_")
        try:
            figures = json.loads(done.stdout)
            if done.returncode:
                raise ValueError
        except ValueError:
            figures = {"error": f"exit status {done.returncode}, no JSON object on stdout"}
            status = max(status, done.returncode or 1)
        report["benchmarks"][name] = figures
    report["load_average_at_end"] = list(os.getloadavg())
    print(json.dumps(report, indent=1))
    return status


def cmd_scenes(args: argparse.Namespace) -> int:
    from .scene import builtin_scenes

    if args.show:
        return cmd_scene_show(args.show)
    print("\n".join(builtin_scenes()))
    return 0


def cmd_scene_show(name: str) -> int:
    """Print one scene (built-in name or TOML path) with every key filled in, as TOML."""
    from .keys import scene_toml
    from .scene import load_scene

    print(scene_toml(load_scene(name)), end="")
    return 0


def cmd_keys(args: argparse.Namespace) -> int:
    """Print the scene-key reference generated from the schema."""
    from .keys import RENDERERS

    print(RENDERERS[args.format](args.section), end="")
    return 0


def cmd_accuracy(args: argparse.Namespace) -> int:
    """Run the accuracy ladders of one model and write the map (foam accuracy)."""
    from .accuracy import QUICK_DEFAULT, accuracy_study, knobs_for, parse_knob
    from .accuracy_report import write_accuracy
    from .outputs import atomic_directory
    from .scene import SceneError, load_scene

    scene = load_scene(args.scene, _overrides(args))
    if not 0 < args.target < 1:
        raise SceneError(f"--target {args.target!r} is not allowed: expected 0 < target < 1")
    if args.seeds is not None and args.seeds < 1:
        raise SceneError(f"--seeds {args.seeds!r} is not allowed: expected a whole number >= 1")
    names = args.knob or list(QUICK_DEFAULT[args.model] if args.quick else knobs_for(args.model))
    knobs = [parse_knob(text, args.model, scene) for text in names]  # exit 2 before any run
    name = Path(args.scene).stem
    out = args.out or Path("results") / f"accuracy-{name}-{args.model}"
    targets = tuple(sorted({0.1, 0.05, 0.01, args.target}, reverse=True))
    command = "foam " + " ".join(sys.argv[1:]) if sys.argv[0].endswith("foam") else ""
    with atomic_directory(out, force=args.force) as work:
        study = accuracy_study(
            scene,
            args.model,
            knobs,
            _sweep_options(args),
            quick=args.quick,
            targets=targets,
            threshold="threshold" in args.observable,
            seeds=args.seeds,
        )
        study.target = args.target
        write_accuracy(study, work, command or f"foam accuracy {args.scene} --model {args.model}")
    from .accuracy_report import choice_sentence

    for ladder in study.ladders:
        for observable in ladder.analysis:
            sentence = choice_sentence(ladder, observable, args.target)
            print(f"{args.model} {ladder.knob.name} ({observable}): {sentence}")
    print(
        f"accuracy map in {out}/index.html ({study.cpu_seconds:.0f} CPU s, "
        f"{study.wall_seconds:.0f} s wall)"
    )
    return 0


def cmd_study(args: argparse.Namespace) -> int:
    if args.model is None:
        args.model = "potts" if args.kind == "prefactor" else "vertex"
    if args.knob and args.kind != "prefactor":
        from .scene import SceneError

        raise SceneError(f"--knob is not allowed in foam study {args.kind}: only in prefactor")
    if args.extend and args.kind != "size":
        from .scene import SceneError

        raise SceneError(f"--extend is not allowed in foam study {args.kind}: only in size")
    if args.kind == "prefactor":
        return cmd_study_prefactor(args)
    if args.kind == "size":
        return cmd_study_size(args)
    if args.kind == "matched":
        return cmd_study_matched(args)
    return cmd_study_box(args)


def cmd_study_size(args: argparse.Namespace) -> int:
    """Threshold against LB size in boxes scaled with the LB (foam study size [--extend])."""
    import shlex

    from .outputs import atomic_directory
    from .scene import SceneError, load_scene
    from .size_extend import combine_size_studies, read_extensions
    from .size_outputs import exponent_sentence, write_size_study
    from .size_study import (
        friction_alpha,
        parse_area_ratios,
        scene_box_per_diameter,
        size_study,
        sized_scene,
    )

    scene = load_scene(args.scene, _overrides(args))
    if args.area_ratios is None:
        ratios = [] if args.extend else parse_area_ratios(DEFAULT_AREA_RATIOS)
    else:
        ratios = parse_area_ratios(args.area_ratios, minimum=1 if args.extend else 2)
    k = args.box_per_diameter if args.box_per_diameter is not None else None
    if args.check_box is not None and not args.check_box > 1.0:
        raise SceneError(f"--check-box = {args.check_box!r} is not allowed: expected > 1")
    if args.check_box is not None and not ratios:
        raise SceneError("--check-box is not allowed without computed sizes (--area-ratios)")
    k_used = scene_box_per_diameter(scene) if k is None else k
    for ratio in ratios:  # bad sizes exit 2 before any run
        sized_scene(scene, ratio, k_used)
    scale_pressure = not args.fixed_pressure
    # The written studies are read and checked before any run and before --out exists.
    written = read_extensions(args.extend, scene, args.model, k_used, scale_pressure)
    out = args.out or Path("results") / f"study-size-{Path(args.scene).stem}-{args.model}"
    with atomic_directory(out, force=args.force) as work:
        study = (
            size_study(
                scene,
                args.model,
                ratios,
                _sweep_options(args),
                k,
                scale_pressure,
                check_box=args.check_box,
            )
            if ratios
            else None
        )
        if written:
            study = combine_size_studies(study, written, friction_alpha(scene, args.model), k_used)
        write_size_study(study, work, scene, args.model, "foam " + shlex.join(sys.argv[1:]))
    columns = ["area_ratio", "size_ratio", "nx", "ny", "v_threshold", "relative_uncertainty"]
    columns += ["lb_relative_velocity"] + (["source"] if written else [])
    print(study.table[columns].to_string(index=False))
    for repeat in study.repeats:
        print(
            f"LB {repeat['area_ratio']:g} measured twice: {repeat['verdict']}, {repeat['detail']}"
        )
    print(exponent_sentence(study))
    parts = "".join(
        f" {'-' if p['cpu_seconds'] < 0 else '+'} {abs(p['cpu_seconds']):.0f} ({p['source']})"
        for p in study.cpu_parts
    )
    parts = f" = {parts[3:]}" if parts else ""  # the first part without its sign
    print(f"{study.cpu_seconds:.0f} CPU s{parts}; {out}/size_scan.csv")
    return 0


def cmd_study_matched(args: argparse.Namespace) -> int:
    """Vertex (alpha = 1 and the scene's) and Potts in reduced units (foam study matched)."""
    import shlex

    from .matched import check_matched_scene, matched_study
    from .matched_outputs import matched_sentence, write_matched
    from .outputs import atomic_directory
    from .scene import load_scene

    scene = load_scene(args.scene, _overrides(args))
    check_matched_scene(scene)
    out = args.out or Path("results") / f"study-matched-{Path(args.scene).stem}"
    with atomic_directory(out, force=args.force) as work:
        study = matched_study(scene, _sweep_options(args))
        write_matched(study, work, scene, "foam " + shlex.join(sys.argv[1:]))
    print(study.table.to_string(index=False))
    print(matched_sentence(study))
    print(f"{study.cpu_seconds:.0f} CPU s; {out}/matched.csv")
    return 0


def cmd_study_prefactor(args: argparse.Namespace) -> int:
    """Potts u_th and c against temperature, stencil order, resolution (foam study prefactor)."""
    import shlex

    from .outputs import atomic_directory
    from .prefactor_outputs import ladder_sentence, study_sentence, write_prefactor
    from .prefactor_study import (
        PREFACTOR_KNOBS,
        check_prefactor_scene,
        parse_prefactor_knob,
        prefactor_study,
    )
    from .scene import load_scene

    scene = load_scene(args.scene, _overrides(args))
    check_prefactor_scene(scene, args.model)
    knobs = [parse_prefactor_knob(t, scene) for t in args.knob or list(PREFACTOR_KNOBS)]
    out = args.out or Path("results") / f"study-prefactor-{Path(args.scene).stem}-potts"
    with atomic_directory(out, force=args.force) as work:
        study = prefactor_study(scene, knobs, _sweep_options(args))
        write_prefactor(study, work, scene, "foam " + shlex.join(sys.argv[1:]))
    for ladder in study.ladders:
        print(ladder_sentence(ladder))
    print(study_sentence(study, "u_threshold"))
    print(study_sentence(study, "prefactor"))
    print(f"{study.cpu_seconds:.0f} CPU s; {out}/prefactor.csv")
    return 0


def cmd_study_box(args: argparse.Namespace) -> int:
    import shlex

    from .outputs import atomic_directory, write_json
    from .scene import load_scene
    from .studies import box_convergence, parse_boxes

    scene = load_scene(args.scene, _overrides(args))
    boxes = parse_boxes(args.boxes)
    name = Path(args.scene).stem
    out = args.out or Path("results") / f"study-box-{name}-{args.model}"
    with atomic_directory(out, force=args.force) as work:
        study = box_convergence(
            scene, args.model, boxes, _sweep_options(args), not args.fixed_pressure
        )
        study.table.to_csv(work / "box_convergence.csv", index=False)
        write_json(
            work / "box_convergence.json",
            {
                "model": args.model,
                "command": "foam " + shlex.join(sys.argv[1:]),
                "scene_hash": scene.content_hash(),
                "seed": scene["foam.seed"],
                **study.to_dict(),
                "scene": scene.to_dict(),
            },
        )
    columns = ["nx", "ny", "v_threshold", "relative_uncertainty", "lb_relative_velocity"]
    print(study.table[columns + ["converged"]].to_string(index=False))
    print(
        f"smallest converged box: {study.smallest_converged or 'none in the ladder'}; "
        f"{study.cpu_seconds:.0f} CPU s; {out}/box_convergence.csv"
    )
    return 0


COMMANDS = {
    "run": cmd_run,
    "compare": cmd_compare,
    "threshold": cmd_threshold,
    "bench": cmd_bench,
    "scenes": cmd_scenes,
    "keys": cmd_keys,
    "accuracy": cmd_accuracy,
    "study": cmd_study,
}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``foam`` console command; returns the exit status."""
    from .api import RunStoppedError
    from .scene import SceneError
    from .sweep import SweepConfigError, SweepError
    from .threshold import ThresholdNotBracketedError
    from .worker_pool import kept_pool

    args = build_parser().parse_args(argv)
    # SIGTERM (a scheduler, `timeout`) unwinds like Ctrl-C: output folders are left complete or
    # not at all, and the workers stop with this process.
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        # One local worker pool for every batch of the command: each worker loads the kernels
        # and keeps its relaxed foams once per command, not once per batch.
        with kept_pool():
            return COMMANDS[args.command](args)
    except KeyboardInterrupt as error:
        print(f"foam: interrupted ({str(error) or 'Ctrl-C'})", file=sys.stderr)
        return 130
    except (ThresholdNotBracketedError, SweepError, RunStoppedError) as error:
        # A run that failed is not bad input: status 1, and the finished runs stay cached.
        print(f"foam: error: {error}", file=sys.stderr)
        return 1
    except (SceneError, OutputExists, SweepConfigError) as error:
        print(f"foam: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        signal.signal(signal.SIGTERM, previous)


def _percent(fraction: float) -> str:
    """A relative uncertainty in per cent: 2 significant figures, never in e-notation."""
    value = 100.0 * fraction
    return f"{value:.0f}" if value >= 10 else f"{value:.2g}"


if __name__ == "__main__":
    sys.exit(main())
