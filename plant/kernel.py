"""Which plant step the quadcopter runs: :mod:`plant.quadstep` compiled, or its source.

The install compiles ``plant/quadstep.py`` with mypyc where it can (``setup.py``: mypy's
mypyc, which the build installs, and a C compiler with Python's headers; without a compiler
it installs the source alone). Python then imports the extension beside the source: the
same IEEE operations and libm ``sin``/``cos`` on C doubles, so the same flights to the last
bit (``tests/plant/test_quadcopter.py`` holds the flown step to the source), and the offline
rig's nonlinear tick about 1.7 times faster.

An extension carries the SHA-256 of the source it was compiled from (``SOURCE_SHA256``,
which the build appends to a staged copy). One built from another source (the file edited
since the install, or an extension of an older build) is not used: the source runs, at its
own speed, until the next install compiles it again. So an edit always takes effect, and a
stale extension never flies.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
from pathlib import Path
from types import ModuleType

from plant import quadstep

#: The name the source is loaded under when an extension shadows ``plant.quadstep``.
SOURCE_MODULE = "plant._quadstep_source"


def source_path(module: ModuleType = quadstep) -> Path:
    """``plant/quadstep.py`` beside ``module`` (the imported extension or the source itself)."""
    path = Path(str(module.__file__))
    return path if path.suffix == ".py" else path.parent / "quadstep.py"


def is_compiled(module: ModuleType) -> bool:
    """True if ``module`` was imported from an extension, not from a ``.py`` file."""
    return Path(str(module.__file__)).suffix != ".py"


def source_digest(path: Path) -> str | None:
    """The SHA-256 (hex) of the file at ``path``, or None if it cannot be read."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def load_source(path: Path) -> ModuleType:
    """The module run from the source file ``path`` (under :data:`SOURCE_MODULE`), whatever
    the import system would find for ``plant.quadstep``."""
    spec = importlib.util.spec_from_file_location(SOURCE_MODULE, path)
    if spec is None or spec.loader is None:  # only for a path that is not a Python file
        raise ImportError(f"cannot load the plant step from {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def choose(imported: ModuleType) -> ModuleType:
    """The step module to fly given the one ``import plant.quadstep`` found (module docstring):
    the source as imported; an extension built from the source beside it; otherwise that
    source. An extension whose source cannot be read is used as it is (nothing to hold it to)."""
    if not is_compiled(imported):
        return imported
    path = source_path(imported)
    digest = source_digest(path)
    if digest is None or getattr(imported, "SOURCE_SHA256", None) == digest:
        return imported
    return load_source(path)


@functools.cache
def step_module() -> ModuleType:
    """The step module the quadcopter flies (:func:`choose` of the imported one, decided once)."""
    return choose(quadstep)


@functools.cache
def source_module() -> ModuleType:
    """:mod:`plant.quadstep` run from its source (the step module itself when that is the source)."""
    chosen = step_module()
    return chosen if not is_compiled(chosen) else load_source(source_path(chosen))


def compiled() -> bool:
    """True if the quadcopter flies a compiled step (:func:`step_module`)."""
    return is_compiled(step_module())
