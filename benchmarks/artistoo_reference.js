#!/usr/bin/env node
/*
 * Artistoo's ms per MCS on the foam of `benchmarks/potts_limits.py`, measured on this machine.
 *
 * Artistoo (https://github.com/ingewortel/artistoo, the JavaScript cellular Potts model) is an
 * external dependency of this script only: nothing of it is in this repository. Get its
 * CommonJS build and the one package it requires, e.g.:
 *
 *   git clone https://github.com/ingewortel/artistoo /work/artistoo-src
 *   mkdir -p /work/artistoo-lib
 *   git -C /work/artistoo-src archive HEAD build package.json | tar -x -C /work/artistoo-lib
 *   git -C /work/artistoo-src rev-parse HEAD > /work/artistoo-lib/COMMIT
 *   npm install --prefix /work/artistoo-lib/build mersenne-twister@^1.1.0
 *
 * then run (one core, about 5 s):
 *
 *   node benchmarks/artistoo_reference.js /work/artistoo-lib/build/artistoo-cjs.js \
 *     > artistoo.json
 *
 * and give the result to potts_limits: ARTISTOO_REFERENCE_JSON=artistoo.json foam bench --json
 * potts_sweep (or ARTISTOO_MS_PER_MCS=<ms>); without either it uses 141 ms (Intel Xeon,
 * 2026-12-16).
 *
 * The build may also be given as ARTISTOO_CJS=path. Options: --size=1024 --side=10 --seed=1
 * --warmup=2 (MCS) --chunks=9 --chunk-mcs=2, i.e. MCS 2 to 20 from the brick start, about the
 * window potts_limits times its own figure in (5 or more chunks of 1e6 attempts, 2.6 MCS each,
 * from the start). The Artistoo commit is ARTISTOO_COMMIT, else the file COMMIT beside the
 * build's folder, else `git rev-parse HEAD` there, else null.
 *
 * The model is the one potts_limits times for its "ms per MCS, 1024^2, order 2" figure, less
 * what Artistoo does not have: the labels of potts_limits.brick_foam (10 x 10 bricks,
 * alternate rows shifted by half a brick; 1024 is not a multiple of 10, so the seam column
 * holds 140-pixel bricks and the last row 40-pixel ones, as in the Python foam), each cell's
 * target area its initial area (one Artistoo cell kind per distinct area), periodic in x and
 * y, T = 1, J = 1 between any two different cells, area constraint lambda = 1, Moore
 * neighbourhood (Artistoo's Grid2D default, 8 neighbours = order 2), no drive and no
 * connectivity constraint (the Python figure has both). Artistoo's MCS is ours: a copy
 * attempt draws its target from the set of B border pixels and advances time by 1/B.
 *
 * Output (JSON on stdout): process CPU ms per MCS (process.cpuUsage(), user + system) and
 * wall ms per MCS, median and best of the chunks; CPU ns per attempt (an MCS makes about B
 * attempts, B averaged over it: the foam roughens, B grows from 3.78e5 to 4.4e5 in the first
 * 5 MCS and to 4.8e5 by MCS 60, and an MCS costs more with it); B at the start and end; the
 * cells' areas after the run against their targets, so the foam is seen to be the same foam;
 * node version, Artistoo commit and version, lattice, cell count, load average.
 */
"use strict";

const fs = require("fs");
const os = require("os");
const path = require("path");
const { execFileSync } = require("child_process");

function options(argv) {
	const opts = { size: 1024, side: 10, seed: 1, warmup: 2, chunks: 9, "chunk-mcs": 2 };
	let build = process.env.ARTISTOO_CJS || null;
	for (const arg of argv) {
		const match = /^--([a-z-]+)=(.*)$/.exec(arg);
		if (match) {
			if (!(match[1] in opts)) throw new Error(`unknown option --${match[1]}`);
			opts[match[1]] = Number(match[2]);
		} else {
			build = arg;
		}
	}
	if (!build) {
		throw new Error("give the path to Artistoo's build/artistoo-cjs.js (or ARTISTOO_CJS)");
	}
	return { build: path.resolve(build), ...opts };
}

function artistooCommit(build) {
	if (process.env.ARTISTOO_COMMIT) return process.env.ARTISTOO_COMMIT;
	const root = path.dirname(path.dirname(build));
	try {
		return fs.readFileSync(path.join(root, "COMMIT"), "utf8").trim();
	} catch (_) {
		/* no COMMIT file */
	}
	try {
		return execFileSync("git", ["-C", root, "rev-parse", "HEAD"], { stdio: "pipe" })
			.toString()
			.trim();
	} catch (_) {
		return null;
	}
}

function artistooVersion(build) {
	try {
		const file = path.join(path.dirname(path.dirname(build)), "package.json");
		return JSON.parse(fs.readFileSync(file, "utf8")).version || null;
	} catch (_) {
		return null;
	}
}

/* The label of pixel (x, y): potts_limits.brick_foam, row y, column x. */
function brickLabel(x, y, size, side) {
	const perRow = Math.floor(size / side);
	const row = Math.floor(y / side);
	const column = Math.floor((x + (row % 2) * Math.floor(side / 2)) / side) % perRow;
	return row * perRow + column;
}

