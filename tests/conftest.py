"""Shared fixtures: the paper's numbers as the test reference.

The reference is the external reference copy beside the checkout
(:data:`SHARED_PAPER_DATA`) where there is one, otherwise the copy shipped in
``plant/data``; ``tests/plant/test_paper_data.py`` checks that the two are identical.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from plant.config import load_package_yaml, load_yaml

SHARED_PAPER_DATA = Path(__file__).resolve().parents[2] / "shared" / "paper" / "paper_data.yaml"


@pytest.fixture(scope="session")
def paper() -> dict[str, Any]:
    """Every number of the paper, as loaded from ``paper_data.yaml``."""
    if SHARED_PAPER_DATA.exists():
        return load_yaml(SHARED_PAPER_DATA)
    return load_package_yaml("plant", "paper_data.yaml")
