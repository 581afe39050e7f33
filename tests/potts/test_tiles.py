"""Tiled sweeps: the boundary set cut into tiles, each tile swept in turn (potts.tiles)."""

import numpy as np
import pytest

from potts.lattice import Lattice
from potts.model import PottsModel, PottsParameters
from potts.state import PottsState
from potts.sweep import Sweep
from potts.tiles import colour_gap, largest_bubble_reach, threads_are_safe

from .test_sweep import _all_terms


def test_tiles_cover_every_site_once_also_when_the_size_does_not_divide():
    lattice = Lattice(32, 40, 4, 16)  # 2 x 3 tiles, the last column 8 sites wide
    assert (lattice.n_tiles, lattice.tile_capacity, lattice.tiles_x) == (6, 256, 3)
    sites = np.arange(lattice.n_sites)
    tiles = lattice.tile_of(sites)
    assert np.bincount(tiles).tolist() == [256, 256, 128, 256, 256, 128]
    y, x = np.divmod(sites, lattice.nx)
    assert np.array_equal(tiles, (y // 16) * 3 + x // 16)
    assert Lattice(32, 40, 4).n_tiles == 1 and Lattice(32, 40, 4, 64).n_tiles == 1


@pytest.mark.parametrize("tile_size", [4, -8, 2.5])
def test_bad_tile_size_is_refused_naming_it(tile_size):
    with pytest.raises(ValueError, match="tile_size"):
        Lattice(32, 40, 4, tile_size)


def test_each_tile_holds_its_own_boundary_sites(random_foam):
    lattice = Lattice(*random_foam.shape, 4, 16)
    state = PottsState.from_labels(random_foam, lattice)
    untiled = PottsState.from_labels(random_foam, Lattice(*random_foam.shape, 4))
    assert state.n_boundary == untiled.n_boundary > 0
    on_boundary = np.flatnonzero(state.unlike_count.ravel() > 0)
    capacity = lattice.tile_capacity
    for tile in range(lattice.n_tiles):
        members = state.boundary_sites[tile * capacity : tile * capacity + state.tile_count[tile]]
        expected = on_boundary[lattice.tile_of(on_boundary) == tile]
        assert np.array_equal(np.sort(members), expected)
        assert np.array_equal(
            state.position_in_set[members], tile * capacity + np.arange(members.size)
        )
    assert state.consistency_errors(lattice) == []
    # A member filed under the wrong tile is caught by the check.
    broken = state.copy()
    moved = broken.boundary_sites[0]
    last = capacity + broken.tile_count[1]
    broken.boundary_sites[0] = broken.boundary_sites[broken.tile_count[0] - 1]
    broken.tile_count[0] -= 1
    broken.boundary_sites[last] = moved
    broken.tile_count[1] += 1
    assert "boundary_sites" in broken.consistency_errors(lattice)


def test_tiled_sweep_equals_its_plain_python_twin_and_keeps_every_cache(random_foam):
    lattice = Lattice(*random_foam.shape, 4, 16)
    start = PottsState.from_labels(random_foam, lattice)
    results = []
    for compiled in (True, False):
        state = start.copy()
        sweep = Sweep(
            lattice, _all_terms(lattice, state), 2.0, visit_duration=0.5, compiled=compiled
        )
        rng = np.random.default_rng(4)
        counts = [sweep.run(state, rng, 1.3)]
        counts.append(sweep.run(state, rng, 5.0, max_attempts=1000))  # stops within a round
        results.append((state, counts))
    (fast, fast_counts), (slow, slow_counts) = results
    assert fast_counts == slow_counts and fast_counts[0][1] + fast_counts[1][1] > 150
    for name in ("labels", "area", "sum_x", "sum_y", "boundary_sites", "tile_count"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.time == slow.time and 1.3 < fast.time < 6.3
    assert fast.consistency_errors(lattice) == []


def test_long_tiled_driven_run_conserves_area_and_keeps_every_cache(random_foam):
    lattice = Lattice(*random_foam.shape, 4, 8)  # 4 x 5 tiles: many copies cross tile edges
    state = PottsState.from_labels(random_foam, lattice)
    sweep = Sweep(lattice, _all_terms(lattice, state, force=1.0), 1.5)
    rng = np.random.default_rng(6)
    for _ in range(100):
        sweep.run(state, rng, 1.0)
    assert state.time == pytest.approx(100.0, abs=1e-9)
    assert state.area.sum() == lattice.n_sites
    assert state.consistency_errors(lattice) == []
    start = PottsState.from_labels(random_foam, lattice)
    assert np.mean(state.sum_x / state.area - start.sum_x / start.area) > 5.0


def test_a_state_cut_into_other_tiles_is_refused(random_foam):
    # Saving and resuming tiled states: tests/potts/test_sweep.py (parametrized on tile_size).
    tiled = PottsState.from_labels(random_foam, Lattice(*random_foam.shape, 4, 16))
    untiled = Lattice(*random_foam.shape, 4)
    sweep = Sweep(untiled, _all_terms(untiled, tiled), 1.5)
    with pytest.raises(ValueError, match="tile"):
        sweep.run(tiled, np.random.default_rng(2), 1.0)


def _mean_velocity(labels, tile_size, visit_duration, seeds):
    """Mean x velocity of the bubbles [pixel/MCS] under a fixed drive, one value per seed."""
    velocities = []
    for seed in range(seeds):
        parameters = PottsParameters(
            temperature=1.5, drive_force=0.05, tile_size=tile_size, visit_duration=visit_duration
        )
        model = PottsModel(labels, parameters, seed=seed)
        start = (model.state.sum_x / model.state.area).mean()
        model.run(200, sample_every=None)
        velocities.append(((model.state.sum_x / model.state.area).mean() - start) / 200)
    return np.array(velocities)


def test_tiled_flow_has_the_untiled_mobility_at_short_visits(random_foam):
    """The accuracy knob: the drift under a fixed drive, tiled against untiled.

    Bubbles that straddle a tile edge move in steps: while one tile runs, the far side of the
    bubble is frozen and its area constraint stops the near side after a pixel or two. On this
    foam the tiles (16 pixels) are barely wider than the bubbles (about 10), the worst case.
    Measured (24 seeds each, 2026-12-16): untiled 0.0275 +- 0.0004 pixel/MCS; 0.25-MCS visits
    0.0280 +- 0.0005 (+2 %, within errors); 1-MCS visits 0.0226 +- 0.0004 (-18 %). The second
    check shows that this comparison sees the bias it guards against.
    """
    exact = _mean_velocity(random_foam, 0, 0.25, 24)
    short = _mean_velocity(random_foam, 16, 0.25, 24)
    long = _mean_velocity(random_foam, 16, 1.0, 24)

    def z_score(a, b):
        return abs(a.mean() - b.mean()) / np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)

    assert exact.mean() > 0.02  # a real flow: 5.5 pixels, half a bubble, in 200 MCS
    assert z_score(short, exact) < 3.0
    assert z_score(long, exact) > 5.0 and long.mean() < exact.mean()


def test_tiled_relaxation_and_area_statistics_are_the_untiled_ones(random_foam):
    """Energy relaxation per MCS and area fluctuations, tiled (0.25-MCS visits) and untiled."""
    hot = PottsModel(random_foam, PottsParameters(temperature=8.0), seed=0)
    hot.run(10)
    curves, variances = {}, {}
    for tile_size in (0, 16):
        lattice = Lattice(*random_foam.shape, 4, tile_size)
        energies, spreads = [], []
        for seed in range(10):
            state = PottsState.from_labels(hot.state.labels, lattice)
            sweep = Sweep(lattice, _all_terms(lattice, state, force=0.0)[:2], 2.0)
            rng = np.random.default_rng(seed)
            curve = [state.perimeter.sum() / 2]
            for _ in range(30):
                sweep.run(state, rng, 1.0)
                curve.append(state.perimeter.sum() / 2)
            excess = []
            for _ in range(40):
                sweep.run(state, rng, 1.0)
                excess.append(state.area - sweep.terms[1].target_area)
            energies.append(curve)
            spreads.append(np.var(excess))
        curves[tile_size], variances[tile_size] = np.array(energies), np.array(spreads)

    def z_score(a, b):
        error = np.sqrt(a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b))
        return np.abs(a.mean(axis=0) - b.mean(axis=0)) / error

    drop = curves[0][:, 0].mean() - curves[0][:, -1].mean()
    assert drop > 20 * curves[0][:, -1].std()  # a real relaxation
    assert np.max(z_score(curves[16][:, 1:], curves[0][:, 1:])) < 4.0
    assert z_score(variances[16], variances[0]) < 3.0


def test_colour_gap_is_the_two_tiles_between_tiles_of_a_colour():
    assert colour_gap(np.array([16] * 6)) == 32
    assert colour_gap(np.array([16, 16, 16, 16, 16, 4])) == 20  # around the short last tile
    assert colour_gap(np.array([16] * 3)) == np.inf  # one tile of each colour per row
    assert colour_gap(np.array([16] * 4)) == 0  # the colouring does not close: no threads


def test_largest_bubble_reach_equals_its_numpy_reference_across_the_edges():
    labels = np.zeros((40, 60), dtype=np.int32)
    labels[:, 55:] = 1  # bubble 1 wraps the x edge: columns 55..59 and 0..4
    labels[:, :5] = 1
    labels[10:14, 20:50] = 2  # a 4 x 30 bar
    state = PottsState.from_labels(labels, Lattice(40, 60, 4))
    counted = np.ones(3, dtype=bool)
    reach = largest_bubble_reach(state.labels, state.sum_x, state.sum_y, state.area, counted)
    centroids = state.centroids()
    yy, xx = np.mgrid[0:40, 0:60]
    dx = xx - centroids[labels, 0]
    dy = yy - centroids[labels, 1]
    dx -= 60 * np.floor(dx / 60 + 0.5)
    dy -= 40 * np.floor(dy / 40 + 0.5)
    assert reach == (np.abs(dx).max(), np.abs(dy).max())
    # Bubble 1 alone: 4.5 columns (29.5 read without the wrap) and 19.5 rows.
    only_one = largest_bubble_reach(
        state.labels, state.sum_x, state.sum_y, state.area, np.array([False, True, False])
    )
    assert only_one == (4.5, 19.5)
    assert threads_are_safe(gap=100.0, reach=14.5, duration=1.0)
    assert not threads_are_safe(gap=40.0, reach=14.5, duration=1.0)


def _bricks(size=192):
    """size x size labels of 10 x 10 bricks, alternate rows shifted by half a brick."""
    rows = np.arange(size)[:, None] // 10
    columns = (np.arange(size)[None, :] + 5 * (rows % 2)) // 10 % (size // 10)
    labels = np.unique(rows * (size // 10) + columns, return_inverse=True)[1]
    return labels.reshape(size, size).astype(np.int32)


def test_threads_give_the_one_thread_states_bit_for_bit():
    # 6 x 6 tiles of 32 sites: four tiles per colour, 64 pixels apart; 100-pixel bricks.
    labels = _bricks()
    lattice = Lattice(192, 192, 4, 32)
    finals = []
    for threads in (1, 2):
        state = PottsState.from_labels(labels, lattice)
        sweep = Sweep(lattice, _all_terms(lattice, state, force=0.5), 1.0, threads=threads)
        rng = np.random.default_rng(12)
        used = []
        for _ in range(6):
            sweep.run(state, rng, 1.0)
            used.append(sweep.last_run_in_threads)
        assert used == [threads > 1] * 6
        finals.append(state)
    one, two = finals
    for name in ("labels", "area", "perimeter", "sum_x", "sum_y", "boundary_sites", "tile_count"):
        assert np.array_equal(getattr(one, name), getattr(two, name)), name
    assert one.time == two.time == pytest.approx(6.0)
    assert two.consistency_errors(lattice) == []


def test_threads_step_back_to_one_when_a_bubble_reaches_across_the_gap(random_foam):
    # 4 x 5 tiles, not multiples of 3: the colouring does not close around the box.
    lattice = Lattice(*random_foam.shape, 4, 8)
    state = PottsState.from_labels(random_foam, lattice)
    sweep = Sweep(lattice, _all_terms(lattice, state), 1.0, threads=2)
    sweep.run(state, np.random.default_rng(1), 1.0)
    assert not sweep.last_run_in_threads
    labels = _bricks()
    labels[50:56, 20:90] = labels[50, 20]  # one brick grows a 70-pixel bar: wider than the gap
    lattice = Lattice(192, 192, 4, 32)
    state = PottsState.from_labels(labels, lattice)
    sweep = Sweep(lattice, _all_terms(lattice, state), 1.0, threads=2)
    sweep.run(state, np.random.default_rng(1), 1.0)
    assert not sweep.last_run_in_threads
    assert state.consistency_errors(lattice) == []


def test_tiled_threaded_flow_resumes_from_a_checkpoint_bit_for_bit():
    # The flux feedback, the neighbour tracking and the threads over a checkpoint: the resumed
    # run on one thread is the uninterrupted run on two.
    parameters = PottsParameters(
        temperature=1.0, flow_velocity=0.05, feedback_time=5.0, tile_size=32, threads=2
    )
    model = PottsModel(_bricks(), parameters, seed=3)
    model.run(3)
    saved = model.checkpoint()
    first = model.run(4)
    labels_first = model.state.labels.copy()
    assert model.sweep.last_run_in_threads
    one_thread = PottsModel(_bricks(), PottsParameters(**{**vars(parameters), "threads": 1}))
    one_thread.restore(saved)
    second = one_thread.run(4)
    assert np.array_equal(labels_first, one_thread.state.labels)
    assert [s["driving_force"] for s in first] == [s["driving_force"] for s in second]
    assert first[-1]["driving_force"] != first[0]["driving_force"]  # the feedback was active
