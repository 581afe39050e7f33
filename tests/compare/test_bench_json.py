"""``foam bench --json``: one JSON object from the benchmarks that print JSON."""

import json
import textwrap

from compare.cli import _bench_json


def test_bench_json_merges_the_outputs_and_lists_the_scripts_without_json(tmp_path, capsys):
    with_json = tmp_path / "bench_with.py"
    with_json.write_text(
        textwrap.dedent(
            """
            import json, sys
            assert sys.argv[1:] == ["--json"]  # parsed by argparse as "--json" in real scripts
            print(json.dumps({"attempts_per_s": 3.5e7}))
            """
        )
    )
    without = tmp_path / "bench_without.py"
    without.write_text("print('a table')\n")
    assert _bench_json([with_json, without], quick=False) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["with"] == {"attempts_per_s": 3.5e7}
    assert "skipped" in figures["without"]


def test_bench_json_reports_a_failing_script_and_its_status(tmp_path, capsys):
    broken = tmp_path / "bench_broken.py"
    broken.write_text('import sys\nflag = "--json"\nsys.exit("no figures today")\n')
    assert _bench_json([broken], quick=False) == 1
    assert json.loads(capsys.readouterr().out)["broken"] == {"error": ["no figures today"]}
