"""Bad input on the command line: exit status 2, the key named, no output left behind."""

from __future__ import annotations

import pytest

from compare.cli import main


@pytest.mark.parametrize(
    ("args", "named"),
    [
        (["--set", "foam.colour=3"], "foam.colour"),
        (["--set", "effects.t1.epsilon=-0.05"], "effects.t1.epsilon"),
        (["--set", "large_bubble.area_ratio=500"], "large_bubble.area_ratio"),
        (["--set", "foam.ny=7"], "foam.ny"),
        (["--set", "nodot"], "nodot"),
    ],
)
def test_bad_scene_keys_exit_2_and_write_nothing(tmp_path, capsys, args, named):
    out = tmp_path / "out"
    status = main(["run", "default", "--quiet", "--out", str(out), *args])
    assert status == 2
    assert named in capsys.readouterr().err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == []  # not even a temporary folder


def test_unreadable_scene_file_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    status = main(["run", str(tmp_path / "missing.toml"), "--quiet", "--out", str(out)])
    assert status == 2
    assert "missing.toml" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_existing_output_is_never_overwritten_without_force(tmp_path, capsys):
    out = tmp_path / "keep"
    out.mkdir()
    (out / "precious.txt").write_text("results a user asked to keep")
    status = main(["run", "quick", "--quiet", "--out", str(out)])
    assert status == 2
    assert "already exists" in capsys.readouterr().err
    assert (out / "precious.txt").read_text() == "results a user asked to keep"
