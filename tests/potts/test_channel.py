"""Channel mode (issue 3, acceptance 1, 6, 7, 10 for the channel): walls, outlet -> inlet.

One driven channel run (module fixture, ~1 s) serves the bookkeeping, wall, connectivity and flux
tests: a 12 x 6 hexagonal foam of 64-pixel bubbles cut by 2-row walls (45 x 103 channel), T = 1,
order 4, v0 = 0.05 pixel/MCS for 2400 MCS, so the foam travels ~1.2 channel lengths and every
bubble crosses the outlet at least once.
"""

import numpy as np
import pytest

from compare import api
from compare.cli import main
from compare.result import REQUIRED_TRAJECTORY, T1_COLUMNS
from potts import PottsModel, PottsParameters
from potts.channel import MEASURE_REGION, ChannelParameters, add_walls, wall_mask
from potts.lattice import RING, Lattice
from potts.observables import component_count
from potts.state import PottsState
from potts.sweep import Sweep, apply_copy
from potts.terms import AreaConstraint, BoundaryEnergy, CentreOfMassDrive, WallEnergy
from potts.terms.compose import SLOTS, composed_delta

from .foams import hexagonal_foam, merge_bubbles
from .test_terms import compiled_delta

WALL = 2
V0 = 0.05


def _channel_labels(columns=12, rows=6, pixels=64.0):
    return add_walls(hexagonal_foam(columns, rows, pixels), WALL)[0]


@pytest.fixture(scope="module")
def driven():
    """A driven channel run with a record of every sample and of the wall at each sample."""
    labels = _channel_labels()
    parameters = PottsParameters(
        temperature=1.0, flow_velocity=V0, mobility_estimate=0.3, channel=ChannelParameters(WALL)
    )
    model = PottsModel(labels, parameters, seed=3)
    initial_area = int(model.state.area[model.bubbles].sum())
    walls_intact = []

    def check(sample):
        walls_intact.append(
            np.array_equal(model.state.labels == model.wall_label, wall_mask(labels.shape, WALL))
        )

    samples = model.run(2400, sample_every=10, on_sample=check)
    return model, samples, initial_area, walls_intact


def test_add_walls_clips_bubbles_and_keeps_every_site():
    foam = hexagonal_foam(12, 6, 64.0)
    labels, origin = add_walls(foam, WALL)
    ny, nx = foam.shape
    assert labels.shape == (ny + 2 * WALL, nx)
    wall = labels.max()
    assert np.array_equal(labels == wall, wall_mask(labels.shape, WALL))
    assert np.array_equal(np.unique(labels), np.arange(wall + 1))  # every label used
    assert origin.size == wall
    # Every bubble is one piece; clipped slivers were merged (the smallest is > 1/4 median).
    area = np.bincount(labels.ravel())[:wall]
    assert all(component_count(labels, s) == 1 for s in range(wall))
    assert area.min() > 0.25 * np.median(area)


@pytest.mark.parametrize("names", [("wall",), ("boundary", "area", "drive", "wall")])
def test_wall_delta_equals_energy_difference(names):
    labels = _channel_labels(8, 4, 40.0)
    lattice = Lattice(*labels.shape, 4)
    state = PottsState.from_labels(labels, lattice)
    wall = int(labels.max())
    target = state.area * 1.1 + 3.0
    target[wall] = state.area[wall]
    force_area = target.copy()
    force_area[wall] = 0.0
    every = {
        "boundary": BoundaryEnergy(lattice, 1.3),
        "area": AreaConstraint(target, 0.7),
        "drive": CentreOfMassDrive(force_area, 0.37, lattice.nx),
        "wall": WallEnergy(labels == wall, wall, 0.45, lattice),
    }
    Sweep(lattice, list(every.values()), temperature=4.0).run(
        state, np.random.default_rng(1), duration=10.0
    )
    terms = [every[name] for name in names]
    slots = tuple(next((t.parameters() for t in terms if t.name == s), None) for s in SLOTS)
    args = (state.labels, state.area, state.sum_x, state.sum_y, lattice.wrap_y, lattice.wrap_x)
    rng = np.random.default_rng(2)
    worst, wall_copies, bubble_copies = 0.0, 0, 0
    while bubble_copies < 300:
        site = state.boundary_sites[rng.integers(state.n_boundary)]
        y, x = divmod(int(site), lattice.nx)
        dy, dx = RING[rng.integers(8)]
        old = int(state.labels[y, x])
        new = int(state.labels[(y + dy) % lattice.ny, (x + dx) % lattice.nx])
        if new == old or state.area[old] == 1:
            continue
        kernel = compiled_delta(*args, y, x, old, new, slots)
        assert kernel == composed_delta(*args, y, x, old, new, *slots)  # plain-Python twin
        if wall in (old, new):
            # A wall site overwritten, or the wall copied into a bubble: H = +inf after.
            trial = state.copy()
            trial.labels[y, x] = new
            assert kernel == np.inf
            assert sum(t.energy(trial, lattice) for t in terms) == np.inf
            wall_copies += 1
            continue
        before = sum(t.energy(state, lattice) for t in terms)
        state.n_boundary = apply_copy.py_func(
            state.labels,
            state.area,
            state.perimeter,
            state.sum_x,
            state.sum_y,
            state.unlike_count,
            state.boundary_sites,
            state.position_in_set,
            state.n_boundary,
            lattice.stencil[:, 0],
            lattice.stencil[:, 1],
            lattice.wrap_y,
            lattice.wrap_x,
            RING[:, 0],
            RING[:, 1],
            y,
            x,
            old,
            new,
        )
        after = sum(t.energy(state, lattice) for t in terms)
        worst = max(worst, abs(kernel - (after - before)) / (1.0 + abs(after - before)))
        bubble_copies += 1
    assert worst < 1e-9
    assert wall_copies > 20
    # J_w = 0.45 per bubble-wall pair: n_bw = (wall rows facing bubbles) x nx x pairs per site.
    assert every["wall"].energy(state, lattice) > 0


