"""The Metropolis sweep: reference twin, cache bookkeeping, sampling equivalence, connectivity."""

import numpy as np
import pytest
from numba import types

from potts.copy import keeps_bubbles_connected
from potts.lattice import HALO, RING, Lattice
from potts.model import PottsModel, PottsParameters
from potts.observables import component_count, max_component_count
from potts.state import PottsState
from potts.sweep import (
    DEFAULT_L2_BYTES,
    TILE_BYTES_PER_SITE,
    Sweep,
    l2_cache_bytes,
    metropolis_sweep,
    plain_python,
)
from potts.terms import KERNEL_REQUESTS, AreaConstraint, BoundaryEnergy, CentreOfMassDrive
from potts.visit import rejected_without_exp


def _all_terms(lattice, state, force=0.2):
    target = state.area.astype(float)
    return [
        BoundaryEnergy(lattice, 1.0),
        AreaConstraint(target, 0.5),
        CentreOfMassDrive(target, force, lattice.nx),
    ]


def test_compiled_sweep_equals_plain_python_reference(random_foam):
    lattice = Lattice(*random_foam.shape, 4)
    start = PottsState.from_labels(random_foam, lattice)
    results = []
    for compiled in (True, False):
        state = start.copy()
        sweep = Sweep(lattice, _all_terms(lattice, state), 2.0, compiled=compiled)
        counts = sweep.run(state, np.random.default_rng(11), duration=1e9, max_attempts=4000)
        results.append((state, counts))
    (fast, fast_counts), (slow, slow_counts) = results
    assert fast_counts == slow_counts and fast_counts[1] > 300  # many copies really happened
    for name in ("labels", "area", "perimeter", "sum_x", "sum_y", "unlike_count"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.time == slow.time
    assert fast.consistency_errors(lattice) == []


def test_plain_python_reference_runs_no_compiled_code():
    reference = plain_python(Sweep.__init__.__globals__["metropolis_sweep"])
    seen, stack = set(), [reference]
    while stack:
        function = stack.pop()
        for name in function.__code__.co_names:
            value = function.__globals__.get(name)
            assert not hasattr(value, "py_func"), f"{name} is still a numba dispatcher"
            if callable(value) and hasattr(value, "__code__") and value not in seen:
                seen.add(value)
                stack.append(value)


def test_caches_and_total_area_after_a_long_driven_run(random_foam):
    # Acceptance 7: the periodic lattice conserves the total area exactly.
    lattice = Lattice(*random_foam.shape, 4)
    state = PottsState.from_labels(random_foam, lattice)
    n_bubbles = state.n_bubbles
    sweep = Sweep(lattice, _all_terms(lattice, state, force=1.0), 1.5)
    sweep.run(state, np.random.default_rng(5), duration=300.0)
    assert state.area.sum() == lattice.n_sites
    assert np.array_equal(np.bincount(state.labels.ravel(), minlength=n_bubbles), state.area)
    assert np.all(state.area > 0) and state.labels.max() == n_bubbles - 1
    assert state.consistency_errors(lattice) == []
    # The drive moved the foam along +x by many pixels (unwrapped), so the images were exercised.
    start = PottsState.from_labels(random_foam, lattice)
    assert np.mean(state.sum_x / state.area - start.sum_x / start.area) > 5.0


def test_zero_temperature_never_raises_the_energy(random_foam):
    lattice = Lattice(*random_foam.shape, 4)
    state = PottsState.from_labels(random_foam, lattice)
    sweep = Sweep(lattice, _all_terms(lattice, state)[:2], 0.0)
    energies = [sweep.total_energy(state)]
    for _ in range(20):
        sweep.run(state, np.random.default_rng(len(energies)), duration=1.0)
        energies.append(sweep.total_energy(state))
    assert np.all(np.diff(energies) <= 1e-9)
    assert energies[-1] < energies[0] - 50  # and it did relax


def _replica_statistics(labels, sampling, seed):
    lattice = Lattice(*labels.shape, 4)
    state = PottsState.from_labels(labels, lattice)
    target = state.area.astype(float)
    terms = [BoundaryEnergy(lattice, 1.0), AreaConstraint(target, 1.0)]
    sweep = Sweep(lattice, terms, 2.0, sampling=sampling)
    rng = np.random.default_rng(seed)
    energy = [state.perimeter.sum() / 2]
    for _ in range(30):
        sweep.run(state, rng, 1.0)
        energy.append(state.perimeter.sum() / 2)
    excess = []
    for _ in range(60):
        sweep.run(state, rng, 1.0)
        excess.append(state.area - target)
    excess = np.array(excess)
    # The mean over all bubbles is fixed (total area conserved): compare one bubble's mean.
    return np.array(energy), excess[:, 0].mean(), excess.var()


def test_boundary_sampling_is_random_site_sampling(random_foam):
    """Acceptance 2: same energy relaxation per MCS and same area statistics, within errors."""
    # Start ragged (a hot, connected foam) so that the boundary energy relaxes a lot.
    hot = PottsModel(random_foam, PottsParameters(temperature=8.0), seed=0)
    hot.run(10)
    stats = {}
    for sampling in ("boundary", "random"):
        runs = [_replica_statistics(hot.state.labels, sampling, seed) for seed in range(10)]
        stats[sampling] = [np.array(values) for values in zip(*runs, strict=True)]
    (energy_b, mean_b, var_b), (energy_r, mean_r, var_r) = stats["boundary"], stats["random"]

    def agree(a, b, axis=0):
        error = np.sqrt(a.var(axis=axis, ddof=1) / len(a) + b.var(axis=axis, ddof=1) / len(b))
        return np.abs(a.mean(axis=axis) - b.mean(axis=axis)) / error

    relaxation = energy_b[:, 0].mean() - energy_b[:, -1].mean()
    assert relaxation > 20 * energy_b[:, -1].std()  # the curve is a real relaxation
    z_energy = agree(energy_b[:, 1:], energy_r[:, 1:])
    assert np.max(z_energy) < 4.0, z_energy
    assert agree(mean_b, mean_r) < 3.0
    assert agree(var_b, var_r) < 3.0
    # Both give var(a) = T / (2 lambda) = 1 to within the boundary-tension corrections.
    assert 0.7 < var_b.mean() < 1.2


@pytest.mark.parametrize("order", [1, 4])
def test_connectivity_constraint_prevents_fragmentation(random_foam, order):
    """Acceptance 6: hot foam fragments without the constraint and never with it."""
    pieces = {}
    for connectivity in (False, True):
        model = PottsModel(
            random_foam,
            PottsParameters(neighbour_order=order, temperature=3.0, connectivity=connectivity),
            seed=3,
        )
        worst = []
        for _ in range(40):
            model.run(1)
            worst.append(max_component_count(model.state.labels))
        pieces[connectivity] = max(worst)
    assert pieces[False] >= 2
    assert pieces[True] == 1


def test_local_connectivity_test_is_sufficient(random_foam):
    """Every copy the local test allows keeps both bubbles in one piece (global check)."""
    model = PottsModel(random_foam, PottsParameters(temperature=6.0), seed=4)
    model.run(10)  # ragged, connected bubbles
    state, lattice = model.state, model.lattice
    labels = state.labels
    allowed = refused = 0
    for site in state.boundary_sites[: state.n_boundary]:
        y, x = divmod(int(site), lattice.nx)
        old = int(labels[y, x])
        ring = {int(labels[(y + dy) % lattice.ny, (x + dx) % lattice.nx]) for dy, dx in RING}
        for new in ring - {old}:
            ok = keeps_bubbles_connected(
                state.padded_labels, lattice.ring_offsets, lattice.padded_index(y, x), old, new
            )
            if not ok:
                refused += 1
                continue
            allowed += 1
            trial = labels.copy()
            trial[y, x] = new
            assert component_count(trial, old) == 1 and component_count(trial, new) == 1
    assert allowed > 300 and refused > 30


def test_only_listed_terms_are_built(random_foam):
    """Acceptance 9: a term the parameters do not list is never asked for its kernel."""
    before = KERNEL_REQUESTS.copy()
    model = PottsModel(random_foam, PottsParameters(area_stiffness=None), seed=0)
    model.run(1, sample_every=None)
    # The kernel that ran was specialised with the area slot typed None: compiled out.
    slot_types = [signature[-1].types for signature in metropolis_sweep.signatures]
    assert any(
        isinstance(t[1], types.NoneType) and not isinstance(t[0], types.NoneType)
        for t in slot_types
    )
    assert KERNEL_REQUESTS["area"] == before["area"]
    assert KERNEL_REQUESTS["drive"] == before["drive"]
    assert KERNEL_REQUESTS["boundary"] == before["boundary"] + 1
    PottsModel(random_foam, PottsParameters(boundary_energy=None, flow_velocity=0.01), seed=0)
    assert KERNEL_REQUESTS["boundary"] == before["boundary"] + 1
    assert KERNEL_REQUESTS["area"] == before["area"] + 1
    assert KERNEL_REQUESTS["drive"] == before["drive"] + 1


def test_without_area_term_areas_drift_freely(random_foam):
    # Behavioural side of acceptance 9: with the area slot empty nothing holds the areas.
    constrained = PottsModel(random_foam, PottsParameters(temperature=2.0), seed=1)
    free = PottsModel(random_foam, PottsParameters(temperature=2.0, area_stiffness=None), seed=1)
    for model in (constrained, free):
        model.run(100)
    spread = [np.std(m.state.area - m.target_area) for m in (constrained, free)]
    assert spread[0] < 2.0 < 5.0 < spread[1]


def test_checkpoint_resumes_bit_identically(random_foam):
    parameters = PottsParameters(temperature=1.5, flow_velocity=0.05, feedback_time=5.0)
    model = PottsModel(random_foam, parameters, seed=9)
    model.run(5)
    saved = model.checkpoint()
    first = model.run(7)
    labels_first = model.state.labels.copy()
    model.restore(saved)
    second = model.run(7)
    assert np.array_equal(labels_first, model.state.labels)
    assert [s["driving_force"] for s in first] == [s["driving_force"] for s in second]
    assert first[-1]["driving_force"] != first[0]["driving_force"]  # the feedback was active


@pytest.mark.parametrize("tile_size", [0, 16])
def test_saved_state_resumes_bit_identically(random_foam, tmp_path, tile_size):
    lattice = Lattice(*random_foam.shape, 4, tile_size)
    state = PottsState.from_labels(random_foam, lattice)
    sweep = Sweep(lattice, _all_terms(lattice, state), 1.5)
    rng = np.random.default_rng(21)
    sweep.run(state, rng, 5.0)
    state.rng_state = rng.bit_generator.state
    state.save(tmp_path / "state.npz")
    sweep.run(state, rng, 5.0)
    loaded = PottsState.load(tmp_path / "state.npz")
    resumed = np.random.default_rng()
    resumed.bit_generator.state = loaded.rng_state
    sweep.run(loaded, resumed, 5.0)
    assert np.array_equal(loaded.labels, state.labels) and loaded.time == state.time
    assert np.array_equal(loaded.boundary_sites, state.boundary_sites)
    assert loaded.consistency_errors(lattice) == []


def test_reverted_flickers_are_not_confirmed_changes(random_foam):
    from potts.model import NeighbourChange

    model = PottsModel(random_foam, PottsParameters(), seed=0)
    model.neighbour_changes = [
        NeighbourChange(10.0, 1, 2, gained=False),
        NeighbourChange(60.0, 1, 2, gained=True),  # regained 50 MCS later: a flicker
        NeighbourChange(70.0, 3, 4, gained=False),
        NeighbourChange(75.0, 5, 6, gained=True),
        NeighbourChange(400.0, 3, 4, gained=True),  # regained 330 MCS later: two real changes
    ]
    kept = [(c.time, c.bubble_a) for c in model.confirmed_changes(flicker_time=200.0)]
    assert kept == [(70.0, 3), (75.0, 5), (400.0, 3)]


def test_t1_pairing_joins_a_loss_and_a_nearby_gain():
    from potts.model import NeighbourChange
    from potts.observables import pair_t1_events

    changes = [
        NeighbourChange(100.0, 1, 2, False, 10.0, 10.0),
        NeighbourChange(110.0, 3, 4, True, 12.0, 9.0),  # the T1 partner: near in time and place
        NeighbourChange(115.0, 5, 6, True, 60.0, 40.0),  # far away: a half event
        NeighbourChange(120.0, 7, 8, False, 99.0, 10.0),  # across the periodic x edge from...
        NeighbourChange(125.0, 9, 10, True, 1.0, 11.0),  # ...this gain (distance 2.2)
    ]
    events = pair_t1_events(changes, (100, 50), max_time=50.0, max_distance=5.0)
    rows = [(e["bubble_a"], e["bubble_b"], e["bubble_c"], e["bubble_d"]) for e in events]
    assert rows == [(1, 2, 3, 4), (-1, -1, 5, 6), (7, 8, 9, 10)]


@pytest.mark.parametrize("sampling", ["boundary", "random"])
def test_cache_hints_never_change_the_states(random_foam, monkeypatch, sampling):
    # The label-row hints run only on large lattices; forced on here, the run must be the same
    # bit for bit, and so must the plain-Python twin's (whose prefetch does nothing).
    lattice = Lattice(*random_foam.shape, 4)
    start = PottsState.from_labels(random_foam, lattice)
    finals = []
    for hints_above, compiled in ((1 << 40, True), (0, True), (0, False)):
        monkeypatch.setattr("potts.sweep.PREFETCH_ROWS_ABOVE", hints_above)
        state = start.copy()
        sweep = Sweep(
            lattice, _all_terms(lattice, state), 2.0, sampling=sampling, compiled=compiled
        )
        assert (sweep._row_hints.size > 0) == (hints_above == 0)
        sweep.run(state, np.random.default_rng(3), duration=1e9, max_attempts=3000)
        finals.append(state)
    for other in finals[1:]:
        assert np.array_equal(finals[0].labels, other.labels)
        assert np.array_equal(finals[0].sum_x, other.sum_x) and finals[0].time == other.time
    assert finals[0].consistency_errors(lattice) == []


def test_padded_labels_follow_copies_across_the_periodic_edges(random_foam):
    # Copies at the edges write the site's images in the border; a long hot run crosses the
    # edges many times and the padded copy must still be the padding of the labels.
    lattice = Lattice(*random_foam.shape, 6)
    state = PottsState.from_labels(random_foam, lattice)
    edge_labels = np.concatenate([state.labels[[0, -1]].ravel(), state.labels[:, [0, -1]].ravel()])
    Sweep(lattice, _all_terms(lattice, state), 3.0).run(state, np.random.default_rng(8), 40.0)
    moved = np.concatenate([state.labels[[0, -1]].ravel(), state.labels[:, [0, -1]].ravel()])
    assert np.count_nonzero(moved != edge_labels) > 20  # the edges really changed
    assert np.array_equal(state.padded_labels, np.pad(state.labels, HALO, mode="wrap").ravel())
    assert state.consistency_errors(lattice) == []


@pytest.mark.parametrize("compiled", [True, False])
def test_exp_bound_rejects_only_numbers_the_exp_rejects(compiled):
    # The bound decides before the exp only where exp(-x) <= 1 / (1 + x + x^2/2 + x^3/6) makes
    # the decision certain: at the numbers closest to exp(-x) (a few ulp either side) and at
    # random ones, a rejection by the bound is a rejection by the exp, so the chain is the same.
    rejected = rejected_without_exp if compiled else rejected_without_exp.py_func
    rng = np.random.default_rng(5)
    for x in (0.0, 1e-300, 1e-12, 1e-6, 0.1, 0.5, 1.0, 2.0, 5.0, 20.0, 700.0, 1e5, np.inf):
        threshold = np.exp(-x)
        near = [threshold * (1 + k * 2.0**-52) for k in range(-8, 9)]
        for number in [*near, *rng.random(200)]:
            with np.errstate(invalid="ignore"):  # 0 * inf: NaN, left to the exp
                if rejected(number, x):
                    assert number >= np.exp(-x), (x, number)


def test_exp_bound_leaves_to_the_exp_little_more_than_the_accepted_share():
    # At x = dH / T = 1 and 2 the exp is computed for a number below 1 / (1 + x + x^2/2 +
    # x^3/6) = 0.375 and 0.158 only, against the acceptance exp(-x) = 0.368 and 0.135.
    numbers = np.random.default_rng(6).random(20_000)
    for x, bound in ((1.0, 0.375), (2.0, 3 / 19)):
        left = np.mean([not rejected_without_exp(number, x) for number in numbers])
        assert left == pytest.approx(bound, abs=0.01)
        assert left - np.exp(-x) < 0.025


def test_l2_size_is_read_from_sysfs_and_sets_the_hint_threshold(tmp_path):
    # The threshold is the sites whose tile data fit in the core's L2: 2 MiB gives the 1 << 17
    # of the 2 MiB Xeon it was set on; a 512 KiB L2 (Zen 3) a quarter of it.
    for level, kind, size in (("1", "Data", "32K"), ("2", "Unified", "512K")):
        index = tmp_path / f"index{level}"
        index.mkdir()
        for name, value in (("level", level), ("type", kind), ("size", size)):
            (index / name).write_text(value + "\n")
    assert l2_cache_bytes(str(tmp_path)) == 512 * 1024
    assert l2_cache_bytes(str(tmp_path / "absent")) == DEFAULT_L2_BYTES
    assert DEFAULT_L2_BYTES // TILE_BYTES_PER_SITE == 1 << 17
