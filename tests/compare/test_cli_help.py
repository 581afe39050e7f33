"""Every help text renders: argparse expands %-formats in help strings, so a bare '%' (as in
'95 % interval') crashes `foam --help` with a TypeError instead of printing the usage."""

import pytest

from compare.cli import build_parser, main


def _subcommands() -> list[str]:
    parser = build_parser()
    choices = next(a for a in parser._actions if a.dest == "command").choices  # noqa: SLF001
    return sorted(choices)


@pytest.mark.parametrize("argv", [["--help"]] + [[name, "--help"] for name in _subcommands()])
def test_help_prints_usage_and_exits_zero(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 0
    assert "usage: foam" in capsys.readouterr().out