def test_area_balance_is_exact_at_every_sample(driven):
    model, samples, initial_area, _ = driven
    n_sites = model.lattice.n_sites
    assert samples[-1]["recycled_total"] > 1.1 * model.small_bubbles.size  # 84 of 72
    for sample in samples:
        # Removed area = injected area at each event (the same sites): integers, exact.
        assert sample["bubble_area_total"] + sample["wall_area"] == n_sites
        assert sample["bubble_area_total"] == initial_area
    assert samples[-1]["recycled_area"] > 1.1 * initial_area
    assert model.state.consistency_errors(model.lattice) == []


def test_walls_never_change_and_no_bubble_reaches_across(driven):
    model, _, _, walls_intact = driven
    assert len(walls_intact) == 240 and all(walls_intact)
    labels = model.state.labels
    wall = model.wall_label
    ny = model.lattice.ny
    # Every stencil pair that wraps across y = 0 joins two wall sites: periodic in y is off.
    for dy, dx in model.lattice.stencil:
        if dy == 0:
            continue
        rows = np.arange(ny)
        wrapping = rows[(rows + dy < 0) | (rows + dy >= ny)]
        first = labels[wrapping]
        second = np.roll(labels, (-dy, -dx), axis=(0, 1))[wrapping]
        assert np.all((first == wall) | (second == wall))
    assert all(wall not in pair for pair in model._neighbours)


def test_bubbles_stay_connected(driven):
    model, _, _, _ = driven
    labels = model.state.labels
    assert max(component_count(labels, s) for s in model.bubbles) == 1


