"""constraints.txt: the tested versions CI and the image install, every pin inside pyproject's ranges."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([0-9][A-Za-z0-9.+!-]*)$")


def _pins() -> dict[str, Version]:
    pins: dict[str, Version] = {}
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        m = PIN.match(line)
        assert m, f"not a NAME==VERSION pin: {line!r}"
        name = canonicalize_name(m.group(1))
        assert name not in pins, f"{name} pinned twice"
        pins[name] = Version(m.group(2))
    return pins


def _requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = project["optional-dependencies"]
    extra_reqs = [r for reqs in extras.values() for r in reqs]
    return [Requirement(r) for r in [*project["dependencies"], *extra_reqs]]


def test_every_requirement_is_pinned_inside_its_range() -> None:
    pins = _pins()
    assert canonicalize_name("fcu-emulator") not in pins
    for req in _requirements():
        name = canonicalize_name(req.name)
        assert name in pins, f"{req.name} has no pin in constraints.txt"
        assert req.specifier.contains(pins[name], prereleases=True), \
            f"{req.name}=={pins[name]} is outside pyproject's {req.specifier}"


def test_ci_and_the_image_install_the_tested_versions_and_the_readme_does_not() -> None:
    ci = (ROOT / ".ci/run").read_text()
    assert re.search(r"^python -m pip install .*-c constraints\.txt -e '\.\[dev\]'$", ci, re.M)
    dockerfile = (ROOT / "docker/Dockerfile").read_text()
    installs = re.findall(r"/opt/fcu/bin/pip install [^;]*\"\$project\"", dockerfile)
    # offline and online
    assert len(installs) == 2 and all("-c /src/constraints.txt" in cmd for cmd in installs)
    ignore = (ROOT / "docker/Dockerfile.dockerignore").read_text().splitlines()
    assert "constraints.txt" not in ignore and "*.txt" not in ignore  # in the build context
    grade = (ROOT / ".ci/podman_grade").read_text()
    assert re.search(r"pip download [^\n]*\\\n\s*-c constraints\.txt", grade)  # the offline wheels match
    readme = (ROOT / "README.md").read_text()
    assert "pip install -e .[dev] && stepcmd" in readme  # the quick start stays unpinned


def test_dev_is_every_other_extra() -> None:
    """The README's ``.[dev]`` installs what each narrower extra does, nothing less and nothing else."""
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    others = {r for name, reqs in extras.items() if name != "dev" for r in reqs}
    assert set(extras["dev"]) == others
