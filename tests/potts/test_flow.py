"""Acceptance 8: plug flow below the threshold, large-bubble migration above it.

Regime found at neighbour order 4, T = 1, J = 1, lambda = 1, connectivity on, flux feedback
(scan on the default-sized foam: 24 x 14 bubbles of 100 pixels, LB = 20 merged bubbles, 6000 MCS
after 300; (v_LB - v0)/v0 from the last 3600 MCS):

====== ====================== ===================== =====================
v0     LB-foam displacement   LB neighbour changes  (v_LB - v0)/v0
====== ====================== ===================== =====================
0.003  saturates at ~1.5 px   0                     0 (plug)
0.01   creeps 2 -> 5 px       2                     ~0.04 (at threshold)
0.02   grows 3 -> 16 px       9                     0.14
0.04   grows 6 -> 75 px       50                    0.42
0.08   grows 16 -> 103 px     132                   0.25
0.15   grows 43 -> 337 px     225                   0.35
====== ====================== ===================== =====================

so v_th ~ 0.01 pixel/MCS (force f ~ 0.03 J/pixel^3). At the physics-notes temperature T = 0.5 the
order-4 foam is frozen (small-bubble velocity 8e-4 pixel/MCS at f = 0.03): order 4 needs about
twice the order-2 temperature for the same boundary mobility. The CI configuration (12 x 8
bubbles of 60 pixels, LB = 7) keeps the same two velocities well on either side: 0.003 and 0.15.
``FOAMFLOW_VALIDATE=full`` runs the default-sized foam at 0.003 and 0.04.
"""

import os

import numpy as np
import pytest

from potts.model import PottsModel, PottsParameters

from .foams import hexagonal_foam, merge_bubbles

FULL = os.environ.get("FOAMFLOW_VALIDATE") == "full"
# (columns, rows, pixels per bubble, merged bubbles, plug v0, migration v0, window MCS)
CONFIGURATION = (24, 14, 100, 20, 0.003, 0.04, 6000) if FULL else (12, 8, 60, 7, 0.003, 0.15, 1500)


def _relative_motion(v0):
    columns, rows, pixels, merged, *_, window = CONFIGURATION
    labels = hexagonal_foam(columns, rows, pixels)
    ny, nx = labels.shape
    labels = merge_bubbles(labels, (0.3 * nx, 0.5 * ny), merged)
    parameters = PottsParameters(temperature=1.0, flow_velocity=v0, mobility_estimate=0.3)
    model = PottsModel(labels, parameters, seed=1)
    model.run(300, sample_every=None)  # the elastic transient of the LB
    samples = [model.sample(), *model.run(window, sample_every=10)]
    relative = np.array([s["lb_x"] - s["mean_foam_x"] for s in samples])
    time = np.array([s["time"] for s in samples])
    blocks = np.array_split(np.arange(len(samples)), 10)
    velocity = np.array(
        [(relative[b[-1]] - relative[b[0]]) / (time[b[-1]] - time[b[0]]) for b in blocks]
    )
    # Reverted film flickers (also seen at rest) are not neighbour changes: confirmed ones only.
    changes = np.array([c.time for c in model.confirmed_changes() if 0 in (c.bubble_a, c.bubble_b)])
    changes = changes[changes > time[0]]
    blocks_with_changes = sum(
        np.any((changes > time[b[0]]) & (changes <= time[b[-1]])) for b in blocks
    )
    foam_velocity = (samples[-1]["mean_foam_x"] - samples[0]["mean_foam_x"]) / window
    return velocity, changes.size, blocks_with_changes, foam_velocity


@pytest.mark.validate
def test_plug_flow_below_threshold():
    v0 = CONFIGURATION[4]
    velocity, changes, _, foam_velocity = _relative_motion(v0)
    error = velocity.std(ddof=1) / np.sqrt(velocity.size)
    assert foam_velocity == pytest.approx(v0, rel=0.1)  # the flux is imposed
    assert abs(velocity.mean()) < 3 * error  # the LB moves with the foam
    assert changes == 0  # and keeps its neighbours


@pytest.mark.validate
def test_large_bubble_migrates_above_threshold():
    v0 = CONFIGURATION[5]
    velocity, changes, blocks_with_changes, foam_velocity = _relative_motion(v0)
    error = velocity.std(ddof=1) / np.sqrt(velocity.size)
    assert foam_velocity == pytest.approx(v0, rel=0.05)
    assert velocity.mean() > 3 * error  # the LB runs ahead of the foam
    assert velocity.mean() > 0.05 * v0
    assert changes >= 10 and blocks_with_changes >= 5  # recurring neighbour changes
