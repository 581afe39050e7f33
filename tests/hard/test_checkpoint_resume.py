"""A `foam run` killed with SIGKILL and resumed gives the uninterrupted outputs, bit for bit.

The killed run is a real subprocess; the kill comes at a random moment after its first
checkpoint (``--checkpoint-every``), while it still runs. The reference is the same command
without checkpoints, run in this process: the outputs (summary but its wall time, trajectory,
T1 events) must be equal as written, to the last digit; so checkpointing itself changes nothing.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from compare.checkpoints import CHECKPOINT_FILE, RESUME_FILE, partial_folder
from compare.cli import EXIT_BAD_INPUT, main

# Short runs of the quick scene (seconds); the checkpoint interval is a few samples.
CASES = {
    "vertex": ["--set", "run.duration=8", "--checkpoint-every", "0.5"],
    "potts": ["--set", "run.duration=40", "--checkpoint-every", "2"],
}
WALL_KEYS = ("wall_seconds",)


def _command(model: str, out: Path, *extra: str) -> list[str]:
    return ["run", "quick", "--model", model, "--quiet", "--out", str(out), *extra]


def _outputs(folder: Path) -> tuple[dict, str, str]:
    summary = json.loads((folder / "summary.json").read_text())
    for key in WALL_KEYS:
        summary.pop(key)
    # Where the relaxed start came from (computed, or reused from this process's memory, as
    # the resume in this process reuses the reference's) is not part of the run's identity.
    summary.pop("relax_reused", None)
    if isinstance(summary.get("relax"), dict):
        summary["relax"] = {k: v for k, v in summary["relax"].items() if k != "reused"}
    trajectory = (folder / "trajectory.csv").read_text()
    return summary, trajectory, (folder / "t1_events.csv").read_text()


def _kill_after_a_checkpoint(arguments: list[str], out: Path, at_random: bool) -> None:
    """Start ``foam`` and SIGKILL it after its first checkpoint (``at_random``: at a random
    moment within one checkpoint interval after its second one, the interval measured on this
    run, so neither numba's compilation nor the machine's load can make it finish first);
    fail if it finished first."""
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    process = subprocess.Popen([sys.executable, "-m", "compare", *arguments], env=env)
    checkpoint = partial_folder(out) / CHECKPOINT_FILE
    deadline = time.monotonic() + 120

    def wait_for(condition) -> None:
        while not condition() and process.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)

    wait_for(checkpoint.exists)
    if at_random:
        first = time.monotonic()
        written = checkpoint.stat().st_mtime_ns if checkpoint.exists() else 0
        wait_for(lambda: checkpoint.exists() and checkpoint.stat().st_mtime_ns != written)
        interval = time.monotonic() - first
        time.sleep(np.random.default_rng().uniform(0.0, interval))
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert not out.exists() and checkpoint.exists()


@pytest.mark.parametrize("model", sorted(CASES))
def test_a_killed_run_resumes_to_the_uninterrupted_outputs(model, tmp_path):
    reference = tmp_path / "reference"
    settings = CASES[model][:2]
    assert main(_command(model, reference, *settings)) == 0
    killed = tmp_path / "killed"
    # Killed within one checkpoint interval after its second checkpoint, of 16 (vertex) or 20
    # (Potts): the run cannot have finished by then.
    _kill_after_a_checkpoint(_command(model, killed, *CASES[model]), killed, at_random=True)
    saved = json.loads((partial_folder(killed) / RESUME_FILE).read_text())
    assert saved["model"] == model
    assert main(["run", "--resume", str(partial_folder(killed)), "--quiet"]) == 0
    assert not partial_folder(killed).exists()
    assert not (killed / CHECKPOINT_FILE).exists() and not (killed / RESUME_FILE).exists()
    expected, got = _outputs(reference), _outputs(killed)
    assert got[0] == expected[0]
    assert got[1] == expected[1], "trajectories differ"
    assert got[2] == expected[2], "T1 events differ"


@pytest.fixture(scope="module")
def unfinished(tmp_path_factory):
    """The partial folder of a vertex run killed after its first checkpoint."""
    out = tmp_path_factory.mktemp("resume") / "run"
    arguments = _command("vertex", out, "--set", "run.duration=8", "--checkpoint-every", "0.5")
    _kill_after_a_checkpoint(arguments, out, at_random=False)
    return partial_folder(out)


@pytest.mark.parametrize(
    ("arguments", "named"),
    [
        (["default"], "another scene"),
        (["--set", "foam.seed=2"], "another scene"),
        (["--model", "potts"], "vertex model"),
        (["--out", "elsewhere"], "writes to"),
    ],
)
def test_a_resume_of_another_run_is_refused(unfinished, arguments, named, capsys):
    before = sorted(p.name for p in unfinished.iterdir())
    assert main(["run", *arguments, "--resume", str(unfinished), "--quiet"]) == EXIT_BAD_INPUT
    message = capsys.readouterr().err.strip()
    assert named in message and "\n" not in message
    assert sorted(p.name for p in unfinished.iterdir()) == before


def test_a_resume_folder_of_another_version_is_refused(unfinished, capsys, tmp_path):
    copy = tmp_path / "copy.partial"
    copy.mkdir()
    record = json.loads((unfinished / RESUME_FILE).read_text())
    (copy / RESUME_FILE).write_text(json.dumps({**record, "version": "0.0.1"}))
    (copy / CHECKPOINT_FILE).write_bytes((unfinished / CHECKPOINT_FILE).read_bytes())
    assert main(["run", "--resume", str(copy), "--quiet"]) == EXIT_BAD_INPUT
    assert "0.0.1" in capsys.readouterr().err
    assert not (tmp_path / "copy").exists()


def test_a_fresh_run_does_not_overwrite_unfinished_checkpoints(unfinished, capsys):
    out = unfinished.with_name(unfinished.name.removesuffix(".partial"))
    command = _command("vertex", out, "--set", "run.duration=8", "--checkpoint-every", "0.5")
    assert main(command) == EXIT_BAD_INPUT
    assert "--resume" in capsys.readouterr().err
    assert (unfinished / CHECKPOINT_FILE).exists()


def test_sigterm_keeps_the_checkpoints_and_says_how_to_resume(tmp_path):
    out = tmp_path / "run"
    arguments = _command("vertex", out, "--set", "run.duration=8", "--checkpoint-every", "0.5")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    process = subprocess.Popen(
        [sys.executable, "-m", "compare", *arguments], env=env, stderr=subprocess.PIPE, text=True
    )
    checkpoint = partial_folder(out) / CHECKPOINT_FILE
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    process.send_signal(signal.SIGTERM)
    _, stderr = process.communicate()
    assert process.returncode == 130
    assert "--resume" in stderr and str(partial_folder(out)) in stderr
    assert checkpoint.exists() and not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_a_damaged_checkpoint_is_refused_and_kept(unfinished, capsys, tmp_path):
    copy = tmp_path / "damaged.partial"
    copy.mkdir()
    (copy / RESUME_FILE).write_bytes((unfinished / RESUME_FILE).read_bytes())
    (copy / CHECKPOINT_FILE).write_bytes((unfinished / CHECKPOINT_FILE).read_bytes()[:100])
    assert main(["run", "--resume", str(copy), "--quiet"]) == EXIT_BAD_INPUT
    assert "cannot be read" in capsys.readouterr().err
    assert sorted(p.name for p in copy.iterdir()) == [CHECKPOINT_FILE, RESUME_FILE]
    assert not (tmp_path / "damaged").exists()
