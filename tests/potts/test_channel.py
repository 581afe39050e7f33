"""Channel mode (issue 3, acceptance 1, 6, 7, 10 for the channel): walls, inlet, outlet.

One driven channel run (module fixture, ~2 s) serves the bookkeeping, wall, connectivity and flux
tests: a 16 x 6 hexagonal foam of 64-pixel bubbles cut to a channel (49 x 138 sites, W = 45,
2-row side walls, 3-column back wall, outlet medium over the last 16 columns), T = 1, order 4,
lambda = 1, injection of a 67-pixel bubble every 29.8 MCS (v0 = 0.05 pixel/MCS) for 3000 MCS:
~100 nucleations and ~100 removals.
"""

import numpy as np
import pytest

from compare import api
from compare.cli import main
from compare.result import REQUIRED_TRAJECTORY, T1_COLUMNS
from potts import PottsModel, PottsParameters
from potts.channel import BACK_WALL, ChannelParameters, add_walls, channel_layout, wall_mask
from potts.lattice import RING, Lattice
from potts.observables import component_count
from potts.state import PottsState
from potts.sweep import Sweep
from potts.terms import AreaConstraint, BoundaryEnergy, CentreOfMassDrive, WallEnergy
from potts.terms.compose import SLOTS, composed_delta

from .foams import apply_copy_to_state, hexagonal_foam, merge_bubbles
from .test_terms import compiled_delta

WALL = 2
V0 = 0.05


def _channel_labels(columns=16, rows=6, pixels=64.0, outlet=16, keep_origin=None):
    """Layout labels of a hexagonal foam cut to a channel; also the slot of ``keep_origin``."""
    walled, origin = add_walls(hexagonal_foam(columns, rows, pixels), WALL)
    keep = None if keep_origin is None else int(np.flatnonzero(origin == keep_origin)[0])
    labels, kept = channel_layout(walled, WALL, outlet, spare_slots=16, keep=keep)
    slot = None if keep is None else int(np.flatnonzero(kept == keep)[0])
    return labels, slot


def _parameters(v0=V0, **channel):
    return PottsParameters(
        temperature=1.0, flow_velocity=v0, channel=ChannelParameters(WALL, **channel)
    )


@pytest.fixture(scope="module")
def driven():
    """A driven channel run with a record of every sample and of the wall at each sample."""
    labels, _ = _channel_labels()
    model = PottsModel(labels, _parameters(), seed=3)
    first = model.sample()
    walls_intact = []

    def check(sample):
        walls_intact.append(
            np.array_equal(model.state.labels == model.wall_label, wall_mask(labels.shape, WALL))
        )

    samples = model.run(3000, sample_every=10, on_sample=check)
    return model, [first, *samples], walls_intact


def test_add_walls_clips_bubbles_and_keeps_every_site():
    foam = hexagonal_foam(12, 6, 64.0)
    labels, origin = add_walls(foam, WALL)
    ny, nx = foam.shape
    assert labels.shape == (ny + 2 * WALL, nx)
    wall = labels.max()
    rows = np.zeros(labels.shape, dtype=bool)
    rows[:WALL] = rows[-WALL:] = True
    assert np.array_equal(labels == wall, rows)
    assert np.array_equal(np.unique(labels), np.arange(wall + 1))  # every label used
    assert origin.size == wall
    # Every bubble is one piece; clipped slivers were merged (the smallest is > 1/4 median).
    area = np.bincount(labels.ravel())[:wall]
    assert all(component_count(labels, s) == 1 for s in range(wall))
    assert area.min() > 0.25 * np.median(area)


def test_channel_layout_has_walls_medium_and_free_slots():
    labels, _ = _channel_labels()
    ny, nx = labels.shape
    medium, wall = int(labels.max()), int(labels.max()) - 1
    assert np.array_equal(labels == wall, wall_mask(labels.shape, WALL))
    columns = np.nonzero(labels == medium)[1]
    assert columns.min() >= nx - 16 - 8  # only bubbles centred past x_out (+ clipped parts)
    area = np.bincount(labels.ravel(), minlength=medium + 1)
    assert np.count_nonzero(area[:wall] == 0) == 16  # the free slots
    assert all(component_count(labels, s) == 1 for s in np.flatnonzero(area[:wall]))


