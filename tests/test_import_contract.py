"""The import contract: layers one way, no cycles, and a bridge that never loads the numerical stack.

The contract itself is declared in ``pyproject.toml`` (``[tool.importlinter]``) and checked
by import-linter statically, over every import statement; a second test checks at run
time what the bridge and its send process actually load.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Runs import-linter's command line in this interpreter (the ``lint-imports`` script's body).
_LINT = "import sys; from importlinter.cli import lint_imports_command; sys.exit(lint_imports_command())"


def test_every_import_contract_is_kept() -> None:
    pytest.importorskip("importlinter")
    # Given the contracts of pyproject.toml, when lint-imports checks the packages, then none is broken.
    proc = subprocess.run([sys.executable, "-c", _LINT, "--no-cache", "--no-logo"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


@pytest.mark.parametrize("module", ["mavlink_bridge", "mavlink_bridge.offload"])
def test_the_bridge_loads_no_numerical_stack(module: str) -> None:
    # The send process runs `python -m mavlink_bridge.offload`: it must start without numpy,
    # SciPy or python-control, whatever the bridge's vocabulary imports from fcu and plant.
    code = (f"import sys, {module}; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'numpy', 'scipy', 'control'}))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=60, check=True)
    assert proc.stdout.strip() == "[]"
