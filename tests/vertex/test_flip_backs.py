"""Flip-backs (T1s undone straight away): the detector, the refractory T1 rule, the issue's runs.

The scene-level tests run the four runs of issue 15 shortened to 2 flow lengths, to keep each to
a few seconds (the full runs are 20 flow lengths, ``FOAMFLOW_VALIDATE=full``;
docs/t1-flip-backs.md has their numbers). The paper's rule already chatters in those first 2
flow lengths (measured: 8 of 12 T1s flip back at v0 = 0.1 and 0.05 m/s, 50 of 54 at P0 = 2000 Pa,
194 of 214 at P0 = 4000 Pa), so the shortened runs still test the rule.
"""

from __future__ import annotations

import json
import os

import numpy as np
import pandas as pd
import pytest

import compare
from compare.cli import main
from vertex import GasPressure, LineTension, PlateFriction, T1Settings, TimeStepRule
from vertex.flip_backs import FLIP_BACK_WINDOW, find_flip_backs, most_flips_of_one_edge
from vertex.flow import walk_line
from vertex.geometry import face_first_half_edges
from vertex.integrate import Stepper
from vertex.reference import reference_step
from vertex.t1_rule import NewEdges

from .conftest import honeycomb, perturbed


def _events(rows):
    """(time, a, b, c, d) rows -> the detector's five arrays."""
    return [np.array(column) for column in zip(*rows, strict=True)]


def test_detector_on_a_synthetic_event_table():
    # Bubbles 0-1 lose contact and 2-3 gain it; then the same four bubbles go back, etc.
    rows = [
        (0.00, 0, 1, 2, 3),  # 0: makes 2-3
        (0.01, 3, 2, 1, 0),  # 1: undoes 0 (pairs in either order)
        (0.02, 1, 0, 3, 2),  # 2: undoes 1 (re-makes 2-3)
        (0.03, 4, 5, 6, 7),  # 3: elsewhere
        (0.50, 6, 7, 4, 5),  # 4: restores 4-5 but 0.47 after 3: outside the window
        (0.51, 2, 3, 0, 8),  # 5: breaks 2-3 (made by 2) but makes 0-8, not 0-1: no undo
        (0.52, 0, 8, 2, 3),  # 6: undoes 5
    ]
    undoes = find_flip_backs(*_events(rows), window=FLIP_BACK_WINDOW)
    assert undoes.tolist() == [-1, 0, 1, -1, -1, -1, 5]
    # A wider window turns event 4 into an undo of event 3.
    assert find_flip_backs(*_events(rows), window=0.5)[4] == 3
    assert most_flips_of_one_edge(np.array([3, 7, 3, 3, -1])) == 3
    assert most_flips_of_one_edge(np.array([], dtype=np.int64)) == 0


def test_detector_refuses_unordered_times_and_a_negative_window():
    rows = [(0.2, 0, 1, 2, 3), (0.1, 2, 3, 0, 1)]
    with pytest.raises(ValueError, match="increasing order"):
        find_flip_backs(*_events(rows))
    with pytest.raises(ValueError, match="window"):
        find_flip_backs(*_events(rows[:1]), window=-1.0)


def test_t1_settings_refuse_an_unknown_rule():
    with pytest.raises(ValueError, match="rule = 'sticky'"):
        T1Settings(rule="sticky")
    with pytest.raises(ValueError, match="refractory_time"):
        T1Settings(refractory_time=0.0)


def test_hold_removes_only_the_shortening_rate():
    # One edge along x from vertex 0 to 1, closing at rate 2; vertex 1 also slides along y.
    memory = NewEdges(np.array([0]), np.array([0.0]))
    vectors = np.array([[0.1, 0.0]])
    ends = np.array([[0, 1]])
    velocity = np.array([[1.0, 0.0], [-1.0, 0.5]])
    memory.hold(np.array([0]), vectors, ends, velocity, np.zeros(2, dtype=bool))
    assert velocity[1, 0] - velocity[0, 0] == pytest.approx(0.0)  # no closing left
    assert velocity[:, 1].tolist() == [0.0, 0.5]  # the sliding is kept
    assert velocity[:, 0].sum() == pytest.approx(0.0)  # shared equally: the mean is kept
    # With vertex 0 driven (the line L), all of the correction goes to vertex 1.
    velocity = np.array([[1.0, 0.0], [-1.0, 0.5]])
    memory.hold(np.array([0]), vectors, ends, velocity, np.array([True, False]))
    assert velocity.tolist() == [[1.0, 0.0], [1.0, 0.5]]


