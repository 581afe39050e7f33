"""Faults in sweeps: workers that really die (``os._exit`` in a spawn pool), and a cache that
keeps its first complete result of a run.

The runners are synthetic (milliseconds) and top-level, so spawned workers can import them; they
count their calls with one file per call in a folder named by an environment variable, which the
workers inherit.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from compare.cache import RunCache
from compare.scene import load_scene
from compare.sweep import RunSpec, SweepError, run_many
from compare.worker_pool import kept_pool

CALLS = "FOAMFLOW_TEST_FAULT_CALLS"
DOOMED_SEED = 2


def _log_call(scene: dict) -> int:
    """Leave one file per call; return how many calls this seed had before this one."""
    folder = Path(os.environ[CALLS])
    seed = scene["foam"]["seed"]
    before = len(list(folder.glob(f"{seed}-*")))
    (folder / f"{seed}-{uuid.uuid4().hex}").touch()
    return before


def _summary(scene: dict, model: str) -> dict:
    return {"model": model, "seed": scene["foam"]["seed"], "verdict": "plug", "migrating": False}


def dies_once_runner(scene: dict, model: str) -> dict:
    if _log_call(scene) == 0 and scene["foam"]["seed"] == DOOMED_SEED:
        os._exit(9)  # the worker dies on its first attempt only (a transient out-of-memory)
    return _summary(scene, model)


def always_dies_runner(scene: dict, model: str) -> dict:
    _log_call(scene)
    if scene["foam"]["seed"] == DOOMED_SEED:
        os._exit(9)
    return _summary(scene, model)


def _specs(seeds=(0, 1, 2, 3)) -> list[RunSpec]:
    return [RunSpec(load_scene("quick", [f"foam.seed={seed}"]), "vertex") for seed in seeds]


@pytest.fixture
def calls(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "calls"
    folder.mkdir()
    monkeypatch.setenv(CALLS, str(folder))
    return folder


def _attempts(calls: Path, seed: int) -> int:
    return len(list(calls.glob(f"{seed}-*")))


def test_a_worker_that_dies_once_is_retried_and_its_run_succeeds(calls, tmp_path):
    specs = _specs()
    results = run_many(specs, workers=2, runner=dies_once_runner, progress=False)
    assert [r["seed"] for r in results] == [0, 1, 2, 3]
    assert results.stats.failed == 0 and results.stats.computed == 4
    assert _attempts(calls, DOOMED_SEED) == 2


def test_a_worker_that_dies_twice_is_reported_failed_in_the_results(calls, tmp_path):
    specs, cache = _specs(), tmp_path / "cache"
    results = run_many(
        specs, workers=2, cache_dir=cache, runner=always_dies_runner, progress=False,
        on_failure="report",
    )  # fmt: skip
    assert _attempts(calls, DOOMED_SEED) == 2  # the first attempt and one retry, no more
    failed = results[DOOMED_SEED]
    assert failed["verdict"] == "failed" and failed["failed"] and not failed["migrating"]
    assert "worker process died" in failed["invalid_reason"]
    assert [f.key for f in results.stats.failures] == [specs[DOOMED_SEED].key]
    assert all(r["verdict"] == "plug" for i, r in enumerate(results) if i != DOOMED_SEED)
    # Only the finished runs are cached: the failure is not, and is tried again next time.
    assert sorted(p.stem for p in cache.glob("*.json")) == sorted(
        s.key for i, s in enumerate(specs) if i != DOOMED_SEED
    )
    # The default raises once every other run is done; the finished ones come from the cache.
    # (Two runs left, the doomed one and a new one: a single run left would run in this
    # process, not in a pool, and its death would end the sweep itself.)
    doomed = specs + _specs((DOOMED_SEED + 10,))
    with pytest.raises(SweepError, match="worker process died") as raised:
        run_many(doomed, workers=2, cache_dir=cache, runner=always_dies_runner, progress=False)
    assert raised.value.stats.cached == 3 and raised.value.stats.failed == 1


def test_in_a_kept_pool_a_dead_worker_is_retried_once_and_later_batches_still_run(calls):
    """The pool kept across batches (every foam command) handles a death as a pool per batch
    does: one retry alone, then failed; the broken pool is replaced for the next batch."""
    with kept_pool():
        # A transient death (the first attempt of seed 2): its retry succeeds.
        results = run_many(_specs(), workers=2, runner=dies_once_runner, progress=False)
        assert [r["seed"] for r in results] == [0, 1, 2, 3] and results.stats.failed == 0
        assert _attempts(calls, DOOMED_SEED) == 2
        # A run that kills every worker: tried once more alone, then reported failed.
        doomed = run_many(
            _specs((DOOMED_SEED, 9)), workers=2, runner=always_dies_runner, progress=False,
            on_failure="report",
        )  # fmt: skip
        assert _attempts(calls, DOOMED_SEED) == 4
        assert [r["verdict"] for r in doomed] == ["failed", "plug"]
        assert "worker process died" in doomed[0]["invalid_reason"]
        # The broken pool was replaced: the next batch runs, each run once.
        later = run_many(_specs((4, 5, 6)), workers=2, runner=always_dies_runner, progress=False)
        assert [r["seed"] for r in later] == [4, 5, 6] and later.stats.failed == 0
    assert all(_attempts(calls, seed) == 1 for seed in (4, 5, 6))


def test_a_complete_cached_result_is_never_overwritten(tmp_path):
    cache = RunCache(tmp_path)
    spec = _specs((5,))[0]
    scene = spec.scene.to_dict()
    complete = {"verdict": "plug", "lb_relative_velocity": 0.01, "migrating": False}
    assert cache.store(spec.key, scene, "vertex", complete) == complete
    first = cache.path(spec.key).read_text()
    partial = {"verdict": "plug"}  # e.g. from a sweep that computed the same run at once
    assert cache.store(spec.key, scene, "vertex", partial) == complete
    assert cache.path(spec.key).read_text() == first
    assert not list(tmp_path.glob(".*.tmp"))
    # A corrupt file is no complete result: it is replaced.
    cache.path(spec.key).write_text('{"format": 1, "summ')
    assert cache.store(spec.key, scene, "vertex", partial) == partial
    assert json.loads(cache.path(spec.key).read_text())["summary"] == partial


def racing_runner(scene: dict, model: str) -> dict:
    """Another sweep finishes the same run first (writing the cache), then this one returns
    less."""
    spec = RunSpec(load_scene("quick", ["foam.seed=7"]), model)
    complete = {"verdict": "migrating", "migrating": True, "lb_relative_velocity": 0.02}
    RunCache(os.environ["FOAMFLOW_TEST_CACHE"]).store(spec.key, scene, model, complete)
    return {"verdict": "plug"}


def test_a_sweep_returns_the_cached_result_that_was_there_first(tmp_path, monkeypatch):
    monkeypatch.setenv("FOAMFLOW_TEST_CACHE", str(tmp_path))
    specs = _specs((7,))
    results = run_many(specs, workers=1, cache_dir=tmp_path, runner=racing_runner, progress=False)
    assert results[0]["verdict"] == "migrating"
    stored = json.loads(RunCache(tmp_path).path(specs[0].key).read_text())
    assert stored["summary"] == results[0]


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` and that have not ended (zombies count as ended)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # it ended meanwhile
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def _running(pids: list[int]) -> list[int]:
    alive = []
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(pid)
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc (Linux)")
def test_sigterm_during_a_threshold_search_stops_the_workers_and_leaves_no_temporary(tmp_path):
    """SIGTERM reaches only the parent: it must unwind like Ctrl-C (exit status 130), stop the
    kept pool's workers instead of leaving them running, and leave no half-written folder."""
    out, cache = tmp_path / "out" / "threshold", tmp_path / "cache"
    arguments = ["threshold", "quick", "--model", "vertex", "--workers", "2", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    process = subprocess.Popen(
        [sys.executable, "-m", "compare", *arguments, "--cache-dir", str(cache)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 180
    # Once a run is cached the workers are busy with the next ones.
    while not list(cache.glob("*.json")) and process.poll() is None:
        assert time.monotonic() < deadline, "no run finished in 180 s"
        time.sleep(0.05)
    workers = _children(process.pid)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and "interrupted (signal 15)" in stderr
    deadline = time.monotonic() + 10
    while _running(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert workers and not _running(workers)
    assert not out.exists() and not list(tmp_path.glob("out/.*"))  # no temporary output
    assert not [p.name for p in cache.rglob(".*")]  # no temporary run or relaxed-state file