@pytest.mark.parametrize("names", [("wall",), ("area",), ("boundary", "area", "drive", "wall")])
def test_wall_and_medium_deltas_equal_energy_differences(names):
    labels, _ = _channel_labels(8, 4, 40.0, outlet=10)
    lattice = Lattice(*labels.shape, 4)
    n = int(labels.max()) + 1
    state = PottsState.from_labels(labels, lattice, n_labels=n)
    medium, wall = n - 1, n - 2
    target = state.area * 1.1 + 3.0
    target[wall] = state.area[wall]
    force_area = target.copy()
    force_area[[wall, medium]] = 0.0
    every = {
        "boundary": BoundaryEnergy(lattice, 1.3),
        "area": AreaConstraint(target, 0.7, free_label=medium),
        "drive": CentreOfMassDrive(force_area, 0.37, lattice.nx),
        "wall": WallEnergy(labels == wall, wall, medium, 0.45, lattice),
    }
    Sweep(lattice, list(every.values()), temperature=4.0).run(
        state, np.random.default_rng(1), duration=10.0
    )
    terms = [every[name] for name in names]
    slots = tuple(next((t.parameters() for t in terms if t.name == s), None) for s in SLOTS)
    rng = np.random.default_rng(2)
    worst, wall_copies, medium_copies, made = 0.0, 0, 0, 0
    while made < 400:
        site = state.boundary_sites[rng.integers(state.n_boundary)]
        y, x = divmod(int(site), lattice.nx)
        dy, dx = RING[rng.integers(8)]
        old = int(state.labels[y, x])
        new = int(state.labels[(y + dy) % lattice.ny, (x + dx) % lattice.nx])
        if new == old or state.area[old] == 1:
            continue
        centre = lattice.padded_index(y, x)
        args = (state.padded_labels, centre, state.area, state.sum_x, state.sum_y)
        kernel = compiled_delta(*args, y, x, old, new, slots)
        assert kernel == pytest.approx(composed_delta(*args, y, x, old, new, *slots), abs=1e-12)
        if wall in (old, new):
            # A wall site overwritten, or the wall copied into a bubble: H = +inf after.
            trial = state.copy()
            trial.labels[y, x] = new
            if "wall" in names:
                assert kernel == np.inf
                assert sum(t.energy(trial, lattice) for t in terms) == np.inf
            wall_copies += 1
            continue
        medium_copies += medium in (old, new)
        before = sum(t.energy(state, lattice) for t in terms)
        apply_copy_to_state(state, lattice, y, x, old, new)
        after = sum(t.energy(state, lattice) for t in terms)
        worst = max(worst, abs(kernel - (after - before)) / (1.0 + abs(after - before)))
        made += 1
    assert worst < 1e-9
    assert wall_copies > 20 and medium_copies > 20  # both special cases were exercised
    assert state.consistency_errors(lattice) == []


def test_area_balance_is_exact_at_every_sample(driven):
    model, samples, _ = driven
    n_sites = model.lattice.n_sites
    first, last = samples[0], samples[-1]
    assert last["nucleations"] > 90 and last["removals"] > 90  # many events
    for sample in samples:
        # Integers, exact: every site is a bubble's, the medium's or the wall's ...
        assert sample["bubble_area_total"] + sample["medium_area"] + sample["wall_area"] == n_sites
        # ... and the bubbles' area changes only by removals and by copies with the medium.
        change = sample["bubble_area_total"] - first["bubble_area_total"]
        assert change == -(sample["removed_area"] + sample["drained_area"])
    # On average the foam takes from the outlet reservoir what is injected (measured 6167 of
    # 6700 pixels here: the rest is the compression of the foam pushing out, P ~ 10 J/pixel,
    # and the bubbles still growing near the inlet).
    assert -last["drained_area"] == pytest.approx(last["injected_area"], rel=0.15)
    assert model.state.consistency_errors(model.lattice) == []


