"""One local pool kept across the batches of a command changes what is paid, not what is found.

A threshold search run with the kept pool and with a fresh pool per batch (the undecorated
``model_threshold.__wrapped__``, i.e. the code before issue 13) takes the same velocities and
gets the same verdicts and LB velocities, run for run; the kept workers are the same processes
from batch to batch and start later runs from the relaxed states in their memory.
"""

from __future__ import annotations

import os

from compare import experiments
from compare.experiments import SweepOptions
from compare.scene import load_scene
from compare.sweep import RunSpec, run_many
from compare.worker_pool import kept_pool

# Short vertex runs (3 flow lengths, 0.4 CPU s) for the process checks.
SHORT = ["run.duration=3.0", "run.transient=1.0", "run.samples=30"]
# A Potts search of 8 runs in levels of 2 seeds, from a bracket with both outcomes on the
# `quick` foam (migrating and plug runs at 0.05 pixel/MCS, a fit): several batches on 2 workers,
# about 1 CPU s a run. The search path is what is compared, not a converged threshold.
SEARCH = [
    "compare.max_runs=8",
    "compare.seeds_per_velocity=2",
    "compare.first_bracket='scene'",
    "compare.potts_bracket=[0.05, 0.3]",
]


def _comparable(threshold) -> list[tuple]:
    """Each run's v0, verdict, LB velocity and error (not its wall time), in search order."""
    return [
        (
            run.v0,
            run.migrating,
            run.lb_relative_velocity,
            run.stderr,
            run.details["verdict"],
            run.details["scene_hash"],
        )
        for run in threshold.runs
    ]


def test_kept_pool_threshold_search_is_the_fresh_pool_search_run_for_run():
    scene = load_scene("quick", SEARCH)
    options = SweepOptions(workers=2, progress=False)
    kept = experiments.model_threshold(scene, "potts", options)
    fresh = experiments.model_threshold.__wrapped__(scene, "potts", options)
    assert len(kept.runs) > 4  # more than the first batch: the pool was reused at least once
    assert {run.migrating for run in kept.runs} == {True, False}
    assert _comparable(kept) == _comparable(fresh)
    assert kept.measured == fresh.measured
    if kept.measured:
        assert kept.v_threshold == fresh.v_threshold and kept.interval == fresh.interval


def process_id_runner(scene: dict, model: str) -> dict:
    """Which worker process ran this, and where its relaxed state came from."""
    from compare.api import run
    from compare.scene import resolve

    summary = run(resolve(scene), model).summary
    return {"pid": os.getpid(), "relax": summary["relax"]["reused"], "v0": summary["v0"]}


def _batch(velocities) -> list[RunSpec]:
    return [
        RunSpec(load_scene("quick", [*SHORT, f"effects.flow.velocity={v}"]), "vertex")
        for v in velocities
    ]


def _two_batches() -> tuple[list[dict], list[dict]]:
    first = run_many(_batch((0.02, 0.03)), workers=2, runner=process_id_runner, progress=False)
    second = run_many(_batch((0.04, 0.05)), workers=2, runner=process_id_runner, progress=False)
    return first, second


def test_kept_workers_are_the_same_processes_and_reuse_their_relaxed_foams():
    """No run cache: the relaxed state lives only in a worker's memory. With the pool kept both
    workers of the second batch already hold the foam (each relaxed it in the first batch);
    with a pool per batch every run relaxes again in a new process."""
    with kept_pool():
        first, second = _two_batches()
    pids = {r["pid"] for r in first + second}
    assert len(pids) <= 2 and os.getpid() not in pids
    # Which worker takes which run is the operating system's choice: a run of the second batch
    # reuses the foam exactly when its worker relaxed it in the first.
    earlier = {r["pid"] for r in first}
    assert [r["relax"] for r in second] == [
        "memory" if r["pid"] in earlier else "computed" for r in second
    ]
    assert "memory" in [r["relax"] for r in second]
    first, second = _two_batches()
    assert not {r["pid"] for r in first} & {r["pid"] for r in second}
    assert [r["relax"] for r in first + second] == ["computed"] * 4
