"""Shared fixtures: the paper's numbers as the test reference.

The reference is the copy shipped in ``plant/data/paper_data.yaml``, the one the code
reads. A copy kept elsewhere (the paper's original extract) can be checked against it by
naming it in the environment variable :data:`REFERENCE_ENV` (``tests/plant/test_paper_data.py``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest

from plant.config import load_package_yaml

#: Environment variable naming an outside copy of ``paper_data.yaml`` to compare with the packaged one.
REFERENCE_ENV = "FCU_PAPER_DATA"


def reference_paper_data() -> Path | None:
    """The outside copy named by :data:`REFERENCE_ENV`, or None when it names none."""
    named = os.environ.get(REFERENCE_ENV, "")
    return Path(named) if named else None


@pytest.fixture(scope="session")
def paper() -> dict[str, Any]:
    """Every number of the paper, as loaded from the packaged ``paper_data.yaml``."""
    return load_package_yaml("plant", "paper_data.yaml")
