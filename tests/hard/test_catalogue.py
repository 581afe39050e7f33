"""The cheap hard cases of ``catalogue.toml``: invariants at every sample, an honest verdict, and
agreement with a safer setting where one exists.

Each case runs through the model's adapter with a probe in the checkpoint hook, which the adapter
calls after every sample with the live model:

- vertex: :func:`vertex.topology.check_topology` (degree 3, V - E + F = 0 on the torus, one
  closed cycle per bubble, positive areas summing to the box, no crossing films) and finite
  positions;
- Potts: the incremental caches equal a recount (``PottsState.consistency_errors``), every
  bubble is one connected piece (periodic labelling), the areas add up to the lattice exactly.

Then the verdict (:func:`compare.api.validity`) must be what the case expects, and an invalid
one must say why. Cases marked ``slow`` run with ``pytest -m validate tests/hard``.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from compare import api
from compare.analysis import MIGRATION_DISPLACEMENT, measure_window
from compare.foam.build import build_foam
from compare.scene import load_scene

CATALOGUE = tomllib.loads((Path(__file__).parent / "catalogue.toml").read_text())
BASE = CATALOGUE["base"]["overrides"]
CASES = CATALOGUE["case"]

# A migrating LB gains MIGRATION_DISPLACEMENT bubble sizes over the window (4 flow lengths
# here): (v_LB - v0) / v0 >= 0.5 / 4 = 0.125. Plug flow measured on quick over such windows:
# (v_LB - v0) / v0 = 0.008 .. 0.039 (the elastic lead still settling; epsilon 0.01 / 0.05 / 0.2:
# 0.015 / 0.018 / 0.008, safety 1 / 0.25: 0.0176 / 0.0175, P0 = 100 Pa: 0.039). Two settings of
# the same physics must agree within 0.05: 40 % of the migration signal, above that spread.
# (Over a window of 3 flow lengths the settling reached 0.08, too close to the signal.)
AGREEMENT = 0.05
assert AGREEMENT < MIGRATION_DISPLACEMENT / 4


class InvariantProbe:
    """Stands in for a Checkpointer: checks the live model after each sample."""

    def __init__(self, model: str) -> None:
        self.check = _vertex_problems if model == "vertex" else _potts_problems
        self.samples = 0
        self.problems: list[tuple[float, str]] = []

    def restore(self, model: Any) -> None:
        return None

    def after_sample(self, model: Any, time: float, adapter: Any = None) -> None:
        self.samples += 1
        problem = self.check(model)
        if problem:
            self.problems.append((time, problem))


def _vertex_problems(model: Any) -> str:
    from vertex.topology import check_topology

    if not np.isfinite(model.mesh.positions).all():
        return "non-finite vertex positions"
    try:
        check_topology(model.mesh)
    except ValueError as error:
        return str(error)
    return ""


def _potts_problems(model: Any) -> str:
    from potts.observables import max_component_count

    state = model.state
    stale = state.consistency_errors(model.lattice)
    if stale:
        return f"caches differ from a recount: {stale}"
    if int(state.area.sum()) != state.labels.size:
        return f"areas sum to {int(state.area.sum())}, the lattice has {state.labels.size} sites"
    if max_component_count(state.labels) != 1:
        return "a bubble is in more than one piece"
    return ""


def _run(model: str, overrides: list[str]):
    scene = load_scene("quick", [*BASE, *overrides])
    api.check_scene(scene, model)
    timed, _ = api.model_time_scene(scene, model)
    probe = InvariantProbe(model)
    run = api._adapter(model)(timed, build_foam(scene), checkpoints=probe)
    stats = measure_window(run, timed["run.transient"])
    verdict, reason = api.validity(run, stats)
    return run, stats, verdict or ("migrating" if stats.migrating else "plug"), reason, probe


def _marked(name: str):
    slow = CASES[name].get("slow", False)
    return pytest.param(name, marks=pytest.mark.validate if slow else ())


@pytest.mark.parametrize("name", [_marked(name) for name in sorted(CASES)])
def test_hard_case_keeps_its_invariants_and_its_verdict_is_honest(name):
    case = CASES[name]
    if case["expect"] == "refused":
        with pytest.raises(ValueError, match=re.escape(case["message"])):
            _run(case["model"], case["overrides"])
        return
    run, stats, verdict, reason, probe = _run(case["model"], case["overrides"])
    assert probe.samples >= 10, "too few samples were checked"
    assert probe.problems == []
    finite = run.trajectory[["time", "lb_x", "lb_y"]].to_numpy(float)
    assert np.isfinite(finite).all()
    if case["expect"] == "invalid":
        assert verdict == "invalid" and reason
        assert case.get("reason", "") in reason
    else:
        assert verdict in ("plug", "migrating"), reason
    if "box_crossings" in case:
        # The unwrapped LB path: it travels the box widths asked, and no sample jumps by more
        # than a tenth of a box (an unwrapping error would jump by a whole one).
        box = float(run.state.mesh.box[0]) * run.length_scale
        x = run.trajectory["lb_x"].to_numpy(float)
        assert (x[-1] - x[0]) / box >= case["box_crossings"]
        assert np.max(np.abs(np.diff(x))) < 0.1 * box
    if "safer" in case:
        _, safer, safer_verdict, _, _ = _run(case["model"], case["safer"])
        assert verdict == safer_verdict
        v0 = run.flow_velocity
        difference = (stats.lb_relative_velocity - safer.lb_relative_velocity) / v0
        assert abs(difference) < AGREEMENT
