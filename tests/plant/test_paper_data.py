"""The packaged paper numbers equal an outside copy of the paper's extract, value for value.

Run with ``FCU_PAPER_DATA=/path/to/paper_data.yaml`` (skipped without it): the numbers, not
the comments, must be the same.
"""

from __future__ import annotations

import pytest

from plant.config import load_package_yaml, load_yaml
from tests.conftest import REFERENCE_ENV, reference_paper_data

REFERENCE = reference_paper_data()


@pytest.mark.skipif(REFERENCE is None, reason=f"set {REFERENCE_ENV} to an outside copy of paper_data.yaml")
def test_packaged_paper_data_equals_the_reference() -> None:
    assert REFERENCE is not None
    assert load_package_yaml("plant", "paper_data.yaml") == load_yaml(REFERENCE)
