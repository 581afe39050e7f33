"""The Potts attempt against the machine's limits (issue 13): the figures of ``foam bench --json``.

One run measures, interleaved, best chunk of several rounds:

* the attempt rate in cache: boundary attempts/s at 256^2, neighbour order 4, boundary + area +
  drive, connectivity on, T = 1, brick foam of 100-pixel bubbles;
* ms per MCS on the 1024^2 torus of 100-pixel brick bubbles at order 2 (the same terms), untiled
  and in 256^2 tiles, against Artistoo's ms per MCS on the same foam (:func:`artistoo_reference`:
  the figure ``benchmarks/artistoo_reference.js`` measured, given as ``ARTISTOO_MS_PER_MCS`` or
  as its JSON in ``ARTISTOO_REFERENCE_JSON``, else 141 ms, measured on an Intel Xeon on
  2026-12-16; the output names which);
* each of them for the kernel of :data:`BASELINE_COMMIT` too (the package as it was, extracted
  with ``git archive``), so a speed-up is a ratio measured in the same run on the same core;
* bytes per lattice site: every array the state holds, a buffer shared by views counted once;
* the machine: memory bandwidth (a streaming numba read of 512 MB) and latency (a pointer chase
  through a random cycle in an array of half the core's L2 as sysfs gives it, in a 1 MB one, the
  size of the in-cache case's data, and in a 512 MB one). On a 2 MiB L2 (the Intel Xeon of the
  first figures) the 1 MB chase stays in L2; on the AMD EPYC's 512 KiB L2 it runs from L3, and
  the in-cache case's bound is that of the 1 MB chase either way;
* two threads against one (:func:`potts_threads`): the tiled 3840^2 brick foam (1536^2 with
  ``--quick``) on ``potts.threads`` = 1 and 2, interleaved by round with the second core's
  availability (:func:`second_core.probe`, the vertex benchmark's probe), in wall time, and
  whether both chains ended in the same state.

Timing: process CPU time of each chunk (the machine may be shared: wall time would measure the
other tenants too) and wall time beside it; the threads are timed in wall time (the CPU time of
two threads is their sum), beside the probe that says what the other tenants left.

Bytes and operations per attempt (the model the fractions use; ``q`` the measured share of
attempts whose source label differs from the target's, ``a`` the share of copies, ``n`` the
stencil's neighbours, ``r`` its rows):

* every attempt: one SplitMix64 draw (2 multiplies, 3 xor-shifts, ~12 integer operations), one
  boundary-set entry (4 B), two labels (8 B), the clock (1 division): 3 random cache lines, a
  chain of 2 dependent loads (entry, then labels);
* a non-null attempt (q): the stencil, 2n label compares over r rows (r - 1 more lines), area,
  target area, centroid sum and force of both bubbles (8 loads, 8 lines where the bubbles do not
  fit in the cache), two float divisions, two floors, one exp: a chain of 3 (entry, label, area);
* a copy (a): the connectivity ring (8 loads), the unlike counts of the ring (3 lines written),
  the boundary set and positions (2-4 lines), the padded label and the per-bubble sums.

So the lines from memory per attempt on a lattice that does not fit in the cache are
``3 + q (r - 1) + 6 a`` (the per-bubble arrays, 40 B per bubble, stay in a 2 MiB L2 up to
~50 000 bubbles, in a 512 KiB one up to ~13 000, and in the 32 MiB L3 beyond) and the dependent
loads ``2 + q``. The bandwidth bound is bandwidth / (64 B x lines), the latency bound
1 / ((2 + q) x latency) (what a loop without look-ahead would reach).
"""

from __future__ import annotations

import importlib
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
# The kernel before issue 13's changes: the baseline every speed here is a ratio against.
BASELINE_COMMIT = "ec7f731"
# Artistoo's CPU ms per MCS, 1024^2 brick foam, order 2 (Moore): the fallback of
# artistoo_reference, measured on the Intel Xeon machine of 2026-12-16 (issue 13).
ARTISTOO_MS_PER_MCS = 141.0
LINE = 64  # bytes per cache line
# potts_threads' lattice side [pixel] and chunk [boundary attempts]: the largest multiple of
# 3 x 256 in 4096 (issue 13's 4096^2), and with --quick the smallest with two tiles of each
# colour per row (4 tiles of a colour to share).
THREADS_FULL = (3840, 4_000_000)
THREADS_QUICK = (1536, 1_000_000)


