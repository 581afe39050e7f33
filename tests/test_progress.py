"""Progress bars people can read: captured on a pseudo-terminal, and absent when not a terminal.

A bar prints numbers with at most 4 significant digits (the run bar counts flow lengths or model
time with 3; tqdm's clock and percentages have 2-3), and nothing prints a bar when standard error
is not a terminal unless ``--progress`` asks for it.
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import os
import pty
import re
import struct
import sys
import termios
import threading

import pytest

from compare.cli import main
from compare.scene import load_scene
from compare.sweep import RunSpec, run_many

# A short run of the quick scene: one flow length after a 0.2 transient, 20 samples (~1 s).
SHORT = ["--set", "run.duration=1.0", "--set", "run.transient=0.2", "--set", "run.samples=20"]
MAX_SIGNIFICANT = 4
ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
NUMBER = re.compile(r"(?<![\w.])(\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")


def significant_digits(number: str) -> int:
    """Digits of a printed number that carry information: "0.0212" 3, "3.20" 3, "1000" 1."""
    mantissa = re.split(r"[eE]", number)[0]
    digits = mantissa.replace(".", "").lstrip("0")
    if "." not in mantissa:
        digits = digits.rstrip("0")  # 1000 printed as an integer claims one digit
    return len(digits)


def test_significant_digits_reads_the_issues_example():
    # The bar of the issue: 16 digits of model time would have been caught.
    assert significant_digits("0.02118843951706515") == 16
    assert [significant_digits(n) for n in ("0.0212", "3.20", "1000", "00", "41")] == [
        3,
        3,
        1,
        0,
        2,
    ]


class Terminal:
    """A pseudo-terminal of 100 columns standing in for this process's stdout and stderr."""

    def __init__(self) -> None:
        self.master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
        self.file = io.TextIOWrapper(os.fdopen(slave, "wb", buffering=0), write_through=True)
        self.chunks: list[bytes] = []
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        # Drain the master side so that a full pty buffer never blocks the writer.
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:  # the slave side was closed
                return
            if not data:
                return
            self.chunks.append(data)

    def close(self) -> str:
        """Close the terminal and return everything written to it, escapes removed."""
        self.file.close()
        self.reader.join(timeout=10)
        os.close(self.master)
        return ANSI.sub("", b"".join(self.chunks).decode(errors="replace"))


@contextlib.contextmanager
def on_terminal():
    """Write this process's stdout and stderr to a pseudo-terminal; yields the Terminal.

    Set inside the test body: pytest's own capture resets sys.stdout and sys.stderr between
    the set-up and the call of a test.
    """
    term = Terminal()
    saved = sys.stdout, sys.stderr
    sys.stdout = sys.stderr = term.file
    try:
        yield term
    finally:
        sys.stdout, sys.stderr = saved
        if not term.file.closed:
            term.close()


def long_numbers(text: str) -> list[str]:
    return [m.group(0) for m in NUMBER.finditer(text) if significant_digits(m.group(0)) > 4]


@pytest.mark.parametrize(
    ("unit_args", "counted"),
    [
        ([], "1/1 flow lengths"),
        # 0.03 s of vertex time (about 0.1 flow length): the bar counts seconds instead.
        (["--set", "run.duration_unit=model_time", "--set", "run.duration=0.03",
          "--set", "run.transient=0.005"], "0.03/0.03 s"),
    ],
)  # fmt: skip
def test_run_bar_on_a_terminal_prints_short_numbers(tmp_path, unit_args, counted):
    args = ["run", "quick", "--model", "vertex", "--out", str(tmp_path / "out")]
    with on_terminal() as terminal:
        status = main([*args, *SHORT, *unit_args])
        text = terminal.close()
    assert status == 0, text
    assert "%|" in text and counted in text, text  # a bar was drawn, and it ran to the end
    assert long_numbers(text) == [], text


def test_no_bar_when_not_a_terminal_unless_asked(tmp_path, capsys):
    assert main(["run", "quick", "--model", "vertex", "--out", str(tmp_path / "a"), *SHORT]) == 0
    assert "%|" not in capsys.readouterr().err
    args = ["run", "quick", "--model", "vertex", "--out", str(tmp_path / "b"), "--progress"]
    assert main([*args, *SHORT]) == 0
    err = capsys.readouterr().err
    assert "%|" in err and "flow lengths" in err


def fake_runner(scene: dict, model: str) -> dict:
    """A run that costs nothing: v0 with many digits, the LB at half of it."""
    v0 = scene["effects"]["flow"]["velocity"]
    return {"v0": v0, "lb_relative_velocity": -v0 / 2, "migrating": False}


def test_sweep_bar_shows_cached_failed_and_v0_briefly(tmp_path):
    quick = load_scene("quick")
    specs = [
        RunSpec(quick.with_overrides([f"effects.flow.velocity={v!r}"]), "vertex")
        for v in (0.0123456789, 0.0234567891)
    ]
    with on_terminal() as terminal:
        run_many(specs[:1], workers=1, cache_dir=tmp_path, runner=fake_runner, progress=None)
        run_many(specs, workers=1, cache_dir=tmp_path, runner=fake_runner, progress=None)
        text = terminal.close()
    # The second sweep found the first run in the cache and computed the other.
    assert "2/2" in text and "cached=1" in text and "failed=0" in text, text
    assert "v0=0.0235" in text, text  # the v0 of the last run, 3 significant digits
    assert long_numbers(text) == [], text