def test_walls_never_change_and_no_bubble_reaches_across(driven):
    model, _, walls_intact = driven
    assert len(walls_intact) == 300 and all(walls_intact)
    labels = model.state.labels
    ny, nx = labels.shape
    wall = model.wall_label
    # Every stencil pair that wraps across y = 0 or x = 0 has a wall site: no periodicity.
    rows, columns = np.mgrid[0:ny, 0:nx]
    for dy, dx in model.lattice.stencil:
        wrapping = (rows + dy < 0) | (rows + dy >= ny) | (columns + dx < 0) | (columns + dx >= nx)
        first = labels[wrapping]
        second = np.roll(labels, (-dy, -dx), axis=(0, 1))[wrapping]
        assert np.all((first == wall) | (second == wall))
    reserved = {model.wall_label, model.medium_label}
    assert all(not reserved & set(pair) for pair in model._neighbours)


def test_bubbles_stay_connected_and_identities_are_unique(driven):
    model, _, _ = driven
    labels = model.state.labels
    assert max(component_count(labels, s) for s in model.bubbles) == 1
    ids = model.state.channel["bubble_id"][model.bubbles]
    assert len(set(ids.tolist())) == ids.size and ids.max() >= model.state.n_bubbles  # reused
    assert np.all(model.state.channel["bubble_id"][model.state.area == 0] == -1)