def baseline_package(commit: str = BASELINE_COMMIT):
    """The ``potts`` package of ``commit``, imported as ``potts_baseline`` (None without git)."""
    try:
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", commit, "potts"],
            capture_output=True,
            check=True,
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    folder = Path(tempfile.mkdtemp(prefix="potts_baseline_"))
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    (folder / "potts").rename(folder / "potts_baseline")
    sys.path.insert(0, str(folder))
    return importlib.import_module("potts_baseline")


def artistoo_reference() -> tuple[float, str]:
    """Artistoo's ms per MCS on the 1024^2 brick foam at order 2, and where it comes from.

    Returns
    -------
    ms_per_mcs : float
        Process CPU ms per MCS [ms]: ``ARTISTOO_MS_PER_MCS`` if set, else the best chunk
        (``ms_per_mcs_cpu_best``, as this module's own figures are best chunks) of the JSON of
        ``benchmarks/artistoo_reference.js`` named by ``ARTISTOO_REFERENCE_JSON``, else
        :data:`ARTISTOO_MS_PER_MCS` (141 ms, Intel Xeon, 2026-12-16).
    source : str
        Which of the three, with the file, date and machine of a JSON.
    """
    value = os.environ.get("ARTISTOO_MS_PER_MCS")
    if value:
        ms = _positive_ms(value, f"ARTISTOO_MS_PER_MCS = {value!r}")
        return ms, f"ARTISTOO_MS_PER_MCS={value}"
    file = os.environ.get("ARTISTOO_REFERENCE_JSON")
    if file:
        try:
            run = json.loads(Path(file).read_text())
            best = run["ms_per_mcs_cpu_best"]
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise SystemExit(
                f"ARTISTOO_REFERENCE_JSON = {file!r} is not allowed: expected a readable JSON "
                f"written by benchmarks/artistoo_reference.js, with ms_per_mcs_cpu_best ({error})"
            ) from None
        return _positive_ms(best, f"ms_per_mcs_cpu_best = {best!r} in {file}"), (
            f"{file}: best CPU chunk, {run.get('date')}, {run.get('cpu')}, "
            f"Artistoo {run.get('artistoo_commit')}"
        )
    return ARTISTOO_MS_PER_MCS, "fallback: 141 ms, Intel Xeon, 2026-12-16 (issue 13)"


