"""The packaged paper numbers equal the external reference copy byte for byte (skipped without it)."""

from __future__ import annotations

from importlib import resources

import pytest

from tests.conftest import SHARED_PAPER_DATA


@pytest.mark.skipif(not SHARED_PAPER_DATA.exists(), reason="shared/paper is not beside this checkout")
def test_packaged_paper_data_equals_shared_reference() -> None:
    packaged = resources.files("plant").joinpath("data", "paper_data.yaml").read_bytes()
    assert packaged == SHARED_PAPER_DATA.read_bytes()
