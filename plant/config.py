"""Strict YAML loading and field validation shared by every config reader.

The readers turn bad input into :class:`~plant.errors.ConfigError` with the file and the
key path in the message, never into a traceback from deep inside the code.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from plant.errors import ConfigError

#: libyaml's parser when PyYAML was built with it (the same safe constructor, ~8x faster:
#: the shipped files are parsed at every start of ``fcu``), else the pure-Python one.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Load a YAML mapping from ``path``.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid YAML, or its top level is not a mapping.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
    return parse_yaml(text, str(p))


def parse_yaml(text: str, where: str) -> dict[str, Any]:
    """Parse YAML ``text`` (named ``where`` in errors) that must hold a mapping."""
    try:
        data = yaml.load(text, Loader=_SAFE_LOADER)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{where}: not valid YAML: {exc}") from exc
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def load_package_yaml(package: str, name: str) -> dict[str, Any]:
    """Load ``data/<name>`` shipped inside ``package`` (for example ``plant``, ``paper_data.yaml``)."""
    ref = resources.files(package).joinpath("data", name)
    return parse_yaml(ref.read_text(encoding="utf-8"), f"{package}/data/{name}")


def get_mapping(data: Mapping[str, Any], key: str, where: str) -> Mapping[str, Any]:
    """Return ``data[key]``, which must be a mapping; ``where`` names the parent in errors."""
    if key not in data:
        raise ConfigError(f"{where}: missing key '{key}'")
    value = data[key]
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}.{key}: expected a mapping, got {type(value).__name__}")
    return value


def refuse_unknown_keys(data: Mapping[str, Any], allowed: set[str], where: str) -> None:
    """Raise :class:`ConfigError` naming ``where`` and the keys of ``data`` not in ``allowed``."""
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)} "
                          f"(expected {', '.join(sorted(allowed))})")


def as_float(value: Any, where: str, *, lo: float = -math.inf, hi: float = math.inf,
             lo_open: bool = False) -> float:
    """Validate one finite real number in ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``).

    Booleans and strings are refused: YAML's ``yes`` or ``"1"`` is a typo, not a number.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ConfigError(f"{where}: must be finite, got {value!r}")
    if x < lo or x > hi or (lo_open and x == lo):
        lo_b = "(" if lo_open else "["
        raise ConfigError(f"{where}: {x!r} is outside {lo_b}{lo:g}, {hi:g}]")
    return x


def get_float(data: Mapping[str, Any], key: str, where: str, **bounds: Any) -> float:
    """Return ``data[key]`` validated by :func:`as_float`."""
    if key not in data:
        raise ConfigError(f"{where}: missing key '{key}'")
    return as_float(data[key], f"{where}.{key}", **bounds)


def as_float_list(value: Any, where: str, *, length: int | None = None, **bounds: Any) -> list[float]:
    """Validate a list of finite numbers, optionally of exactly ``length`` items."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ConfigError(f"{where}: expected a list of numbers, got {value!r}")
    if length is not None and len(value) != length:
        raise ConfigError(f"{where}: expected {length} numbers, got {len(value)}")
    return [as_float(v, f"{where}[{i}]", **bounds) for i, v in enumerate(value)]
