"""Sweeps: the same numbers on every backend, and a cache so that a restart costs what is left.

The runners below stand in for a model run: a deterministic function of the scene's seed and flow
velocity (drawn from ``numpy.random.default_rng(seed)``) that sleeps a little. They live at module
top level so that spawned pool workers and dask workers can import them (``tests`` is a package).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import uuid
from hashlib import sha256
from pathlib import Path

import numpy as np
import pytest

from compare import sweep
from compare.cache import json_ready
from compare.scene import load_scene, resolve
from compare.sweep import (
    CorruptCacheWarning,
    RunSpec,
    SweepConfigError,
    SweepError,
    run_many,
)

ROOT = Path(__file__).resolve().parents[2]
CALL_LOG = "FOAMFLOW_TEST_SWEEP_CALLS"  # folder where runners leave one file per call
SEEDS = (0, 1, 2, 3, 4, 5)


def _summary(scene: dict, model: str) -> dict:
    seed = scene["foam"]["seed"]
    velocity = scene["effects"]["flow"]["velocity"]
    rng = np.random.default_rng(seed)
    log = os.environ.get(CALL_LOG)
    if log:
        Path(log, f"{seed}-{model}-{uuid.uuid4().hex}").touch()
    return {
        "model": model,
        "seed": seed,
        "v0": velocity,
        # numpy scalars, an array and a NaN: the sweep must hand them back as JSON would.
        "lb_relative_velocity": np.float64(velocity * rng.uniform(0.1, 0.5)),
        "noise": rng.normal(size=3),
        "lb_relative_velocity_stderr": float("nan"),
    }


def synthetic_runner(scene: dict, model: str) -> dict:
    """A few milliseconds per run."""
    time.sleep(0.005)
    return _summary(scene, model)


def slow_runner(scene: dict, model: str) -> dict:
    """0.3 s per run, so a sweep can be killed halfway through."""
    time.sleep(0.3)
    return _summary(scene, model)


def failing_runner(scene: dict, model: str) -> dict:
    if scene["foam"]["seed"] == 3:
        raise ValueError("synthetic failure for seed 3")
    return synthetic_runner(scene, model)


def crashing_runner(scene: dict, model: str) -> dict:
    if scene["foam"]["seed"] == 4:
        os._exit(3)  # the worker process dies, as on a segfault or under the OOM killer
    return synthetic_runner(scene, model)


def make_specs(seeds=SEEDS, model: str = "vertex") -> list[RunSpec]:
    return [
        RunSpec(
            load_scene(
                "quick", [f"foam.seed={seed}", f"effects.flow.velocity={0.01 * (seed + 1)}"]
            ),
            model,
        )
        for seed in seeds
    ]


def calls(folder: Path) -> list[str]:
    return sorted(path.name for path in folder.iterdir())


@pytest.fixture(scope="module")
def specs() -> list[RunSpec]:
    return make_specs()


@pytest.fixture(scope="module")
def reference(specs) -> list[dict]:
    """An uninterrupted in-process sweep (workers=1, no cache)."""
    return run_many(specs, workers=1, runner=synthetic_runner, progress=False)


@pytest.fixture(scope="module")
def pool_results(specs) -> list[dict]:
    results = run_many(specs, workers=2, runner=synthetic_runner, progress=False)
    assert results.stats.computed == len(specs)
    return results


@pytest.fixture
def call_log(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "calls"
    folder.mkdir()
    monkeypatch.setenv(CALL_LOG, str(folder))  # spawned workers inherit the environment
    return folder


def test_key_is_a_content_hash_of_scene_model_and_version(monkeypatch):
    scene = load_scene("quick")
    spec = RunSpec(scene, "vertex")
    expected = f"{scene.content_hash()}\nvertex\nfoamflow {sweep._version()}"
    assert spec.key == sha256(expected.encode()).hexdigest()
    # The same content reached another way (a dict round trip, another source) is the same run.
    assert RunSpec(resolve(scene.to_dict(), "elsewhere"), "vertex").key == spec.key
    assert RunSpec(scene, "potts").key != spec.key
    assert RunSpec(scene.with_overrides(["foam.seed=2"]), "vertex").key != spec.key
    monkeypatch.setattr(sweep, "_version", lambda: "99.0")
    assert RunSpec(scene, "vertex").key != spec.key  # a new version never reuses old results


def test_in_process_results_are_the_runner_values_in_spec_order(specs, reference):
    assert [summary["seed"] for summary in reference] == list(SEEDS)
    for spec, summary in zip(specs, reference, strict=True):
        assert summary == json_ready(synthetic_runner(spec.scene.to_dict(), "vertex"))
    assert reference[0]["lb_relative_velocity_stderr"] is None  # NaN reads back from JSON as null
    assert reference.stats.computed == len(specs) and reference.stats.cached == 0


def test_process_pool_gives_the_same_summaries_as_in_process(pool_results, reference):
    assert pool_results == reference


def test_dask_local_cluster_gives_the_same_summaries_as_the_pool(specs, pool_results):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2,
        processes=True,
        threads_per_worker=1,
        dashboard_address=None,
        host="127.0.0.1",
    ) as cluster:
        by_address = run_many(
            specs, scheduler=cluster.scheduler_address, runner=synthetic_runner, progress=False
        )
        with distributed.Client(cluster) as client:
            by_client = run_many(specs, scheduler=client, runner=synthetic_runner, progress=False)
            assert client.status == "running"  # a client we were given is left open
    assert by_address == pool_results
    assert by_client == pool_results
    assert by_address.stats.computed == len(specs)


def test_killed_sweep_resumes_with_only_the_missing_runs(tmp_path, call_log):
    # Ten runs of 0.3 s, killed once three are cached: seven runs (2.1 s) of headroom on a busy
    # machine before "midway" would fail.
    seeds = tuple(range(10))
    cache = tmp_path / "cache"
    code = (
        "import sys\n"
        "from compare.sweep import run_many\n"
        "from tests.compare.test_sweep import make_specs, slow_runner\n"
        "run_many(make_specs(range(10)), workers=1, cache_dir=sys.argv[1], runner=slow_runner,"
        " progress=False)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != CALL_LOG}
    child = subprocess.Popen([sys.executable, "-c", code, str(cache)], cwd=ROOT, env=env)
    try:
        deadline = time.monotonic() + 60
        while len(list(cache.glob("*.json"))) < 3:
            assert child.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline, "the sweep cached nothing within 60 s"
            time.sleep(0.02)
    finally:
        child.kill()
        child.wait()
    finished = sorted(cache.glob("*.json"))
    assert 3 <= len(finished) < len(seeds), "the sweep must be killed midway"
    for path in finished:  # atomic writes: every visible file is a complete record
        assert json.loads(path.read_text())["summary"]["model"] == "vertex"

    before = {path.name: path.stat().st_mtime_ns for path in finished}
    resumed = run_many(
        make_specs(seeds), workers=2, cache_dir=cache, runner=slow_runner, progress=False
    )
    missing = len(seeds) - len(finished)
    assert len(calls(call_log)) == missing
    assert (resumed.stats.cached, resumed.stats.computed) == (len(finished), missing)
    assert all(cache.joinpath(name).stat().st_mtime_ns == t for name, t in before.items())
    # An uninterrupted sweep of the same function of (seed, velocity), without the sleep.
    uninterrupted = run_many(make_specs(seeds), workers=1, runner=synthetic_runner, progress=False)
    assert resumed == uninterrupted


def test_repeated_sweep_computes_nothing_and_corrupt_files_are_recomputed(
    tmp_path, call_log, specs, reference
):
    cache = tmp_path / "cache"
    first = run_many(specs, workers=1, cache_dir=cache, runner=synthetic_runner, progress=False)
    assert first.stats.computed == len(specs)
    assert len(list(cache.glob("*.json"))) == len(specs)
    assert not list(cache.glob(".*.tmp"))  # temporary files were renamed into place

    again = run_many(specs, workers=1, cache_dir=cache, runner=synthetic_runner, progress=False)
    assert (again.stats.computed, again.stats.cached) == (0, len(specs))
    assert len(calls(call_log)) == len(specs)
    assert again == first == reference

    truncated = cache / f"{specs[1].key}.json"
    truncated.write_text(truncated.read_text()[:40])  # as if killed mid-write without atomicity
    foreign = cache / f"{specs[4].key}.json"
    record = json.loads(foreign.read_text())
    record["scene"]["foam"]["seed"] = 77  # a valid record, for another run
    foreign.write_text(json.dumps(record))
    with pytest.warns(CorruptCacheWarning, match="2 cache file") as caught:
        repaired = run_many(
            specs, workers=1, cache_dir=cache, runner=synthetic_runner, progress=False
        )
    assert len(caught) == 1  # reported once for the whole sweep
    assert sorted(repaired.stats.corrupt) == sorted([str(truncated), str(foreign)])
    assert (repaired.stats.computed, repaired.stats.cached) == (2, len(specs) - 2)
    assert repaired == reference
    assert len(calls(call_log)) == len(specs) + 2

    final = run_many(specs, workers=1, cache_dir=cache, runner=synthetic_runner, progress=False)
    assert (final.stats.computed, final.stats.corrupt) == (0, [])  # the files were rewritten


def test_failures_are_reported_once_after_the_others_finished_and_were_cached(
    tmp_path, specs, reference
):
    cache = tmp_path / "cache"
    with pytest.raises(SweepError) as raised:
        run_many(specs, workers=2, cache_dir=cache, runner=failing_runner, progress=False)
    error = raised.value
    assert [failure.key for failure in error.failures] == [specs[3].key]
    assert "ValueError: synthetic failure for seed 3" in str(error)
    assert specs[3].key[:12] in str(error)
    assert "failing_runner" in error.failures[0].traceback  # the worker's traceback came back
    assert (error.stats.computed, error.stats.failed) == (len(specs) - 1, 1)
    assert len(list(cache.glob("*.json"))) == len(specs) - 1

    fixed = run_many(specs, workers=1, cache_dir=cache, runner=synthetic_runner, progress=False)
    assert (fixed.stats.computed, fixed.stats.cached) == (1, len(specs) - 1)
    assert fixed == reference


def test_duplicate_specs_run_once(call_log):
    specs = make_specs((2, 2, 5, 2))
    results = run_many(specs, workers=1, runner=synthetic_runner, progress=False)
    assert len(calls(call_log)) == 2
    assert results.stats.total == 2
    assert results[0] == results[1] == results[3] and results[0] is not results[1]
    assert [summary["seed"] for summary in results] == [2, 2, 5, 2]


def test_progress_bar_counts_cached_runs_as_done(tmp_path, specs, capsys):
    cache = tmp_path / "cache"
    run_many(specs[:2], workers=1, cache_dir=cache, runner=synthetic_runner, progress=False)
    assert capsys.readouterr().err == ""
    run_many(specs, workers=1, cache_dir=cache, runner=synthetic_runner, progress=True)
    err = capsys.readouterr().err
    assert "2/6" in err  # shown at once: the two cached runs
    assert "6/6" in err


@pytest.mark.parametrize("workers", [0, -2, 1.5, "2", True])
def test_bad_workers_are_refused_by_name(specs, workers):
    with pytest.raises(SweepConfigError, match=r"--workers .* not allowed.*>= 1"):
        run_many(specs, workers=workers, runner=synthetic_runner, progress=False)


def test_scheduler_without_dask_names_the_option_and_the_extra(specs, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    with pytest.raises(
        SweepConfigError, match=r"--scheduler 'tcp://127.0.0.1:1'.*foamflow\[sweep\]"
    ):
        run_many(specs, scheduler="tcp://127.0.0.1:1", runner=synthetic_runner, progress=False)


def test_unpicklable_runner_and_bad_specs_are_refused(specs):
    with pytest.raises(SweepConfigError, match="runner .* picklable top-level function"):
        run_many(specs, workers=2, runner=lambda scene, model: {}, progress=False)
    with pytest.raises(SweepConfigError, match="RunSpec scene"):
        RunSpec(specs[0].scene.to_dict(), "vertex")
    with pytest.raises(SweepConfigError, match="expected a RunSpec"):
        run_many([("quick", "vertex")], workers=1, runner=synthetic_runner)


def test_default_runner_failure_names_the_bad_model(specs):
    # compare.api.run refuses the model before building anything, so this costs no simulation.
    with pytest.raises(SweepError, match=r"--model 'lattice-boltzmann' is not allowed"):
        run_many([RunSpec(specs[0].scene, "lattice-boltzmann")], workers=1, progress=False)


def test_unreachable_scheduler_is_a_clear_error(specs):
    dask = pytest.importorskip("dask")
    pytest.importorskip("distributed")
    # Nothing listens on the discard port; distributed retries until its connect timeout.
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        with pytest.raises(SweepConfigError, match=r"--scheduler 'tcp://127.0.0.1:9'.*not reach"):
            run_many(specs, scheduler="tcp://127.0.0.1:9", runner=synthetic_runner, progress=False)


def test_cli_options(monkeypatch, tmp_path):
    monkeypatch.setenv("FOAMFLOW_CACHE", str(tmp_path / "runs"))
    parser = argparse.ArgumentParser()
    sweep.add_sweep_arguments(parser)
    args = parser.parse_args(["--workers", "3", "--scheduler", "tcp://10.0.0.1:8786"])
    assert (args.workers, args.scheduler) == (3, "tcp://10.0.0.1:8786")
    assert args.cache_dir == tmp_path / "runs" and not args.no_cache
    assert parser.parse_args([]).workers is None  # all cores
    with pytest.raises(SystemExit):
        parser.parse_args(["--workers", "0"])


def test_a_dying_worker_fails_only_its_own_run(tmp_path, specs, reference):
    # A dead worker breaks the whole pool; the runs that were in flight are retried one by one,
    # so only the run that kills its worker again is reported.
    cache = tmp_path / "cache"
    with pytest.raises(SweepError, match="worker process died") as raised:
        run_many(specs, workers=2, cache_dir=cache, runner=crashing_runner, progress=False)
    assert [failure.key for failure in raised.value.failures] == [specs[4].key]
    assert raised.value.stats.computed == len(specs) - 1
    cached = run_many(specs[:4] + specs[5:], workers=1, cache_dir=cache, progress=False)
    assert cached.stats.computed == 0 and cached == reference[:4] + reference[5:]