def test_middle_velocity_matches_the_bubble_flux(driven):
    model, samples, _ = driven
    flow = model.channel_flow
    steady = samples[len(samples) // 4 :]
    velocity = np.mean([s["mean_foam_vx"] for s in steady])
    elapsed = steady[-1]["time"] - steady[0]["time"]
    area = np.nanmean([s["middle_area_mean"] for s in steady])
    # Bubble balance of a plug flow: v W = (bubbles per MCS through the middle) x (their area
    # there). Bubbles enter at the nucleation rate and leave at the removal rate; the two differ
    # while the bubble count still relaxes (93 -> 87 here), so v W / a must lie between them.
    # Measured (this seed): v = 0.0469; a = 60.7 pixels; 75 nucleations and 80 removals in
    # 2250 MCS give 0.0449 and 0.0479.
    rates = [
        (steady[-1][key] - steady[0][key]) / elapsed * area / flow.width
        for key in ("nucleations", "removals")
    ]
    assert 0.97 * min(rates) <= velocity <= 1.03 * max(rates)
    # The injected target flux A_n / period / W is v0; the foam moves a little slower where it
    # is compressed by the pressure that pushes it out (a / A_n = 0.91 in the middle, mean
    # pressure 10 J/pixel).
    assert velocity == pytest.approx(V0, rel=0.12)
    # No seed had to wait here (0 of 100); see potts.inlet.NUCLEATION_TRIES.
    assert steady[-1]["deferred"] < 0.1 * steady[-1]["nucleations"]


def test_neighbour_changes_are_recorded_between_inlet_and_outlet_only(driven):
    model, _, _ = driven
    flow = model.channel_flow
    changes = model.neighbour_changes
    assert len(changes) > 20
    x = np.array([c.x for c in changes])
    # A nucleation or a removal makes and breaks contacts: not T1s, not recorded.
    assert np.all((x >= BACK_WALL + flow.inlet_width) & (x < flow.outlet_x))


def test_checkpoint_and_save_load_resume_bit_identically(tmp_path):
    labels, _ = _channel_labels(8, 4, 40.0, outlet=10)
    model = PottsModel(labels, _parameters(0.1), seed=5)
    model.run(300, sample_every=10)
    assert model.state.channel["nucleations"] > 0 and model.state.channel["removals"] > 0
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


def test_large_bubble_is_never_removed_and_its_exit_is_recorded():
    foam = merge_bubbles(hexagonal_foam(16, 6, 40.0), (80.0, 18.0), 7)
    walled, origin = add_walls(foam, WALL)
    keep = int(np.flatnonzero(origin == 0)[0])
    labels, kept = channel_layout(walled, WALL, 12, spare_slots=16, keep=keep)
    lb = int(np.flatnonzero(kept == keep)[0])
    parameters = PottsParameters(
        temperature=1.0, flow_velocity=0.1, large_bubble=lb, channel=ChannelParameters(WALL)
    )
    model = PottsModel(labels, parameters, seed=2)
    model.run(600, sample_every=50)
    ledger = model.state.channel
    assert ledger["lb_exit_time"] > 0
    assert ledger["bubble_id"][lb] == lb and model.state.area[lb] > 0
    assert model.state.sum_x[lb] / model.state.area[lb] >= model.channel_flow.outlet_x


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
    assert extra["nucleations"] > 5 and extra["removals"] > 0
    # The raster's rows, the side walls added outside them.
    assert extra["channel_width"] == extra["lattice_shape"][0] - 2 * 2
    # Injection of one 64-pixel bubble every 64 / (0.03 x 64) = 33 MCS: v0 = 0.03 pixel/MCS;
    # the middle of the channel follows within the compression and the short run's noise.
    velocity = run.trajectory["mean_foam_vx"].iloc[10:].mean()
    assert velocity == pytest.approx(0.03, rel=0.2)
    assert extra["injected_flux_per_width"] == pytest.approx(0.03, rel=0.1)
    # Only listed effects run: the injection drives the channel, no centre-of-mass drive.
    assert extra["terms"] == ["boundary", "area", "wall"]
    state = run.state["state"]
    assert state.area.sum() == state.labels.size
    assert any("channel" in note for note in run.notes)


def test_lb_at_the_outlet_ends_the_window():
    overrides = [*CHANNEL, "large_bubble.position=[0.7, 0.5]", "run.duration=900"]
    run = api.run("quick", "potts", overrides).model_run
    assert run.summary_extra["large_bubble_label"] is not None
    assert run.window_end is not None and 0 < run.window_end < 900
    assert any("outlet" in note for note in run.notes)


@pytest.mark.parametrize(
    ("override", "key"),
    [
        ("potts.wall_thickness=1", "potts.wall_thickness"),
        ("potts.wall_energy=50", "potts.wall_energy"),
        ("potts.drive='pipe'", "potts.drive"),
        ("potts.nucleation_area=-5", "potts.nucleation_area"),
        # Inlet and outlet zones of 2 sqrt(A) each need a channel > 4 bubbles long.
        ("foam.nx=4", "potts.drive"),
        # The injection pushes through the bubbles' pressure: no area term, no drive.
        ("effects.pressure=off", "effects.pressure"),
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


def _channel_relative_motion(v0, settle, window, seed=1):
    """LB velocity relative to the foam in 8 blocks, LB neighbour changes, and the flow.

    The stiffer area term (lambda = 5) matters here: at lambda = 1 the seeds at the back wall
    inflate too slowly above v0 ~ 0.05 and the injection saturates (441 MCS waited in 800 at
    v0 = 0.08, foam at 0.037), and the foam takes > 1000 MCS to build the pressure that pushes it.

    Returns
    -------
    dict
        ``velocity`` (block velocities of lb_x - mean_foam_x, shape (8,)), ``changes`` (LB
        neighbour changes in the window), ``foam_velocity`` (mean small-bubble velocity over the
        window), ``injected_flux`` (nucleations x A_n / (W x window): the imposed v0 if the
        inlet keeps up), ``outflow``, ``inflow`` (removal and nucleation rates x the mean area
        of a bubble in the middle / W), ``deferred`` (nucleations that had to wait),
        ``flux_resolution`` (A_n / (W window): one nucleation more or less).
    """
    foam = merge_bubbles(hexagonal_foam(30, 6, 60.0), (0.25 * 249, 0.5 * 43), 7)
    walled, origin = add_walls(foam, WALL)
    keep = int(np.flatnonzero(origin == 0)[0])
    labels, kept = channel_layout(walled, WALL, 16, spare_slots=32, keep=keep)
    lb = int(np.flatnonzero(kept == keep)[0])
    parameters = PottsParameters(
        temperature=1.0,
        area_stiffness=5.0,
        flow_velocity=v0,
        large_bubble=lb,
        channel=ChannelParameters(WALL),
    )
    model = PottsModel(labels, parameters, seed=seed)
    model.run(settle, sample_every=None)
    samples = [model.sample(), *model.run(window, sample_every=10)]
    relative = np.array([s["lb_x"] - s["mean_foam_x"] for s in samples])
    time = np.array([s["time"] for s in samples])
    blocks = np.array_split(np.arange(len(samples)), 8)
    velocity = np.array(
        [(relative[b[-1]] - relative[b[0]]) / (time[b[-1]] - time[b[0]]) for b in blocks]
    )
    changes = [
        c for c in model.confirmed_changes() if lb in (c.bubble_a, c.bubble_b) and c.time > time[0]
    ]
    assert np.isnan(samples[-1]["lb_exit_time"])  # the window ended before the outlet
    flow = model.channel_flow
    first, last = samples[0], samples[-1]
    middle_area = np.nanmean([s["middle_area_mean"] for s in samples])
    return {
        "velocity": velocity,
        "changes": len(changes),
        "foam_velocity": (last["mean_foam_x"] - first["mean_foam_x"]) / window,
        "injected_flux": (last["nucleations"] - first["nucleations"])
        * flow.nucleation_area
        / (flow.width * window),
        "outflow": (last["removals"] - first["removals"]) * middle_area / (flow.width * window),
        "inflow": (last["nucleations"] - first["nucleations"])
        * middle_area
        / (flow.width * window),
        "deferred": last["deferred"] - first["deferred"],
        "flux_resolution": flow.nucleation_area / (flow.width * window),
    }


@pytest.mark.validate
def test_channel_plug_flow_below_threshold_and_migration_above():
    """Acceptance 8 in the channel (30 x 6 bubbles of 60 pixels, LB = 7, T = 1, lambda = 5).

    The flux: the inlet injects v0 W of area per MCS (within one nucleation over the window,
    ``flux_resolution``, and none deferred). The foam moves slower than v0 (measured 0.055 at
    v0 = 0.08, 31 % less) for two reasons the test checks: its bubbles are compressed (a / A_n
    = 0.90 in the middle, P ~ 84 J/pixel) and, 300 MCS after the start, the channel still
    fills (47 nucleations against 34 removals in the window). So the foam velocity must lie
    between the outflow and the inflow of bubbles of the middle area (bubble balance, 3 %
    for the sampling of the middle area as in test_middle_velocity_matches_the_bubble_flux).

    The LB relative to the foam (8 block velocities; error = their scatter / sqrt(8)):
    below threshold (v0 = 0.005) zero within 3 errors with at most one neighbour change (at
    T = 1 the LB is not exempt from thermal swaps: over seeds 1-6 the window held 0 or 1, never
    a recurring sequence); above (v0 = 0.08, seeds 1 and 2) positive by more than 4 errors,
    with 10 or more changes, and between 0.2 and 1.6 times the foam velocity. The ceiling is
    the paper's cycle: the LB's excess velocity is v0 D/d right after its T1 and decays over the
    cycle, so its mean relative velocity is c v0 (D/d) f with c, f <= 1 (D/d = 1.60 for an LB
    of 7). Measured: 0.44 and 0.38 times the foam velocity (seeds 1, 2), 0.06 +- 0.06 below.
    """
    below = _channel_relative_motion(0.005, 1000, 2000)
    error = below["velocity"].std(ddof=1) / np.sqrt(below["velocity"].size)
    assert abs(below["injected_flux"] - 0.005) <= below["flux_resolution"]
    assert abs(below["velocity"].mean()) < 3 * error and below["changes"] <= 1
    for seed in (1, 2):
        above = _channel_relative_motion(0.08, 300, 800, seed)
        assert above["deferred"] == 0
        assert abs(above["injected_flux"] - 0.08) <= above["flux_resolution"]
        assert 0.97 * above["outflow"] <= above["foam_velocity"] <= 1.03 * above["inflow"]
        velocity = above["velocity"].mean()
        error = above["velocity"].std(ddof=1) / np.sqrt(above["velocity"].size)
        assert velocity > 4 * error
        assert 0.2 * above["foam_velocity"] < velocity < 1.6 * above["foam_velocity"], velocity
        assert above["changes"] >= 10