def test_middle_velocity_matches_injected_flux_per_width(driven):
    model, samples, _, _ = driven
    width = model.lattice.ny - 2 * WALL
    steady = samples[len(samples) // 4 :]
    velocity = np.mean([s["mean_foam_vx"] for s in steady])
    elapsed = steady[-1]["time"] - steady[0]["time"]
    flux = (steady[-1]["recycled_area"] - steady[0]["recycled_area"]) / elapsed
    # Plug flow: the area crossing the outlet per MCS is v W. Measured (this seed): v = 0.0500,
    # Q / W = 0.0503 from 63 crossings after the first quarter. The tolerance is the
    # discreteness of Q: one 64-pixel bubble more or less in 63 crossings is 1.6 %, and the
    # bubbles' positions along x are not uniform at the scale of one bubble (rows of a foam).
    assert flux / width == pytest.approx(velocity, rel=0.06)
    assert velocity == pytest.approx(V0, rel=0.05)
    assert min(s.get("measured_bubbles", 99) for s in steady) >= 0.3 * model.small_bubbles.size
    assert MEASURE_REGION == (0.25, 0.75)


def test_recycling_is_not_a_neighbour_change_and_keeps_positions_continuous():
    labels = _channel_labels(8, 4, 40.0)
    model = PottsModel(labels, PottsParameters(temperature=1.0, channel=ChannelParameters(WALL)))
    model.run(20, sample_every=10)
    changes, neighbours = len(model.neighbour_changes), set(model._neighbours)
    state = model.state
    label = int(model.small_bubbles[3])
    continuous = model._continuous_x()[label]
    # Move the bubble one channel length downstream (an equally valid unwrapped image).
    state.sum_x[label] += model.lattice.nx * state.area[label]
    model._outlet()
    assert state.channel["bubble_id"][label] == state.n_bubbles  # a new bubble
    assert state.channel["recycled"] == 1 and state.channel["recycled_area"] == state.area[label]
    assert model._continuous_x()[label] == pytest.approx(continuous + model.lattice.nx)
    model.sample()
    assert len(model.neighbour_changes) == changes and model._neighbours == neighbours
    assert state.consistency_errors(model.lattice) == []


def test_checkpoint_and_save_load_resume_bit_identically(tmp_path):
    labels = _channel_labels(8, 4, 40.0)
    parameters = PottsParameters(
        temperature=1.0, flow_velocity=0.1, mobility_estimate=0.3, channel=ChannelParameters(WALL)
    )
    model = PottsModel(labels, parameters, seed=5)
    model.run(300, sample_every=10)
    assert model.state.channel["recycled"] > 0
    saved = model.checkpoint()
    saved["state"].save(tmp_path / "state.npz")
    first = model.run(300, sample_every=10)
    ledger = {k: np.copy(v) for k, v in model.state.channel.items()}
    labels_after = model.state.labels.copy()
    model.restore(saved)
    second = model.run(300, sample_every=10)
    assert np.array_equal(model.state.labels, labels_after)
    assert [s["mean_foam_vx"] for s in first] == [s["mean_foam_vx"] for s in second]
    assert all(np.array_equal(ledger[k], model.state.channel[k], equal_nan=True) for k in ledger)
    loaded = PottsState.load(tmp_path / "state.npz")
    for key, value in saved["state"].channel.items():
        assert np.array_equal(loaded.channel[key], value, equal_nan=True)
    assert np.array_equal(loaded.labels, saved["state"].labels)


def test_large_bubble_is_never_recycled_and_its_exit_is_recorded():
    foam = merge_bubbles(hexagonal_foam(12, 6, 40.0), (70.0, 18.0), 7)
    labels, origin = add_walls(foam, WALL)
    lb = int(np.flatnonzero(origin == 0)[0])
    parameters = PottsParameters(
        temperature=1.0,
        flow_velocity=0.1,
        mobility_estimate=0.3,
        large_bubble=lb,
        channel=ChannelParameters(WALL),
    )
    model = PottsModel(labels, parameters, seed=2)
    model.run(500, sample_every=50)
    ledger = model.state.channel
    assert ledger["lb_exit_time"] > 0
    assert ledger["shift_x"][lb] == 0 and ledger["bubble_id"][lb] == lb
    assert model.state.sum_x[lb] / model.state.area[lb] > model.lattice.nx


CHANNEL = [
    "potts.drive='channel'",
    "run.duration=600",
    "run.transient=100",
    "run.samples=60",
    "run.duration_unit='model_time'",
    "potts.relax_mcs=100",
]


def test_channel_through_the_api_gives_a_valid_model_run():
    result = api.run("quick", "potts", CHANNEL)
    run = result.model_run
    assert set(REQUIRED_TRAJECTORY) <= set(run.trajectory.columns)
    assert list(run.t1_events.columns) == list(T1_COLUMNS)
    extra = run.summary_extra
    assert extra["bubbles_recycled"] > 0 and extra["channel_width"] == 64 - 2 * 2
    # The feedback holds the middle of the channel at v0 = 0.03 pixel/MCS; the injected flux
    # per width agrees within the discreteness of 600 MCS (~10 crossings of 64 pixels).
    velocity = run.trajectory["mean_foam_vx"].iloc[10:].mean()
    assert velocity == pytest.approx(0.03, rel=0.15)
    assert extra["injected_flux_per_width"] == pytest.approx(0.03, rel=0.3)
    state = run.state["state"]
    assert state.area.sum() == state.labels.size
    assert any("channel" in note for note in run.notes)


def test_lb_at_the_outlet_ends_the_window():
    run = api.run("quick", "potts", [*CHANNEL, "large_bubble.position=[0.92, 0.5]"]).model_run
    assert run.window_end is not None and 0 < run.window_end < 600
    assert any("outlet" in note for note in run.notes)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("potts.wall_thickness=1", "potts.wall_thickness"),
        ("potts.wall_energy=50", "potts.wall_energy"),
        ("potts.drive='pipe'", "potts.drive"),
    ],
)
def test_bad_channel_keys_exit_2_naming_the_key(tmp_path, capsys, override, key):
    out = tmp_path / "out"
    status = main(
        ["run", "quick", "--model", "potts", "--quiet", "--set", "potts.drive='channel'"]
        + ["--set", override, "--out", str(out)]
    )
    assert status == 2
    assert key in capsys.readouterr().err
    assert not out.exists()
