"""The console scripts of ``pyproject.toml``: each is installed, answers ``--help`` and ``--version``
under the name it was started by, and the checkout shims in ``tools/`` do the same."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tools import cli

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS: dict[str, str] = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))[
    "project"]["scripts"]
#: Where ``pip install`` puts the console scripts of the running interpreter's environment.
BIN = Path(sys.executable).parent
#: The checkout shims (``tools/NAME``) and the name each tool gives itself there.
SHIMS = {"stepcmd": "stepcmd", "tune": "fcu-tune", "paper_tables": "paper-tables"}


def _run(cmd: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, check=False, cwd=ROOT)


def test_the_family_and_its_aliases_are_declared() -> None:
    """fcu and fcu-<job>; the names before the family stay as aliases of the same entry points."""
    assert all(name == "fcu" or name.startswith("fcu-") for name in SCRIPTS if name not in
               ("stepcmd", "paper-tables"))
    assert SCRIPTS["stepcmd"] == SCRIPTS["fcu-step"] and SCRIPTS["paper-tables"] == SCRIPTS["fcu-tables"]
    assert {"fcu", "fcu-tune"} <= SCRIPTS.keys()


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_every_declared_script_is_installed_and_answers_help_and_version(name: str) -> None:
    script = BIN / name
    assert script.exists(), f"{script} is missing: pip install -e '.[dev]' after editing [project.scripts]"
    help_ = _run([str(script), "--help"])
    assert help_.returncode == 0, help_.stderr
    assert help_.stdout.startswith(f"usage: {name} "), help_.stdout.splitlines()[:1]
    version = _run([str(script), "--version"])
    assert version.returncode == 0 and version.stdout.strip() == f"{name} {cli.version()}", version


@pytest.mark.parametrize("name", sorted(n for n in SCRIPTS if n != "fcu-logplot"))
def test_a_usage_error_is_one_line_under_the_name_used(name: str) -> None:
    """Exit 2 and one ``NAME: error:`` line (argparse's usage text aside, for the tools that keep it)."""
    proc = _run([str(BIN / name), "--no-such-option"])
    assert proc.returncode == 2 and proc.stdout == ""
    assert f"{name}: error: unrecognized arguments: --no-such-option" in proc.stderr, proc.stderr


@pytest.mark.parametrize(("shim", "name"), sorted(SHIMS.items()))
def test_the_checkout_shims_run_the_same_tools(shim: str, name: str) -> None:
    proc = _run([sys.executable, str(ROOT / "tools" / shim), "--version"])
    assert proc.returncode == 0 and proc.stdout.strip() == f"{name} {cli.version()}", proc


def test_prog_is_the_name_started_else_the_module_s(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["/venv/bin/fcu-step", "--help"])
    assert cli.prog("stepcmd", "fcu-step") == "fcu-step"
    monkeypatch.setattr(sys, "argv", ["/repo/tools/stepcmd.py"])  # python -m tools.stepcmd
    assert cli.prog("stepcmd", "fcu-step") == "stepcmd"
    monkeypatch.setattr(sys, "argv", ["/venv/bin/pytest"])  # main() called in-process
    assert cli.prog("stepcmd", "fcu-step") == "stepcmd"
