"""The build's one step that ``pyproject.toml`` cannot declare: the compiled plant step.

Everything else about the package is in ``pyproject.toml``. Here mypyc (from mypy, a build
requirement) compiles ``plant/quadstep.py``, the quadcopter's written-out RK4 step, into a C
extension that Python imports instead of the source (:mod:`plant.kernel`: the same results
to the last bit; the offline rig's nonlinear tick about 1.7 times faster). The extension is
optional: without a C compiler and Python's headers the build says so in its log and installs
the source alone, which flies the same flights.

mypyc compiles a staged copy of the source with its SHA-256 appended (``SOURCE_SHA256``), so
that :mod:`plant.kernel` flies the extension only while the source beside it is the one it was
compiled from. It reads no mypy configuration (the project's ``[tool.mypy]`` is for the type
check, not this build). GCC and Clang may contract ``a*b + c`` into one fused multiply-add
where the target has one: ``-ffp-contract=off`` keeps each operation rounded on its own, as
Python rounds it.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from setuptools import Extension, setup

# Paths relative to the project root, where every setuptools build runs: the source compiled,
# and where its staged copy and mypyc's generated C go (build/ is the build's own scratch).
SOURCE = Path("plant") / "quadstep.py"
STAGE, GENERATED = Path("build") / "mypyc-source", Path("build") / "mypyc"


def compiled_step() -> list[Extension]:
    """The optional extension of :mod:`plant.quadstep`, or none if mypyc is missing or cannot translate it."""
    try:
        from mypyc.build import mypycify
    except ImportError:  # a build without the build requirements (--no-build-isolation)
        print("setup.py: mypyc not found; the plant step is installed as source only")
        return []
    text = SOURCE.read_bytes()
    staged = STAGE / SOURCE
    staged.parent.mkdir(parents=True, exist_ok=True)
    (staged.parent / "__init__.py").write_bytes(b"")  # the copy is plant.quadstep
    digest = hashlib.sha256(text).hexdigest()
    staged.write_bytes(text + f'\nSOURCE_SHA256 = "{digest}"\n'.encode())
    try:
        extensions = mypycify(["--config-file=", str(staged)], opt_level="3", target_dir=str(GENERATED))
    except (Exception, SystemExit) as exc:  # mypyc exits on a type error it finds (another mypy version)
        print(f"setup.py: mypyc could not translate {SOURCE} ({exc!r}); it is installed as source only")
        return []
    for ext in extensions:
        ext.optional = True  # no compiler: the source alone
        if os.name != "nt":
            ext.extra_compile_args.append("-ffp-contract=off")
    return extensions


setup(ext_modules=compiled_step())
