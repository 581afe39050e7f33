"""Bad input to ``foam run``: exit status 2, one line naming the key or path, nothing left behind.

One table: each row is the command line (after ``foam run``) and the words the one-line message
must hold. The command runs in an empty folder holding only the files the table needs; after
it, the folder holds exactly those files again (no output, no temporary, no partial folder).
"""

from __future__ import annotations

import pytest

from compare.cli import EXIT_BAD_INPUT, main

FILES = {
    "broken.toml": "[foam\nnx = 12\n",
    "nan.toml": '[foam]\nkind = "hexagonal"\nnx = 12\nny = 8\n[effects.flow]\nvelocity = nan\n',
    "colour.toml": '[foam]\nkind = "hexagonal"\nnx = 12\nny = 8\ncolour = "blue"\n',
    "afile": "not a folder\n",
}

# (case, arguments after `foam run`, words the message must contain)
CASES = [
    ("malformed TOML", ["broken.toml"], ["broken.toml", "not valid TOML"]),
    ("missing scene file", ["missing.toml"], ["missing.toml"]),
    ("unknown key in a file", ["colour.toml"], ["foam.colour"]),
    ("unknown key", ["quick", "--set", "foam.colour=1"], ["foam.colour"]),
    ("unknown section", ["quick", "--set", "colour.x=1"], ["[colour]"]),
    ("override without =", ["quick", "--set", "foam.nx"], ["foam.nx"]),
    ("string for an int", ["quick", "--set", "foam.nx=abc"], ["foam.nx", "int"]),
    ("float for an int", ["quick", "--set", "foam.nx=1.5"], ["foam.nx", "int"]),
    ("bool for a float", ["quick", "--set", "effects.flow.velocity=true"], ["velocity"]),
    ("unknown word", ["quick", "--set", "run.duration_unit=parsec"], ["run.duration_unit"]),
    ("NaN in a file", ["nan.toml"], ["effects.flow.velocity", "nan"]),
    ("NaN", ["quick", "--set", "effects.flow.velocity=nan"], ["effects.flow.velocity"]),
    ("infinity", ["quick", "--set", "effects.flow.velocity=inf"], ["effects.flow.velocity"]),
    ("minus infinity", ["quick", "--set", "potts.temperature=-inf"], ["potts.temperature"]),
    ("NaN in a list", ["quick", "--set", "large_bubble.position=[nan, 0.5]"], ["position"]),
    ("zero bubbles", ["quick", "--set", "foam.nx=0"], ["foam.nx"]),
    ("negative temperature", ["quick", "--set", "potts.temperature=-1"], ["potts.temperature"]),
    ("too few samples", ["quick", "--set", "run.samples=1"], ["run.samples"]),
    ("epsilon above 0.5", ["quick", "--set", "effects.t1.epsilon=0.9"], ["effects.t1.epsilon"]),
    ("negative seed", ["quick", "--seed", "-1"], ["foam.seed"]),
    ("transient after the end", ["quick", "--set", "run.transient=20"], ["run.transient"]),
    ("odd hexagonal rows", ["quick", "--set", "foam.ny=7"], ["foam.ny"]),
    ("LB larger than the box", ["quick", "--set", "large_bubble.area_ratio=1000"], ["area_ratio"]),
    ("LB outside the box", ["quick", "--set", "large_bubble.position=[2, 0.5]"], ["position"]),
    ("box too small for L", ["quick", "--set", "foam.nx=4"], ["foam.nx", "line L"]),
    (
        "resolution too coarse",
        ["quick", "--model", "potts", "--set", "potts.pixels_per_bubble=4"],
        ["potts.pixels_per_bubble"],
    ),
    ("units overflow", ["quick", "--set", "foam.gap=1e300"], ["foam.gap"]),
    ("v0 beyond 1e4 U", ["quick", "--set", "effects.flow.velocity=1e300"], ["velocity"]),
    ("a billion steps", ["quick", "--set", "run.duration=1e30"], ["run.duration"]),
    (
        "Potts window under 3 MCS",
        ["quick", "--model", "potts", "--set", "effects.flow.velocity=1e300"],
        ["run.duration"],
    ),
    ("out under a file", ["quick", "--out", "afile/run"], ["afile/run"]),
    ("out exists", ["quick", "--out", "afile"], ["afile", "--force"]),
    ("checkpoint interval < 0", ["quick", "--checkpoint-every", "-1"], ["--checkpoint-every"]),
    ("checkpoint interval NaN", ["quick", "--checkpoint-every", "nan"], ["--checkpoint-every"]),
    ("resume from nowhere", ["--resume", "nowhere"], ["nowhere"]),
    ("no scene", ["--quiet"], ["scene"]),
]


@pytest.mark.parametrize(("arguments", "words"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_exits_2_with_one_line_and_leaves_nothing(
    arguments, words, tmp_path, monkeypatch, capsys
):
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    status = main(["run", *arguments, "--quiet"])
    captured = capsys.readouterr()
    message = captured.err.strip()
    assert status == EXIT_BAD_INPUT, message or captured.out
    assert message.startswith("foam: error:") and "\n" not in message
    for word in words:
        assert word in message
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert not (tmp_path / "results").exists()
