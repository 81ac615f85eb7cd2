"""The declaration of one firmware parameter: name, type, default, range, unit, text.

:class:`ParamSpec` is the vocabulary the parameter table (:mod:`fcu.paramtable`), the
values (:mod:`fcu.paramvalues`), the MAVLink parameter protocol
(:mod:`mavlink_bridge.params`) and the docs share. A spec validates its own declaration
and any candidate value (:meth:`ParamSpec.check`); it knows nothing of the table, the
values or the wire.

Pure Python (standard library only): the bridge imports it without the firmware's
numerical stack.

Examples
--------
>>> spec = ParamSpec("NAV_DLL_ACT", "INT32", 3, 0, 3, "", "action on GCS loss", "Navigator",
...                  ((0, "disabled"), (1, "hold"), (3, "land")))
>>> spec.check(1.0)
1
>>> spec.check(2)
Traceback (most recent call last):
    ...
plant.errors.ConfigError: NAV_DLL_ACT: 2 is not one of 0 (disabled), 1 (hold), 3 (land)
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass
from typing import Literal

from plant.errors import ConfigError

#: The two parameter types, named as MAVLink's MAV_PARAM_TYPE.
ParamKind = Literal["INT32", "REAL32"]
#: Longest parameter name: MAVLink's ``param_id`` is 16 characters.
MAX_NAME_LEN = 16
#: Characters a parameter name may use (PX4's convention: upper case, digits, underscore).
NAME_RE = re.compile(r"[A-Z0-9_]+")


def format_value(x: float | int) -> str:
    """A number for a message or a table: integers plainly, floats to 10 significant digits."""
    if isinstance(x, bool) or not isinstance(x, float):
        return str(x)
    return f"{x:.10g}"


@dataclass(frozen=True)
class ParamSpec:
    """The declaration of one parameter.

    Attributes
    ----------
    name : str
        MAVLink ``param_id``: at most 16 characters of ``A-Z``, ``0-9`` and ``_``.
    kind : {"INT32", "REAL32"}
        Value type; INT32 values are Python ``int``, REAL32 values ``float``.
    default : float or int
        Value before any change; within ``[min, max]``.
    min, max : float or int
        Inclusive range of accepted values.
    unit : str
        SI unit (``"rad/s"``, ``"m"``, ``"s"``, ``"kg"``…), ``""`` if dimensionless or
        axis-dependent.
    description : str
        One line for humans (GCS, docs).
    group : str
        Where the parameter belongs (``"PID roll"``, ``"Airframe"``…).
    values : tuple of (int, str)
        For enumerated INT32 parameters, the allowed values with their meaning; empty
        means every integer in range is allowed.

    Raises
    ------
    ConfigError
        If the name, kind, range or default is invalid.
    """

    name: str
    kind: ParamKind
    default: float | int
    min: float | int
    max: float | int
    unit: str
    description: str
    group: str
    values: tuple[tuple[int, str], ...] = ()

    def __post_init__(self) -> None:
        if len(self.name) > MAX_NAME_LEN or not NAME_RE.fullmatch(self.name):
            raise ConfigError(f"parameter name {self.name!r}: expected 1-{MAX_NAME_LEN} characters "
                              "of A-Z, 0-9 and _")
        if self.kind not in ("INT32", "REAL32"):
            raise ConfigError(f"{self.name}: kind must be INT32 or REAL32, got {self.kind!r}")
        for bound in (self.min, self.max):
            if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound):
                raise ConfigError(f"{self.name}: range bounds must be finite numbers, got {bound!r}")
        if self.min > self.max:
            raise ConfigError(f"{self.name}: min {format_value(self.min)} is above max "
                              f"{format_value(self.max)}")
        if self.kind == "INT32":
            if not (float(self.min).is_integer() and float(self.max).is_integer()):
                raise ConfigError(f"{self.name}: an INT32 range needs integer bounds")
            object.__setattr__(self, "min", int(self.min))
            object.__setattr__(self, "max", int(self.max))
        else:
            if self.values:
                raise ConfigError(f"{self.name}: only INT32 parameters can list allowed values")
            object.__setattr__(self, "min", float(self.min))
            object.__setattr__(self, "max", float(self.max))
        try:
            default = self.check(self.default)
        except ConfigError as exc:
            raise ConfigError(f"default refused: {exc}") from exc
        object.__setattr__(self, "default", default)

    def check(self, value: object) -> float | int:
        """Validate ``value`` for this parameter and return it normalised.

        Parameters
        ----------
        value : object
            Candidate value: a real number (bool and str are refused).

        Returns
        -------
        float or int
            ``int`` for INT32 (``3.0`` becomes ``3``), ``float`` for REAL32.

        Raises
        ------
        ConfigError
            With a reason naming the parameter: not a number, not finite, not an
            integer (INT32), outside ``[min, max]`` or not an allowed value.
        """
        name = self.name
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ConfigError(f"{name}: expected a number, got {value!r}")
        normal: float | int
        if isinstance(value, numbers.Integral):
            normal = int(value) if self.kind == "INT32" else _int_to_float(int(value))
        else:
            x = float(value)
            if not math.isfinite(x):
                raise ConfigError(f"{name}: must be finite, got {x!r}")
            if self.kind == "INT32":
                if not x.is_integer():
                    raise ConfigError(f"{name}: {format_value(x)} is not an integer (INT32)")
                normal = int(x)
            else:
                normal = x
        if not self.min <= normal <= self.max:
            raise ConfigError(f"{name}: {format_value(normal)} is outside "
                              f"[{format_value(self.min)}, {format_value(self.max)}]")
        if self.values and normal not in {v for v, _ in self.values}:
            raise ConfigError(f"{name}: {format_value(normal)} is not one of {self.values_text()}")
        return normal

    def values_text(self) -> str:
        """The allowed values as text, ``"0 (disabled), 1 (hold), 3 (land)"``; ``""`` if any."""
        return ", ".join(f"{v} ({label})" for v, label in self.values)


def _int_to_float(v: int) -> float:
    """``float(v)``, with an integer too large for a double mapped to ±inf (refused later as out of range)."""
    try:
        return float(v)
    except OverflowError:
        return math.inf if v > 0 else -math.inf


__all__ = ["MAX_NAME_LEN", "NAME_RE", "ParamKind", "ParamSpec", "format_value"]