def _positive_ms(value: object, what: str) -> float:
    """``value`` as a finite positive number of ms, or exit naming ``what``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not (np.isfinite(number) and number > 0.0):
        raise SystemExit(f"{what} is not allowed: expected a finite number of ms > 0")
    return number


def state_bytes(state) -> int:
    """Bytes of every ndarray attribute of a Potts state, shared buffers counted once."""
    buffers = {}
    for value in vars(state).values():
        if isinstance(value, np.ndarray):
            base = value if value.base is None else value.base
            buffers[id(base)] = base.nbytes
    return int(sum(buffers.values()))


def brick_foam(size: int, side: int = 10) -> np.ndarray:
    """size x size labels of side x side bricks, alternate rows shifted by half a brick."""
    yy, xx = np.mgrid[0:size, 0:size]
    row = yy // side
    column = ((xx + (row % 2) * (side // 2)) // side) % (size // side)
    return (row * (size // side) + column).astype(np.int32)


class Run:
    """One sweep (package, size, order, tile) timed in chunks of ``chunk_attempts``.

    ``options`` go to the package's ``Sweep`` (``threads=2``: the new package only).
    """

    def __init__(
        self,
        package,
        size,
        order,
        tile_size=0,
        chunk_attempts=2_000_000,
        compiled=True,
        **options,
    ):
        self.lattice = package.lattice.Lattice(size, size, order, tile_size)
        self.state = package.state.PottsState.from_labels(brick_foam(size), self.lattice)
        target = self.state.area.astype(float)
        terms = package.terms
        self.sweep = package.sweep.Sweep(
            self.lattice,
            [
                terms.BoundaryEnergy(self.lattice, 1.0),
                terms.AreaConstraint(target, 1.0),
                terms.CentreOfMassDrive(target, 0.05, size),
            ],
            1.0,
            compiled=compiled,
            **options,
        )
        self.rng = np.random.default_rng(1)
        self.sweep.run(self.state, self.rng, min(chunk_attempts, 20_000) / self.state.n_boundary)
        self.chunk = chunk_attempts / self.state.n_boundary  # MCS
        self.cpu = self.wall = np.inf  # best seconds per attempt
        self.cpu_mcs = self.wall_mcs = np.inf  # best seconds per MCS
        self.attempts = self.copies = 0

    def time_chunk(self) -> float:
        """Run one chunk; keep the best seconds per attempt and MCS; return the wall seconds."""
        start_cpu, start_wall = time.process_time(), time.perf_counter()
        start_time = self.state.time
        made, copies = self.sweep.run(self.state, self.rng, self.chunk)
        cpu, wall = time.process_time() - start_cpu, time.perf_counter() - start_wall
        mcs = self.state.time - start_time
        self.cpu, self.wall = min(self.cpu, cpu / made), min(self.wall, wall / made)
        self.cpu_mcs, self.wall_mcs = min(self.cpu_mcs, cpu / mcs), min(self.wall_mcs, wall / mcs)
        self.attempts += made
        self.copies += copies
        return wall

    def non_null_share(self) -> float:
        """q: the share of attempts whose source differs from the target (mean unlike / 8)."""
        counts = self.state.unlike_count.ravel()
        return float(counts[counts > 0].mean() / 8)


@njit(cache=True)
def _stream(values):
    total = 0
    for k in range(values.size):
        total += values[k]
    return total


@njit(cache=True)
def _chase(successor, steps):
    index = 0
    for _ in range(steps):
        index = successor[index]
    return index


def _cycle(n: int, rng: np.random.Generator) -> np.ndarray:
    """A random single cycle through 0..n-1 (Sattolo): every load depends on the previous one."""
    order = rng.permutation(n)
    successor = np.empty(n, dtype=np.int64)
    successor[order] = np.roll(order, -1)
    return successor


def machine_limits(rounds: int = 5) -> dict:
    """Streaming read bandwidth [GB/s] and pointer-chase latencies [ns], best of ``rounds``.

    ``latency_l2_ns`` in an array of half the core's L2 (``l2_bytes``, from sysfs),
    ``latency_1mb_ns`` in a 1 MB array (the working set of the in-cache case; in L2 only where
    the L2 holds 2 MiB), ``latency_memory_ns`` in a 512 MB one (page walks included).
    """
    from potts.sweep import l2_cache_bytes

    l2_bytes = l2_cache_bytes()
    values = np.ones(64 * 2**20, dtype=np.int64)  # 512 MB
    chases = {
        "latency_l2_ns": _cycle(max(l2_bytes // 16, 1024), np.random.default_rng(1)),
        "latency_1mb_ns": _cycle(2**17, np.random.default_rng(2)),
        "latency_memory_ns": _cycle(2**26, np.random.default_rng(3)),
    }
    _stream(values[:10]), _chase(chases["latency_1mb_ns"], 10)
    bandwidth = 0.0
    best = dict.fromkeys(chases, np.inf)
    steps = 2_000_000
    for _ in range(rounds):
        start = time.process_time()
        _stream(values)
        bandwidth = max(bandwidth, values.nbytes / (time.process_time() - start) / 1e9)
        for name, successor in chases.items():
            start = time.process_time()
            _chase(successor, steps)
            best[name] = min(best[name], (time.process_time() - start) / steps * 1e9)
    return {"bandwidth_GB_s": bandwidth, "l2_bytes": l2_bytes} | best


def potts_threads(
    size: int = 3840, rounds: int = 5, chunk_attempts: int = 4_000_000, tile_size: int = 256
) -> dict:
    """``potts.threads`` = 2 against 1 on the tiled ``size``^2 brick foam, and the second core.

    Order 4, boundary + area + drive, connectivity on, T = 1, ``tile_size``^2 tiles (the tile
    counts must be multiples of 3 for the threads to share a colour's tiles). Each round times
    :func:`second_core.probe` on 1 and 2 threads, then one chunk of ``chunk_attempts`` boundary
    attempts (the MCS they take at the start) on 1 and on 2 threads, in alternating order. Wall
    time: the figures are each run's best chunk and median round, the per-round speed-up and
    availability (median and best round), and whether both chains ended in the same state (they
    are the same bit for bit on any number of threads).

    Returns
    -------
    dict
        The figures, rates in boundary attempts per second of wall time [1/s]; or
        ``{"skipped": why}`` when numba's pool has no second thread for the probe.
    """
    import numba
    from second_core import probe

    import potts

    if numba.config.NUMBA_NUM_THREADS < 2:
        return {"skipped": "NUMBA_NUM_THREADS < 2: no second thread for the probe"}
    load_at_start, start = list(os.getloadavg()), time.perf_counter()
    runs = {n: Run(potts, size, 4, tile_size, chunk_attempts, threads=n) for n in (1, 2)}
    probe(1), probe(2)  # compile / load
    in_threads = []
    per_round = []
    for round_ in range(rounds):
        order = (1, 2) if round_ % 2 == 0 else (2, 1)
        row = {f"probe_{count}": probe(count) for count in order}
        for count in order:
            run = runs[count]
            before = run.attempts
            row[f"wall_{count}"] = run.time_chunk()
            row[f"attempts_{count}"] = run.attempts - before
            in_threads.append(run.sweep.last_run_in_threads == (count > 1))
        per_round.append(row)
    rate = {
        count: np.array([r[f"attempts_{count}"] / r[f"wall_{count}"] for r in per_round])
        for count in (1, 2)
    }
    speedup = rate[2] / rate[1]
    availability = np.array([r["probe_1"] / r["probe_2"] for r in per_round])
    one, two = runs[1].state, runs[2].state
    tiles = size // tile_size
    return {
        "lattice": f"{size}^2",
        "size": size,
        "tile_size": tile_size,
        "tiles": tiles * tiles,
        "tiles_per_colour": (tiles // 3) ** 2,
        "conditions": (
            "brick foam of 100-pixel bubbles, order 4, boundary + area + drive, connectivity on, "
            f"T = 1, {tile_size}^2 tiles, 0.25-MCS visits, {rounds} rounds of one chunk each on "
            "1 and 2 threads (alternating order) with the second-core probe, wall time"
        ),
        "chunk_attempts": int(np.median([r["attempts_1"] for r in per_round])),
        "chunk_mcs": runs[1].chunk,
        "rounds": rounds,
        "load_average_at_start": load_at_start,
        "attempts_per_s_1_thread_best": float(rate[1].max()),
        "attempts_per_s_2_threads_best": float(rate[2].max()),
        "attempts_per_s_1_thread_median_round": float(np.median(rate[1])),
        "attempts_per_s_2_threads_median_round": float(np.median(rate[2])),
        "speedup_median_round": float(np.median(speedup)),
        "speedup_best_round": float(speedup.max()),
        "speedup_best_chunks": float(rate[2].max() / rate[1].max()),
        "second_core_availability_median": float(np.median(availability)),
        "second_core_availability_best": float(availability.max()),
        "speedup_over_availability_median_round": float(np.median(speedup / availability)),
        "ran_in_threads_every_chunk": all(in_threads),
        "same_state_after_all_rounds": bool(
            one.time == two.time
            and np.array_equal(one.labels, two.labels)
            and np.array_equal(one.area, two.area)
        ),
        "per_round": per_round,
        "seconds": time.perf_counter() - start,
        "load_average_at_end": list(os.getloadavg()),
    }


def potts_figures(rounds: int = 5, quick: bool = False) -> dict:
    """Every issue-13 figure of the Potts engine from one run (see the module docstring).

    ``quick`` runs the threads on :data:`THREADS_QUICK` instead of :data:`THREADS_FULL`.
    """
    import potts

    baseline = baseline_package()
    packages = {"new": potts} | ({"baseline": baseline} if baseline is not None else {})
    cases = {
        (name, label): Run(package, *config)
        for name, package in packages.items()
        for label, config in (
            ("in_cache", (256, 4)),
            ("1024_order2_untiled", (1024, 2, 0, 1_000_000)),
            ("1024_order2_tiled", (1024, 2, 256, 1_000_000)),
        )
    }
    reference = Run(potts, 256, 4, chunk_attempts=10_000, compiled=False)
    for _ in range(rounds):
        for case in cases.values():
            case.time_chunk()
    reference.time_chunk()
    limits = machine_limits(rounds)
    figures: dict = {
        "conditions": (
            "brick foam of 100-pixel bubbles, boundary + area + drive, connectivity on, T = 1, "
            f"best of {rounds} interleaved chunks, process CPU time (wall beside it)"
        ),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "baseline_commit": BASELINE_COMMIT if baseline is not None else None,
        "load_average": list(os.getloadavg()),
        **limits,
    }
    fast = cases["new", "in_cache"]
    figures["in_cache_256_order4"] = _rates(cases, "in_cache", figures) | {
        "plain_python_attempts_per_s": 1 / reference.cpu,
        "vs_plain_python": reference.cpu / fast.cpu,
    }
    for label in ("1024_order2_untiled", "1024_order2_tiled"):
        figures[label] = _rates(cases, label, figures)
    best = min(figures[k]["ms_per_mcs"] for k in ("1024_order2_untiled", "1024_order2_tiled"))
    figures["ms_per_mcs_1024_order2"] = best
    artistoo, source = artistoo_reference()
    figures["artistoo_ms_per_mcs"] = artistoo
    figures["artistoo_source"] = source
    figures["vs_artistoo"] = artistoo / best
    figures["vs_artistoo_141_ms"] = ARTISTOO_MS_PER_MCS / best  # against the 2026-12-16 figure
    big = cases["new", "1024_order2_untiled"].state
    figures["bytes_per_site"] = state_bytes(big) / big.labels.size
    if baseline is not None:
        old = cases["baseline", "1024_order2_untiled"].state
        figures["baseline_bytes_per_site"] = state_bytes(old) / old.labels.size
    figures["attempts_per_s"] = figures["in_cache_256_order4"]["attempts_per_s"]
    size, chunk = THREADS_QUICK if quick else THREADS_FULL
    figures["threads"] = potts_threads(size, rounds, chunk)
    return figures


def _rates(cases: dict, label: str, limits: dict) -> dict:
    """Rates of one configuration, its ratio to the baseline and its fractions of the limits."""
    case = cases["new", label]
    q = case.non_null_share()
    a = case.copies / case.attempts
    rows = 2 * int(np.abs(case.lattice.stencil[:, 0]).max()) + 1
    lines = 3 + q * (rows - 1) + 6 * a
    chain = 2 + q
    in_cache = label == "in_cache"
    latency = limits["latency_1mb_ns"] if in_cache else limits["latency_memory_ns"]
    rate = 1 / case.cpu
    out = {
        "attempts_per_s": rate,
        "wall_attempts_per_s": 1 / case.wall,
        "ms_per_mcs": case.cpu_mcs * 1e3,
        "wall_ms_per_mcs": case.wall_mcs * 1e3,
        "non_null_share": q,
        "copy_share": a,
        "lines_per_attempt": lines,
        "bytes_per_attempt": LINE * lines,
        "dependent_loads_per_attempt": chain,
        "latency_bound_attempts_per_s": 1e9 / (chain * latency),
        "fraction_of_latency_bound": rate * chain * latency * 1e-9,
    }
    if not in_cache:
        bound = limits["bandwidth_GB_s"] * 1e9 / (LINE * lines)
        out |= {"bandwidth_bound_attempts_per_s": bound, "fraction_of_bandwidth": rate / bound}
    if ("baseline", label) in cases:
        old = cases["baseline", label]
        out |= {
            "baseline_attempts_per_s": 1 / old.cpu,
            "baseline_ms_per_mcs": old.cpu_mcs * 1e3,
            "speedup_vs_baseline": old.cpu / case.cpu,
        }
    return out
