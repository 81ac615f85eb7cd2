"""docs/ hold only numbers and lists the code produces now."""

from __future__ import annotations

from pathlib import Path

from tools import gendocs


def test_generated_docs_are_up_to_date() -> None:
    # Fails when a change moves any generated number: rerun python -m tools.gendocs.
    assert gendocs.main(["--check"]) == 0


def test_stale_doc_is_detected(tmp_path: Path) -> None:
    doc = tmp_path / "r.md"
    doc.write_text("x\n<!-- generated:loops -->\nold\n<!-- /generated:loops -->\n")
    assert gendocs.main(["--check", str(doc)]) == 1
    assert gendocs.main([str(doc)]) == 0
    assert "| pitch | PD | u = 102.8174·e" in doc.read_text()
    assert gendocs.main(["--check", str(doc)]) == 0


def test_unknown_block_is_an_error(tmp_path: Path) -> None:
    doc = tmp_path / "r.md"
    doc.write_text("<!-- generated:nope -->\n<!-- /generated:nope -->\n")
    assert gendocs.main(["--check", str(doc)]) == 2
