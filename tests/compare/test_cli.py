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


def test_bench_json_collects_each_benchmark_and_reports_a_failure(tmp_path, capsys):
    import json

    from compare.cli import _bench_json

    good = tmp_path / "bench_good.py"
    good.write_text(
        "import json, sys\n"
        "print('table', file=sys.stderr)\n"
        "print(json.dumps({'rate': 2.5, 'quick': '--quick' in sys.argv}))\n"
    )
    bad = tmp_path / "bench_bad.py"
    bad.write_text("import sys\nprint('not json')\nsys.exit(3)\n")
    status = _bench_json([good, bad], quick=True)
    report = json.loads(capsys.readouterr().out)
    assert report["benchmarks"]["good"] == {"rate": 2.5, "quick": True}
    assert "exit status 3" in report["benchmarks"]["bad"]["error"]
    assert status == 3  # a failed benchmark is not hidden in the JSON


def test_bench_unknown_name_exits_2(capsys):
    assert main(["bench", "--json", "no_such_bench"]) == 2
    assert "no_such_bench" in capsys.readouterr().err


def test_bench_quick_leaves_out_the_slow_benchmark_unless_named(monkeypatch):
    """`foam bench --json --quick` skips time_to_answer and says so in the JSON's "skipped";
    named, it runs with --quick; the full run (no --quick) runs it."""
    from compare import cli

    seen = []
    monkeypatch.setattr(
        cli, "_bench_json", lambda scripts, quick, skipped=None: seen.append((scripts, skipped))
    )
    for argv in (["--quick"], ["--quick", "time_to_answer"], []):
        main(["bench", "--json", *argv])
    names = [[s.stem.removeprefix("bench_") for s in scripts] for scripts, _ in seen]
    assert "time_to_answer" not in names[0] and "vertex_step" in names[0]
    assert set(seen[0][1]) == {"time_to_answer"}
    assert names[1] == ["time_to_answer"] and not seen[1][1]
    assert "time_to_answer" in names[2] and not seen[2][1]
