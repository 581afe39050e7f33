"""A run from a cached relaxed state is the run that relaxes itself, bit for bit."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from compare import api, relaxed
from compare.relaxed import FOLDER_ENV, fingerprint

SHORT = ["run.duration=3.0", "run.transient=1.0", "run.samples=30"]


def _run(model: str, v0: float):
    velocity = v0 if model == "vertex" else v0 * 2.0  # pixel/MCS for the Potts model
    return api.run("quick", model, [*SHORT, f"effects.flow.velocity={velocity!r}"])


def _same_run(a, b) -> None:
    pd.testing.assert_frame_equal(a.trajectory, b.trajectory, check_exact=True)
    pd.testing.assert_frame_equal(a.t1_events, b.t1_events, check_exact=True)
    skip = {"wall_seconds", "relax", "relax_reused"}
    left = {k: v for k, v in a.summary.items() if k not in skip}
    right = {k: v for k, v in b.summary.items() if k not in skip}
    assert left == right


@pytest.mark.parametrize("model", ["vertex", "potts"])
def test_reused_relaxation_gives_the_same_run(model, tmp_path, monkeypatch):
    """The relaxation does not depend on v0: a run at v0 = 0.04 from the state a run at 0.02
    relaxed (memory, then a fresh process's view: disk only) equals the one that relaxes."""
    source = (lambda r: r.summary["relax"]["reused"]) if model == "vertex" else None
    source = source or (lambda r: r.summary["relax_reused"])
    monkeypatch.delenv(FOLDER_ENV, raising=False)
    relaxed.clear_memory()
    fresh = _run(model, 0.04)  # relaxes itself, no folder
    assert source(fresh) == "computed"
    relaxed.clear_memory()
    monkeypatch.setenv(FOLDER_ENV, str(tmp_path))
    assert source(_run(model, 0.02)) == "computed"
    assert len(list(tmp_path.glob("*.npz"))) == 1
    from_memory = _run(model, 0.04)
    assert source(from_memory) == "memory"
    _same_run(fresh, from_memory)
    relaxed.clear_memory()
    from_disk = _run(model, 0.04)
    assert source(from_disk) == "disk"
    _same_run(fresh, from_disk)


def test_corrupt_state_file_is_recomputed(tmp_path, monkeypatch):
    """A truncated or foreign file is never trusted: the state is relaxed again and rewritten."""
    monkeypatch.setenv(FOLDER_ENV, str(tmp_path))
    relaxed.clear_memory()
    first = _run("vertex", 0.03)
    (path,) = tmp_path.glob("*.npz")
    path.write_bytes(path.read_bytes()[:100])
    relaxed.clear_memory()
    again = _run("vertex", 0.03)
    assert again.summary["relax"]["reused"] == "computed"
    _same_run(first, again)
    relaxed.clear_memory()
    assert _run("vertex", 0.03).summary["relax"]["reused"] == "disk"


def test_fingerprint_sees_every_byte_and_type():
    """One ulp in one array entry, a dtype or a field value changes the key; equal inputs do not."""
    positions = np.linspace(0.0, 1.0, 1000)
    bumped = positions.copy()
    bumped[517] = np.nextafter(bumped[517], 2.0)
    assert fingerprint(positions, 1.0) == fingerprint(positions.copy(), 1.0)
    assert fingerprint(positions) != fingerprint(bumped)
    assert fingerprint(positions) != fingerprint(positions.astype(np.float32))
    assert fingerprint(1) != fingerprint(1.0)
    assert fingerprint({"a": 1e-9}) != fingerprint({"a": 1.0000000000000002e-9})
    with pytest.raises(TypeError, match="cannot fingerprint"):
        fingerprint(object())


def test_reuse_off_relaxes_every_time_and_keeps_nothing(tmp_path, monkeypatch):
    """$FOAMFLOW_RELAXED_REUSE=0 (the time-to-answer benchmark's baseline): each call relaxes,
    nothing is written or remembered; with reuse on, the second call reads the first's state."""
    calls = []

    def relax():
        calls.append(1)
        return {"x": np.arange(3.0) * len(calls)}, {"steps": len(calls)}

    monkeypatch.setenv(FOLDER_ENV, str(tmp_path))
    monkeypatch.setenv(relaxed.REUSE_ENV, "0")
    relaxed.clear_memory()
    sources = [relaxed.relaxed_state("k", relax)[2] for _ in range(2)]
    assert sources == ["computed", "computed"] and len(calls) == 2
    assert not list(tmp_path.glob("*.npz"))
    monkeypatch.delenv(relaxed.REUSE_ENV)
    first = relaxed.relaxed_state("k", relax)
    second = relaxed.relaxed_state("k", relax)
    assert (first[2], second[2], len(calls)) == ("computed", "memory", 3)
    assert np.array_equal(first[0]["x"], second[0]["x"])