def test_refractory_step_numba_equals_numpy_reference():
    """The rule is shared NumPy, the step numba: both steps stay equal to 1e-12 with the rule on,
    over steps where new edges are protected and held (as the test asserts it saw)."""
    terms = (LineTension(1.0), GasPressure(100.0))
    mesh = perturbed(honeycomb(8, 6), 0.08, seed=5)
    mesh.target_area[20] = 3.0  # strong forces; epsilon 0.45 so T1s happen in the compared steps
    other = mesh.copy()
    first, other_first = face_first_half_edges(mesh), face_first_half_edges(other)
    line = walk_line(mesh, 10.0)
    friction, rule = PlateFriction(2.0 / 3.0), TimeStepRule()
    t1 = T1Settings(0.45, 1.2, "all", rule="refractory", refractory_time=0.05)
    stepper = Stepper(mesh, terms, friction, rule, t1, flow_velocity=0.3)
    memory = NewEdges()
    flips = protected_steps = 0
    for _ in range(150):
        fast = stepper.step(mesh, first, line)
        slow = reference_step(other, other_first, terms, friction, rule, t1, 0.3, line, memory)
        assert fast.dt == pytest.approx(slow.dt, rel=1e-12)
        assert [r.edge for r in fast.t1_records] == [r.edge for r in slow.t1_records]
        assert np.array_equal(stepper.new_edges.edges, memory.edges)
        flips += sum(not r.refused for r in fast.t1_records)
        protected_steps += bool(memory.edges.size)
        assert np.max(np.abs(mesh.positions - other.positions)) < 1e-12
    assert np.array_equal(mesh.half_edge_next, other.half_edge_next)
    assert flips >= 1 and protected_steps >= 10


# --------------------------------------------------------------------------- the issue's runs

ISSUE_RUNS = {
    "v0 = 0.1": ["effects.flow.velocity=0.1"],
    "v0 = 0.05": ["effects.flow.velocity=0.05"],
    "P0 = 2000": ["effects.flow.velocity=0.05", "effects.pressure.reference_pressure=2000"],
    "P0 = 4000, v0 = 0.03": [
        "effects.flow.velocity=0.03",
        "effects.pressure.reference_pressure=4000",
    ],
    # A stiff gas (10x the scene's P0) on the small foam, where it is affordable.
    "stiff gas, quick": [
        "effects.flow.velocity=0.05",
        "effects.pressure.reference_pressure=10000",
    ],
}
FULL = os.environ.get("FOAMFLOW_VALIDATE") == "full"
SHORT = [] if FULL else ["run.duration=2", "run.transient=1", "run.samples=40"]


def _run(name, rule):
    scene = "quick" if "quick" in name else "default"
    overrides = [*ISSUE_RUNS[name], *SHORT, f"effects.t1.rule={rule}"]
    return compare.run(scene, "vertex", overrides=overrides)


@pytest.mark.parametrize("name", list(ISSUE_RUNS))
def test_refractory_rule_does_not_chatter(name):
    """At most 5 % of the T1s flip back, and no edge flips more than 2 times per flow length.

    5 %: "a few per cent" of the issue; the paper's rule is at 57 % to 93 % on the full runs.
    2 per flow length: "a few" of the issue; the full refractory runs measured at most 2 flips
    of one edge in 20 flow lengths, the paper's rule up to 3607.
    """
    summary = _run(name, "refractory").summary
    t1s = summary["t1_total"]
    # Not vacuous: 2 to 4 T1s measured in these 2 flow lengths. After the driven line's tie fix
    # (issue 11, vertex/flow.py) the stiff-gas quick run makes 1 T1 in 2 (and in 4) flow lengths:
    # it then checks the chatter bounds and the valid network, not the flip-back fraction.
    assert t1s >= (1 if "quick" in name else 2)
    assert summary["t1_flip_backs"] <= 0.05 * t1s, summary["t1_flip_backs"]
    assert summary["t1_most_flips_of_one_edge"] <= 2 * summary["scene"]["run"]["duration"]
    assert summary["network_invalid_at"] is None
    assert summary["t1_in_window_raw"] >= summary["t1_in_window"]


def test_paper_rule_flip_backs_are_detected(tmp_path, capsys):
    """The counter sees the chatter the issue reported (so the test above can fail), in the files
    and the line that ``foam run`` writes."""
    out = tmp_path / "paper"
    overrides = [*ISSUE_RUNS["P0 = 2000"], *SHORT, "effects.t1.rule=paper"]
    assert (
        main(
            [
                "run",
                "default",
                "--quiet",
                "--out",
                str(out),
                *sum((["--set", o] for o in overrides), []),
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    events = pd.read_csv(out / "t1_events.csv")
    assert summary["t1_flip_backs"] >= 0.5 * summary["t1_total"] > 0
    assert f"{summary['t1_flip_backs']} of the T1s flip straight back" in capsys.readouterr().out
    assert events["flip_back"].sum() == summary["t1_flip_backs"]
    undone = events["undoes"][events["flip_back"]].to_numpy()
    # Every flip-back restores the four bubbles of the T1 it undoes, on the same edge.
    assert np.array_equal(events["edge"].to_numpy()[undone], events["edge"][events["flip_back"]])
    assert summary["t1_net"] <= summary["t1_total"] - summary["t1_flip_backs"]
    assert summary["t1_lb_in_window"] <= summary["t1_lb_in_window_raw"]