function buildModel(CPM, size, side, seed) {
	const labels = new Int32Array(size * size);
	let cells = 0;
	for (let y = 0; y < size; y++) {
		for (let x = 0; x < size; x++) {
			const label = brickLabel(x, y, size, side);
			labels[y * size + x] = label;
			cells = Math.max(cells, label + 1);
		}
	}
	const area = new Int32Array(cells);
	for (const label of labels) area[label]++;
	// One cell kind per distinct target area; kind 0 is Artistoo's background (absent here).
	const targets = [...new Set(area)].sort((a, b) => a - b);
	const kinds = targets.length + 1;
	const J = [];
	for (let k = 0; k < kinds; k++) {
		J.push(Array.from({ length: kinds }, (_, m) => (k === 0 || m === 0 ? 0 : 1)));
	}
	const C = new CPM.CPM([size, size], {
		torus: [true, true],
		seed: seed,
		T: 1,
		J: J,
		LAMBDA_V: [0, ...targets.map(() => 1)],
		V: [0, ...targets],
	});
	const ids = new Int32Array(cells);
	for (let label = 0; label < cells; label++) {
		ids[label] = C.makeNewCellID(targets.indexOf(area[label]) + 1);
	}
	for (let y = 0; y < size; y++) {
		for (let x = 0; x < size; x++) {
			C.setpix([x, y], ids[labels[y * size + x]]);
		}
	}
	const target = new Map();
	for (let label = 0; label < cells; label++) target.set(ids[label], area[label]);
	return { C, ids, target, targets };
}

function areaStats(C, ids, target) {
	let sum = 0, min = Infinity, max = -Infinity, dev = 0, maxDev = 0, alive = 0;
	let bulkSum = 0, bulkMin = Infinity, bulkMax = -Infinity, bulk = 0;
	for (const id of ids) {
		const a = C.getVolume(id) || 0;
		const t = target.get(id);
		if (a > 0) alive++;
		sum += a;
		min = Math.min(min, a);
		max = Math.max(max, a);
		dev += Math.abs(a - t);
		maxDev = Math.max(maxDev, Math.abs(a - t));
		if (t === 100) {
			bulk++;
			bulkSum += a;
			bulkMin = Math.min(bulkMin, a);
			bulkMax = Math.max(bulkMax, a);
		}
	}
	return {
		cells_alive: alive,
		mean: sum / ids.length,
		min: min,
		max: max,
		mean_abs_minus_target: dev / ids.length,
		max_abs_minus_target: maxDev,
		target_100_cells: bulk,
		target_100_mean: bulkSum / bulk,
		target_100_min: bulkMin,
		target_100_max: bulkMax,
	};
}

function median(values) {
	const s = [...values].sort((a, b) => a - b);
	const n = s.length;
	return n % 2 ? s[(n - 1) / 2] : (s[n / 2 - 1] + s[n / 2]) / 2;
}

function main() {
	const opts = options(process.argv.slice(2));
	const CPM = require(opts.build);
	const built = Date.now();
	const { C, ids, target, targets } = buildModel(CPM, opts.size, opts.side, opts.seed);
	const buildSeconds = (Date.now() - built) / 1e3;
	const borderStart = C.borderpixels.length;
	for (let t = 0; t < opts.warmup; t++) C.timeStep();
	const borderWarm = C.borderpixels.length;
	const cpu = [], wall = [], perAttempt = [];
	const border = new Float64Array(opts["chunk-mcs"] + 1);
	for (let chunk = 0; chunk < opts.chunks; chunk++) {
		const cpu0 = process.cpuUsage();
		const wall0 = process.hrtime.bigint();
		border[0] = C.borderpixels.length;
		for (let t = 0; t < opts["chunk-mcs"]; t++) {
			C.timeStep();
			border[t + 1] = C.borderpixels.length;
		}
		const used = process.cpuUsage(cpu0);
		const elapsed = Number(process.hrtime.bigint() - wall0) / 1e6;
		// An MCS makes about B attempts (time advances 1/B each): B averaged over the MCS.
		let attempts = 0;
		for (let t = 0; t < opts["chunk-mcs"]; t++) attempts += (border[t] + border[t + 1]) / 2;
		cpu.push((used.user + used.system) / 1e3 / opts["chunk-mcs"]);
		wall.push(elapsed / opts["chunk-mcs"]);
		perAttempt.push(((used.user + used.system) * 1e3) / attempts);
	}
	const out = {
		what: "Artistoo ms per MCS, brick foam of potts_limits.brick_foam, order 2, T = 1, J = 1, lambda = 1",
		date: new Date().toISOString().replace(/\.\d+Z$/, "Z"),
		ms_per_mcs_cpu_median: median(cpu),
		ms_per_mcs_cpu_best: Math.min(...cpu),
		ms_per_mcs_wall_median: median(wall),
		ms_per_mcs_wall_best: Math.min(...wall),
		ns_per_attempt_cpu_median: median(perAttempt),
		ns_per_attempt_cpu_best: Math.min(...perAttempt),
		ms_per_mcs_cpu_chunks: cpu,
		ms_per_mcs_wall_chunks: wall,
		chunks: opts.chunks,
		mcs_per_chunk: opts["chunk-mcs"],
		warmup_mcs: opts.warmup,
		mcs_total: C.time,
		border_pixels: { start: borderStart, after_warmup: borderWarm, end: C.borderpixels.length },
		area: areaStats(C, ids, target),
		target_areas: targets,
		lattice: [opts.size, opts.size],
		torus: [true, true],
		brick_side: opts.side,
		cells: ids.length,
		neighbours: C.grid.neighi(0).length,
		seed: opts.seed,
		build_seconds: buildSeconds,
		node: process.version,
		artistoo_commit: artistooCommit(opts.build),
		artistoo_version: artistooVersion(opts.build),
		artistoo_build: opts.build,
		cpu: os.cpus()[0].model,
		load_average: os.loadavg(),
	};
	process.stdout.write(JSON.stringify(out, null, 1) + "\n");
}

main();
