"""``tools.cli``: bad input is one line on stderr and exit 2, never a traceback."""

from __future__ import annotations

import pytest

from plant.errors import ConfigError, SimulationError
from tools import cli


def _raise(exc: Exception) -> int:
    raise exc


@pytest.mark.parametrize("exc", [cli.UsageError("give --axis"), ConfigError("bad rate"),
                                 SimulationError("diverged"), FileNotFoundError("no such file")])
def test_bad_input_is_one_line_and_exit_2(exc: Exception, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.run("tool", lambda: _raise(exc)) == cli.EXIT_ERROR == 2
    assert capsys.readouterr().err == f"tool: error: {exc}\n"


def test_a_message_on_several_lines_is_joined(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.fail("tool", ConfigError("first\nsecond")) == 2
    assert capsys.readouterr().err == "tool: error: first second\n"


def test_the_body_s_exit_code_is_returned_and_other_errors_propagate() -> None:
    assert cli.run("tool", lambda: 1) == 1
    with pytest.raises(KeyError):
        cli.run("tool", lambda: _raise(KeyError("a bug, not bad input")))


def test_parser_usage_errors_raise_instead_of_exiting() -> None:
    p = cli.Parser(prog="tool")
    p.add_argument("--n", type=int)
    with pytest.raises(cli.UsageError, match="invalid int value"):
        p.parse_args(["--n", "x"])
    with pytest.raises(SystemExit) as info:  # --help still prints and exits 0
        p.parse_args(["--help"])
    assert info.value.code == 0
