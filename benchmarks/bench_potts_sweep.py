"""Benchmark of the Potts Metropolis sweep: copy attempts per second on one core.

Run from the repository root::

    .venv/bin/python benchmarks/bench_potts_sweep.py          # 256^2, 1024^2, 4096^2
    .venv/bin/python benchmarks/bench_potts_sweep.py --quick  # 256^2 and 1024^2 only
    .venv/bin/python benchmarks/bench_potts_sweep.py --json   # issue 13's figures, as JSON
    .venv/bin/python benchmarks/bench_potts_sweep.py --json --quick  # threads on 1536^2

``--json`` prints the figures of :func:`potts_limits.potts_figures` instead (attempts/s in cache,
ms per MCS at 1024^2 order 2, bytes per site, bandwidth, latency, the fractions of the limits,
the ratios to the kernel before issue 13, and ``threads``: two threads against one on 3840^2
with the second core's availability measured in the same rounds; ``--json --quick`` runs that
on 1536^2): see ``benchmarks/potts_limits.py``.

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
  threads on the largest lattice that 768-pixel steps fit (tile counts multiples of 3; no
  probe of the second core here: ``--json`` has one);
* the same lattice with the area and drive terms listed but inert (lambda ~ 0, f = 0: the same
  dynamics) against not listed: what is not listed is not compiled in and costs nothing;
* the plain-Python reference loop (the same code, ``compiled=False``) on 256^2: the ratio;
* MCS/s on the default-sized foam (24 x 14 hexagonal bubbles of 100 pixels, LB of 20).

How: every case is set up once, then timed in rounds, each round one chunk of every case in
turn; a case's figure is its best chunk. The machine may be shared (another tenant on the other
core), and its speed drifts by 2x over minutes: interleaving puts the chunks that a ratio
compares close in time, and the best chunk is the one least disturbed.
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


class Case:
    """One benchmarked sweep: a lattice, its terms and options, ready to run timed chunks.

    ``inert=True`` gives the area and drive terms negligible coefficients (lambda = 1e-12,
    f = 0): they are computed but change dH by < 1e-9, so the dynamics is that of the run
    without them (only zero-cost copies now draw an acceptance number, ~exp(-1e-12)) and the
    time difference is their cost. A chunk runs the MCS that ``attempts`` boundary attempts
    take at the start, so tiled and untiled sweeps do the same work.
    """

    def __init__(
        self,
        labels,
        names,
        attempts,
        connectivity=True,
        compiled=True,
        inert=False,
        tile_size=0,
        visit_duration=0.25,
        threads=1,
    ):
        self.lattice = Lattice(*labels.shape, 4, tile_size)
        self.state = PottsState.from_labels(labels, self.lattice)
        target = self.state.area.astype(float)
        available = {
            "boundary": lambda: BoundaryEnergy(self.lattice, 1.0),
            "area": lambda: AreaConstraint(target, 1e-12 if inert else 1.0),
            "drive": lambda: CentreOfMassDrive(target, 0.0 if inert else 0.05, self.lattice.nx),
        }
        terms = [available[name]() for name in names]
        self.sweep = Sweep(
            self.lattice,
            terms,
            1.0,
            connectivity=connectivity,
            visit_duration=visit_duration,
            threads=threads,
            compiled=compiled,
        )
        self.rng = np.random.default_rng(1)
        self.sweep.run(self.state, self.rng, min(attempts, 20_000) / self.state.n_boundary)
        self.chunk = attempts / self.state.n_boundary  # MCS
        self.best = (0.0, 0.0)  # boundary attempts/s, site attempts/s
        self.attempts = self.accepted = 0

    def time_chunk(self) -> None:
        start, start_time = time.perf_counter(), self.state.time
        done, accepted = self.sweep.run(self.state, self.rng, self.chunk)
        elapsed = time.perf_counter() - start
        sites = (self.state.time - start_time) * self.lattice.n_sites / elapsed
        self.best = max(self.best, (done / elapsed, sites))
        self.attempts += done
        self.accepted += accepted

    @property
    def rate(self) -> float:
        return self.best[0]

    @property
    def site_rate(self) -> float:
        return self.best[1]

    @property
    def accepted_fraction(self) -> float:
        return self.accepted / self.attempts

    @property
    def boundary_fraction(self) -> float:
        return self.state.n_boundary / self.lattice.n_sites


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick",
        action="store_true",
        help="skip the 4096^2 lattice (with --json: the threads on 1536^2, not 3840^2)",
    )
    parser.add_argument("--rounds", type=int, default=4, help="timed chunks per case")
    parser.add_argument("--json", action="store_true", help="issue 13's figures as JSON")
    args = parser.parse_args()
    if args.json:
        import json

        from potts_limits import potts_figures

        figures = potts_figures(max(args.rounds, 5), quick=args.quick)
        print(json.dumps({"machine": machine(), **figures}, indent=1))
        return
    print(f"machine: {machine()}")
    print(f"python {platform.python_version()}, numpy {np.__version__}")
    full = ("boundary", "area", "drive")
    sizes = [(256, 5_000_000), (1024, 5_000_000)] + ([] if args.quick else [(4096, 8_000_000)])
    largest, large_chunk = sizes[-1]
    untiled = {size: Case(brick_foam(size), full, chunk) for size, chunk in sizes}
    tiled = {size: Case(brick_foam(size), full, chunk, tile_size=TILE) for size, chunk in sizes[1:]}
    visits = {
        visit: Case(brick_foam(largest), full, large_chunk, tile_size=TILE, visit_duration=visit)
        for visit in (0.05, 1.0)
    }
    visits[0.25] = tiled[largest]
    threaded_size = largest - largest % (3 * TILE)
    threads = {}
    if threaded_size >= 6 * TILE:  # at least two tiles of each colour per row
        threads = {
            count: Case(brick_foam(threaded_size), full, large_chunk, tile_size=TILE, threads=count)
            for count in (1, 2)
        }
    small = brick_foam(256)
    variants = {
        "boundary + inert area + inert drive": Case(small, full, 5_000_000, inert=True),
        "boundary + inert area": Case(small, ("boundary", "area"), 5_000_000, inert=True),
        "boundary + inert drive": Case(small, ("boundary", "drive"), 5_000_000, inert=True),
        "boundary only": Case(small, ("boundary",), 5_000_000, inert=True),
        "boundary only, connectivity off": Case(
            small, ("boundary",), 5_000_000, connectivity=False, inert=True
        ),
    }
    reference = Case(small, full, 10_000, compiled=False)
    cases = [*untiled.values(), *tiled.values(), *visits.values(), *threads.values()]
    cases += [*variants.values(), reference]
    for _ in range(args.rounds):
        for case in dict.fromkeys(cases):  # each case once per round
            case.time_chunk()

    print(f"\norder 4, boundary + area + drive, connectivity on, T = 1 (best of {args.rounds})")
    print(
        f"{'lattice':>10} {'boundary att/s':>15} {'site att/s':>12} {'accepted':>9} {'B/N':>6} "
        f"{'ns/attempt':>11} {'vs 256^2':>9}"
    )
    base = untiled[256].rate
    for size, case in untiled.items():
        print(
            f"{size:>5}^2    {case.rate:15.3e} {case.site_rate:12.3e} "
            f"{case.accepted_fraction:9.2%} {case.boundary_fraction:6.2f} "
            f"{1e9 / case.rate:11.1f} {base / case.rate:8.2f}x"
        )
    print(
        f"\ntiled sweeps (potts.tile_size = {TILE}, potts.tile_visit_mcs = 0.25): each tile's data "
        "stay in the core's cache"
    )
    print(
        f"{'lattice':>10} {'boundary att/s':>15} {'site att/s':>12} {'vs untiled':>11} "
        f"{'vs 256^2':>9}"
    )
    for size, case in tiled.items():
        print(
            f"{size:>5}^2    {case.rate:15.3e} {case.site_rate:12.3e} "
            f"{case.rate / untiled[size].rate:10.2f}x {base / case.rate:8.2f}x"
        )
    if threads:
        print(
            f"\n2 threads, {threaded_size}^2 in {TILE}^2 tiles (tile counts multiples of 3): "
            f"{threads[2].rate:.3e} boundary att/s, {threads[2].rate / threads[1].rate:.2f}x "
            "one thread (the same states)"
        )
    print(f"\nwhat a tile visit's length costs ({largest}^2, tile {TILE}; shorter is more exact)")
    for visit, case in sorted(visits.items()):
        print(
            f"  tile_visit_mcs = {visit:<5} {case.site_rate:12.3e} site att/s  "
            f"({case.rate:.3e} boundary)"
        )
    print("\nwhat is not listed costs nothing (256^2; area and drive inert: same dynamics)")
    for title, case in variants.items():
        print(
            f"  {title:<40} {case.rate:10.3e} attempts/s  (accepted {case.accepted_fraction:.3%})"
        )
    print(f"\nplain-Python reference loop, 256^2: {reference.rate:.3e} attempts/s")
    print(f"compiled / reference: {base / reference.rate:.0f}x")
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
