"""Physics of the CPM foam: area fluctuations, Laplace law, round bubbles, drift-free rest, flux.

Temperatures: at neighbour order 4 a flat-facet copy costs 4 J (order 2: 2 J), so the order-4
foam is frozen at the order-2 temperatures of physics-notes (T = 0.5 gives a small-bubble
mobility of ~0.03 pixel/MCS per unit f, T = 1 gives ~0.25). The tests use T = 1 to 2.
"""

import numpy as np
import pytest

from potts.model import PottsModel, PottsParameters
from potts.observables import bubble_sites

from .foams import disc, hexagonal_foam, merge_bubbles


def _block_mean_and_error(values, blocks=10):
    """Mean of ``values`` and its standard error from ``blocks`` contiguous block means."""
    means = np.array([b.mean() for b in np.array_split(np.asarray(values), blocks)])
    return means.mean(), means.std(ddof=1) / np.sqrt(blocks)


@pytest.mark.parametrize("temperature", [2.0, 4.0, 8.0])
def test_area_variance_is_temperature_over_two_lambda(temperature):
    """Acceptance 3: var(a) = T / (2 lambda) over a 4x range of T / lambda (area term alone).

    With the total area fixed, n Gaussian areas constrained to a fixed sum each have variance
    (T / 2 lambda)(1 - 1/n); measured ratios 1.003, 0.990, 1.010 (statistical error ~1-2 %).
    """
    labels = hexagonal_foam(4, 4, 100)
    parameters = PottsParameters(temperature=temperature, boundary_energy=None, area_stiffness=1.0)
    model = PottsModel(labels, parameters, seed=1)
    model.run(100)
    excess = []
    for _ in range(600):
        model.run(1, sample_every=None)
        excess.append(model.state.area - model.target_area)
    excess = np.array(excess)
    n = model.state.n_bubbles
    predicted = temperature / 2.0 * (1 - 1 / n)
    assert excess.var() == pytest.approx(predicted, rel=0.05)


def _two_bubble_model(radius, box, angle=0.0, aspect=1.0, seed=2):
    labels = disc((box, box), radius, angle=angle, aspect=aspect)
    return PottsModel(labels, PottsParameters(temperature=2.0, area_stiffness=0.1), seed=seed)


def test_laplace_pressure_scales_as_one_over_radius():
    """Acceptance 4b: (P_in - P_out) R is the same for R = 8, 16, 32 (a 4x range).

    lambda = 0.1 keeps the pressure signal large against the area noise (it shifts the bubble
    area by ~2 pixels only). Measured (T = 2, order 4): Delta P R = 11.8, 11.7, 12.1, an effective
    line tension ~12 J per pixel, close to the T = 0 flat value 11 J of physics-notes.
    """
    products = []
    for radius in (8, 16, 32):
        model = _two_bubble_model(radius, 4 * radius + 32)
        model.run(300, sample_every=None)
        jumps = []
        for _ in range(3000 * radius // 8):  # longer for larger bubbles: slower area noise
            model.run(1, sample_every=None)
            pressure = model.pressures()
            jumps.append(pressure[1] - pressure[0])
        mean, error = _block_mean_and_error(jumps)
        assert error < 0.03 * mean
        products.append(mean * radius)
    assert max(products) / min(products) < 1.10, products
    assert 9.0 < np.mean(products) < 14.0


@pytest.mark.parametrize("angle", [0.0, np.pi / 8, np.pi / 4])
def test_relaxed_bubble_is_round_whatever_its_orientation(angle):
    """Acceptance 4a: an ellipse of axis ratio 1.6 relaxes to aspect ratio < 1.05.

    The aspect ratio is taken from the time-averaged second-moment tensor: at T = 2 single
    snapshots of an R = 10 bubble fluctuate by 5-15 %. Measured: 1.016, 1.012, 1.033.
    """
    model = _two_bubble_model(10, 64, angle=angle, aspect=1.6)
    start = np.linalg.eigvalsh(np.cov(bubble_sites(model.state, 1).T))
    assert np.sqrt(start[1] / start[0]) > 1.5
    model.run(1500, sample_every=None)
    tensor = np.zeros((2, 2))
    for _ in range(400):
        model.run(5, sample_every=None)
        tensor += np.cov(bubble_sites(model.state, 1).T)
    eigenvalues = np.linalg.eigvalsh(tensor)
    assert np.sqrt(eigenvalues[1] / eigenvalues[0]) < 1.05


def _foam_with_large_bubble(columns=12, rows=8, pixels=60, merged=7):
    labels = hexagonal_foam(columns, rows, pixels)
    ny, nx = labels.shape
    return merge_bubbles(labels, (0.3 * nx, 0.5 * ny), merged)


def test_zero_drive_gives_zero_mean_velocities():
    """Acceptance 5: without the drive, foam and LB velocities are 0 within 3 standard errors."""
    model = PottsModel(_foam_with_large_bubble(), PottsParameters(temperature=1.0), seed=5)
    assert model.term("drive") is None and model.large_bubble == 0
    model.run(200)
    samples = model.run(3000, sample_every=10)
    for key in ("mean_foam_vx", "mean_foam_vy", "lb_vx", "lb_vy"):
        mean, error = _block_mean_and_error([s[key] for s in samples])
        assert error > 0 and abs(mean) < 3 * error, (key, mean, error)


def test_feedback_imposes_the_flux():
    """The steered force makes the mean small-bubble velocity v0 (pixels/MCS) within 3 %."""
    v0 = 0.05
    parameters = PottsParameters(temperature=1.0, flow_velocity=v0, mobility_estimate=0.3)
    model = PottsModel(_foam_with_large_bubble(), parameters, seed=6)
    model.run(300)
    start = model.sample()
    samples = model.run(1000, sample_every=10)
    velocity = (samples[-1]["mean_foam_x"] - start["mean_foam_x"]) / 1000
    assert velocity == pytest.approx(v0, rel=0.03)
    forces = np.array([s["driving_force"] for s in samples])
    assert np.all(forces > 0) and forces.std() < 0.5 * forces.mean()
