"""``tools.cli``: bad input is one line on stderr and exit 2, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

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


def test_an_output_path_is_checked_before_any_work(tmp_path: Path) -> None:
    cli.check_output(tmp_path / "r.json", "--json")  # a new file in a writable folder
    with pytest.raises(cli.UsageError, match=r"^--json .*: folder .* does not exist$"):
        cli.check_output(tmp_path / "nope" / "r.json", "--json")
    with pytest.raises(cli.UsageError, match="is a folder"):
        cli.check_output(tmp_path, "--csv")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if not os.access(locked, os.W_OK):  # root writes anywhere
            with pytest.raises(cli.UsageError, match="not writable"):
                cli.check_output(locked / "r.xml", "--junit")
    finally:
        locked.chmod(0o700)
    assert not (tmp_path / "r.json").exists()  # nothing created


def test_version_is_the_package_s_or_pyproject_s() -> None:
    declared = tomllib.loads((Path(__file__).resolve().parents[2] / "pyproject.toml").read_text())
    assert cli.version() == declared["project"]["version"]
    assert cli.version("no-such-package-here") == declared["project"]["version"]


TOOLS = [("fcu", "fcu"), ("tools.stepcmd", "stepcmd"), ("tools.tune", "fcu-tune"),
         ("tools.paper_tables", "paper-tables")]


@pytest.mark.parametrize(("module", "name"), TOOLS)
def test_every_console_tool_says_its_version(module: str, name: str) -> None:
    """``--version``: the tool's name and the package's version, exit 0, nothing run."""
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.run([sys.executable, "-m", module, "--version"], capture_output=True, text=True,
                          timeout=60, check=False, cwd=root)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"{name} {cli.version()}"


@pytest.mark.parametrize(("module", "args"), [
    ("tools.paper_tables", ["--json", "/nonexistent-dir/x.json"]),
    ("tools.paper_tables", ["--markdown", "/nonexistent-dir/x.md"]),
    ("tools.tune", ["--axis", "roll", "--law", "pd", "--out", "/nonexistent-dir/g.yaml"])])
def test_an_output_path_that_cannot_be_written_is_refused_before_any_work(module: str,
                                                                         args: list[str]) -> None:
    """One line and exit 2 at once, not after the tables are flown or the tuner has run."""
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.run([sys.executable, "-m", module, *args], capture_output=True, text=True, timeout=60,
                          check=False, cwd=root)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "does not exist" in proc.stderr, proc.stderr


def test_an_optional_module_missing_names_the_extra_to_install() -> None:
    cli.require_module("json", "--json", "none")  # present: nothing happens
    with pytest.raises(cli.UsageError, match=r"--plot needs no_such_module_xyz, which is not installed: "
                                             r"pip install 'fcu-emulator\[plot\]'"):
        cli.require_module("no_such_module_xyz", "--plot", "plot")
