"""Which plant step flies: an extension only when it was compiled from the source beside it."""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType

import pytest

from plant import kernel, quadcopter, quadstep

STEP_SOURCE = Path(quadstep.__file__).with_suffix("").with_suffix(".py").read_bytes()


def _extension(folder: Path, digest: str | None) -> ModuleType:
    """A stand-in for the compiled ``plant.quadstep`` in ``folder``, its source beside it."""
    (folder / "quadstep.py").write_bytes(STEP_SOURCE)
    module = ModuleType("plant.quadstep")
    module.__file__ = str(folder / "quadstep.cpython-311-x86_64-linux-gnu.so")
    if digest is not None:
        module.SOURCE_SHA256 = digest  # type: ignore[attr-defined]
    return module


def test_the_source_flies_as_imported() -> None:
    source = kernel.source_module()
    assert not kernel.is_compiled(source) and kernel.choose(source) is source
    assert str(source.__file__).endswith("quadstep.py")


def test_an_extension_built_from_the_source_beside_it_flies(tmp_path: Path) -> None:
    ext = _extension(tmp_path, hashlib.sha256(STEP_SOURCE).hexdigest())
    assert kernel.is_compiled(ext) and kernel.choose(ext) is ext


@pytest.mark.parametrize("digest", ["0" * 64, None], ids=["other-source", "no-digest"])
def test_a_stale_extension_gives_way_to_the_source(tmp_path: Path, digest: str | None) -> None:
    """Built from another source (edited since), or by a build that did not record it: the
    source beside it runs instead, loaded from that file."""
    chosen = kernel.choose(_extension(tmp_path, digest))
    assert chosen.__name__ == kernel.SOURCE_MODULE and not kernel.is_compiled(chosen)
    assert Path(str(chosen.__file__)) == tmp_path / "quadstep.py"
    assert callable(chosen.still_air_step) and callable(chosen.air_step)


def test_an_extension_without_a_readable_source_flies_as_it_is(tmp_path: Path) -> None:
    ext = _extension(tmp_path, "0" * 64)
    (tmp_path / "quadstep.py").unlink()
    assert kernel.choose(ext) is ext


def test_the_quadcopter_flies_the_chosen_step() -> None:
    chosen = kernel.step_module()
    assert quadcopter.still_air_step is chosen.still_air_step and quadcopter.air_step is chosen.air_step
    assert kernel.compiled() == kernel.is_compiled(chosen)
    if kernel.is_compiled(quadstep):  # an extension was imported: it flies exactly when it is current
        current = getattr(quadstep, "SOURCE_SHA256", None) == hashlib.sha256(STEP_SOURCE).hexdigest()
        assert kernel.compiled() == current
