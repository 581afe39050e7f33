"""A run checkpointed midway and resumed in a fresh model continues bit for bit."""

import pickle

import numpy as np
import pytest

from vertex import PlateFriction, TimeStepRule, VertexModel

from .test_flow import T1, TERMS, foam_with_lb  # noqa: F401  (fixture)


def _model(mesh):
    return VertexModel(mesh, TERMS, PlateFriction(2.0 / 3.0), TimeStepRule(), T1, 0.6)


def test_resume_after_a_checkpoint_is_bit_identical(foam_with_lb):  # noqa: F811
    original = _model(foam_with_lb)
    original.run(4.0, 20)  # long enough for LB T1s at v0 = 0.6
    # The checkpoint survives serialisation, as it would on disk after a kill.
    saved = pickle.loads(pickle.dumps(original.checkpoint()))
    assert saved["t1_total"] > 0
    resumed = _model(foam_with_lb)
    resumed.restore(saved)
    expected = original.run(3.0, 15)
    got = resumed.run(3.0, 15)
    for column, values in expected.samples.items():
        assert np.array_equal(values, got.samples[column], equal_nan=True), column
    assert np.array_equal(original.mesh.positions, resumed.mesh.positions)
    assert original.state.steps == resumed.state.steps
    assert original.t1_events == resumed.t1_events


def test_restore_refuses_another_network(foam_with_lb):  # noqa: F811
    from .conftest import honeycomb

    other = VertexModel(honeycomb(6, 4), TERMS, PlateFriction(), TimeStepRule(), T1, 0.6)
    with pytest.raises(ValueError, match="same scene"):
        other.restore(_model(foam_with_lb).checkpoint())
