"""Benchmark of the Potts Metropolis sweep: copy attempts per second on one core.

Run from the repository root::

    .venv/bin/python benchmarks/bench_potts_sweep.py          # 256^2, 1024^2, 4096^2
    .venv/bin/python benchmarks/bench_potts_sweep.py --quick  # 256^2 and 1024^2 only

What is measured
----------------
* attempts/s of the compiled sweep at neighbour order 4 with the area constraint and the drive
  (and the boundary energy), T = 1, on brick-wall foams of 100-pixel bubbles (three-fold
  vertices like a hexagonal foam), after a warm-up MCS; fewer attempts on the big lattices.
  Two units: *boundary attempts* (what the kernel makes, each drawn from the boundary set) and
  *site attempts* = N x MCS/s, the textbook random-site count that the same MCS would cost,
  which is the unit of Artistoo's published figure (1000^2 sites / 249 ms per MCS = 4e6/s).
  Site attempts = boundary attempts x N / B. The cost per attempt against 256^2 shows how
  close the cost per MCS is to linear in N;
* the same at 1024^2 and 4096^2 with tiled sweeps (256^2 tiles, 0.25-MCS visits), against
  untiled at the same size and against untiled 256^2, and the cost of the visit length, the
  tiled sweep's accuracy knob (its bias is measured in tests/potts/test_tiles.py); and two
  threads on the largest lattice that 768-pixel steps fit (tile counts multiples of 3);
* the same lattice with the area and drive terms listed but inert (lambda ~ 0, f = 0: the same
  dynamics) against not listed: what is not listed is not compiled in and costs nothing;
* the plain-Python reference loop (the same code, ``compiled=False``) on 256^2: the ratio;
* MCS/s on the default-sized foam (24 x 14 hexagonal bubbles of 100 pixels, LB of 20).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from potts.lattice import Lattice  # noqa: E402
from potts.model import PottsModel, PottsParameters  # noqa: E402
from potts.state import PottsState  # noqa: E402
from potts.sweep import Sweep  # noqa: E402
from potts.terms import AreaConstraint, BoundaryEnergy, CentreOfMassDrive  # noqa: E402
from tests.potts.foams import hexagonal_foam, merge_bubbles  # noqa: E402

BRICK = 10  # bubble side [pixel]: 100-pixel bubbles
TILE = 256  # tile side of the tiled rows [pixel]: 25 bubbles, its data about 0.7 MB


def brick_foam(size: int) -> np.ndarray:
    """size x size labels of 10 x 10 bricks, alternate rows shifted by half a brick."""
    per_row = size // BRICK
    yy, xx = np.mgrid[0:size, 0:size]
    row = yy // BRICK
    column = ((xx + (row % 2) * (BRICK // 2)) // BRICK) % per_row
    return (row * per_row + column).astype(np.int32)


def machine() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def attempt_rate(
    labels,
    names,
    attempts,
    connectivity=True,
    compiled=True,
    seed=1,
    inert=False,
    tile_size=0,
    visit_duration=0.25,
    threads=1,
):
    """Copy attempts per second for the listed terms (seconds measured after a warm-up).

    Each timed chunk runs the MCS that ``attempts / 3`` boundary attempts take at the start,
    so tiled and untiled sweeps do the same work. Returns ``(boundary attempts/s, site
    attempts/s, accepted fraction, B/N)`` of the fastest chunk.

    ``inert=True`` gives the area and drive terms negligible coefficients (lambda = 1e-12,
    f = 0): they are computed but change dH by < 1e-9, so the dynamics is that of the run
    without them (only zero-cost copies now draw an acceptance number, ~exp(-1e-12)) and the
    time difference is their cost.
    """
    lattice = Lattice(*labels.shape, 4, tile_size)
    state = PottsState.from_labels(labels, lattice)
    target = state.area.astype(float)
    available = {
        "boundary": lambda: BoundaryEnergy(lattice, 1.0),
        "area": lambda: AreaConstraint(target, 1e-12 if inert else 1.0),
        "drive": lambda: CentreOfMassDrive(target, 0.0 if inert else 0.05, lattice.nx),
    }
    terms = [available[name]() for name in names]
    sweep = Sweep(
        lattice,
        terms,
        1.0,
        connectivity=connectivity,
        visit_duration=visit_duration,
        threads=threads,
        compiled=compiled,
    )
    rng = np.random.default_rng(seed)
    sweep.run(state, rng, min(attempts, 20_000) / state.n_boundary)  # compile, warm caches
    chunk = attempts / 3 / state.n_boundary  # MCS
    # Best of three chunks: the machine may be shared, and a slow chunk measures the others.
    best, best_sites, total, total_accepted = 0.0, 0.0, 0, 0
    for _ in range(3):
        start, start_time = time.perf_counter(), state.time
        done, accepted = sweep.run(state, rng, chunk)
        elapsed = time.perf_counter() - start
        if done / elapsed > best:
            best = done / elapsed
            best_sites = (state.time - start_time) * lattice.n_sites / elapsed
        total += done
        total_accepted += accepted
    return best, best_sites, total_accepted / total, state.n_boundary / lattice.n_sites


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 4096^2 lattice")
    args = parser.parse_args()
    print(f"machine: {machine()}")
    print(f"python {platform.python_version()}, numpy {np.__version__}")
    full = ("boundary", "area", "drive")
    sizes = [(256, 20_000_000), (1024, 20_000_000)]
    if not args.quick:
        sizes.append((4096, 10_000_000))
    print("\norder 4, boundary + area + drive, connectivity on, T = 1")
    print(
        f"{'lattice':>10} {'boundary att/s':>15} {'site att/s':>12} {'accepted':>9} {'B/N':>6} "
        f"{'ns/attempt':>11} {'vs 256^2':>9}"
    )
    rates = {}
    for size, attempts in sizes:
        rate, site_rate, accepted, fraction = attempt_rate(brick_foam(size), full, attempts)
        rates[size] = rate
        print(
            f"{size:>5}^2    {rate:15.3e} {site_rate:12.3e} {accepted:9.2%} {fraction:6.2f} "
            f"{1e9 / rate:11.1f} {rates[256] / rate:8.2f}x"
        )
    print(
        f"\ntiled sweeps (potts.tile_size = {TILE}, potts.tile_visit_mcs = 0.25): each tile's data "
        "stay in the core's cache"
    )
    print(
        f"{'lattice':>10} {'boundary att/s':>15} {'site att/s':>12} {'vs untiled':>11} "
        f"{'vs 256^2':>9}"
    )
    for size, attempts in sizes[1:]:
        rate, site_rate, _, _ = attempt_rate(brick_foam(size), full, 2 * attempts, tile_size=TILE)
        print(
            f"{size:>5}^2    {rate:15.3e} {site_rate:12.3e} {rate / rates[size]:10.2f}x "
            f"{rates[256] / rate:8.2f}x"
        )
    size = sizes[-1][0]
    threaded = size - size % (3 * TILE)
    if threaded >= 6 * TILE:  # at least two tiles of each colour per row
        labels = brick_foam(threaded)
        one, _, _, _ = attempt_rate(labels, full, 2 * sizes[-1][1], tile_size=TILE)
        two, _, _, _ = attempt_rate(labels, full, 2 * sizes[-1][1], tile_size=TILE, threads=2)
        print(
            f"\n2 threads, {threaded}^2 in {TILE}^2 tiles (tile counts multiples of 3): "
            f"{two:.3e} boundary att/s, {two / one:.2f}x one thread in the same run "
            "(the same states)"
        )
    print(f"\nwhat a tile visit's length costs ({size}^2, tile {TILE}; shorter is more exact)")
    for visit in (0.05, 0.25, 1.0):
        rate, site_rate, _, _ = attempt_rate(
            brick_foam(size), full, 2 * sizes[-1][1], tile_size=TILE, visit_duration=visit
        )
        print(f"  tile_visit_mcs = {visit:<5} {site_rate:12.3e} site att/s  ({rate:.3e} boundary)")
    print("\nwhat is not listed costs nothing (256^2; area and drive inert: same dynamics)")
    labels = brick_foam(256)
    variants = [
        ("boundary + inert area + inert drive", full, True),
        ("boundary + inert area", ("boundary", "area"), True),
        ("boundary + inert drive", ("boundary", "drive"), True),
        ("boundary only", ("boundary",), True),
        ("boundary only, connectivity off", ("boundary",), False),
    ]
    for title, names, connectivity in variants:
        rate, _, accepted, _ = attempt_rate(labels, names, 20_000_000, connectivity, inert=True)
        print(f"  {title:<40} {rate:10.3e} attempts/s  (accepted {accepted:.3%})")
    reference, _, _, _ = attempt_rate(labels, full, 30_000, compiled=False)
    print(f"\nplain-Python reference loop, 256^2: {reference:.3e} attempts/s")
    print(f"compiled / reference: {rates[256] / reference:.0f}x")
    foam = hexagonal_foam(24, 14, 100)
    ny, nx = foam.shape
    foam = merge_bubbles(foam, (0.3 * nx, 0.5 * ny), 20)
    model = PottsModel(foam, PottsParameters(temperature=1.0, flow_velocity=0.04), seed=1)
    model.run(20, sample_every=None)
    start = time.perf_counter()
    model.run(500, sample_every=10)
    elapsed = time.perf_counter() - start
    print(
        f"\ndefault foam ({ny} x {nx} sites, {model.state.n_bubbles} bubbles, v0 = 0.04, "
        f"samples every 10 MCS): {500 / elapsed:.0f} MCS/s"
    )


if __name__ == "__main__":
    main()
