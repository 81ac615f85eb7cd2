"""The parameter values: one immutable, validated value per entry of a parameter table.

A :class:`ParamValues` is a :class:`fcu.paramtable.ParamTable` and one value per
parameter, in table order. It never changes: :meth:`ParamValues.with_value` and
:meth:`ParamValues.with_values` return new values, or raise :class:`ConfigError` with
the one-line reason (type, range, allowed values, the airframe's cross-field rules) and
leave the old ones as they were. :meth:`ParamValues.changed_since` says which names
differ between two values of one table. The typed views (:meth:`~ParamValues.law`,
:meth:`~ParamValues.airframe`, :meth:`~ParamValues.gain_set`) are what the firmware
builds its control core and models from (:meth:`fcu.firmware.Firmware.reconfigure`).

Values are Python ``float`` (REAL32) or ``int`` (INT32), never numpy scalars. On
MAVLink a REAL32 travels as a float32, so the bridge sets the float32-rounded value a
PARAM_SET carries, which makes the PARAM_VALUE echo equal to what was sent.

Examples
--------
>>> from fcu.gains import load_gain_set
>>> from plant.airframe import load_airframe
>>> values = ParamValues.from_gains(load_gain_set("paper"), load_airframe())
>>> values.get("FCU_LAW"), values.law().label
(5, 'PD2-LQR')
>>> values.with_value("FCU_LAW", 7)
Traceback (most recent call last):
    ...
plant.errors.ConfigError: FCU_LAW: 7 is outside [0, 5]
>>> new = values.with_value("PID_Z_P", 90.5)
>>> new.get("PID_Z_P"), new.changed_since(values), values.get("PID_Z_P") != 90.5
(90.5, ['PID_Z_P'], True)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from fcu.gains import AxisGains, GainSet
from fcu.laws import GainKind, GainValue, Law
from fcu.paramspec import format_value as _fmt
from fcu.paramtable import AIRFRAME_PARAMS, ZERO_IS_NONE, ParamTable, build_param_table, gain_param_name
from plant.airframe import Airframe
from plant.axes import AXES
from plant.errors import ConfigError


@dataclass(frozen=True)
class ParamValues:
    """A parameter table and the value of each of its parameters (see the module docstring).

    Parameters
    ----------
    table : ParamTable
        The declarations.
    values : tuple of float or int
        One value per parameter, in table order; each must be what its spec's
        :meth:`~fcu.paramspec.ParamSpec.check` returns, and the airframe values must
        make an :class:`~plant.airframe.Airframe`.

    Raises
    ------
    ConfigError
        If there are not as many values as parameters, or a value is invalid.
    """

    table: ParamTable
    values: tuple[float | int, ...]

    def __post_init__(self) -> None:
        if len(self.values) != len(self.table):
            raise ConfigError(f"parameter values: {len(self.values)} values for {len(self.table)} parameters")
        for spec, value in zip(self.table, self.values, strict=True):
            if spec.check(value) != value or type(value) is not type(spec.default):
                raise ConfigError(f"{spec.name}: {value!r} is not a normalised {spec.kind} value")
        _airframe(self.table, self.values)

    @classmethod
    def defaults(cls, table: ParamTable) -> ParamValues:
        """Every parameter at its declared default."""
        return cls(table, tuple(s.default for s in table))

    @classmethod
    def from_gains(cls, gains: GainSet, airframe: Airframe) -> ParamValues:
        """The defaults of :func:`fcu.paramtable.build_param_table` ``(gains, airframe)``."""
        return cls.defaults(build_param_table(gains, airframe))

    # -- reading ----------------------------------------------------------------------
    def get(self, name: str) -> float | int:
        """The value of ``name``; raises :class:`ConfigError` (with a hint) if unknown."""
        return self.values[self.table.index(name)]

    def as_dict(self) -> dict[str, float | int]:
        """Every value by name, in table order."""
        return {s.name: v for s, v in zip(self.table, self.values, strict=True)}

    def changed_since(self, old: ParamValues) -> list[str]:
        """The names whose value differs from ``old``'s, in table order.

        Raises
        ------
        ConfigError
            If ``old`` belongs to another table.
        """
        if old.table is not self.table and old.table != self.table:
            raise ConfigError("parameter values of different tables cannot be compared")
        return [s.name for s, a, b in zip(self.table, self.values, old.values, strict=True) if a != b]

    # -- changing ---------------------------------------------------------------------
    def with_value(self, name: str, value: object) -> ParamValues:
        """These values with one parameter changed.

        Parameters
        ----------
        name : str
            Parameter name, case-sensitive (as MAVLink ``param_id``).
        value : object
            New value, validated by its spec (:meth:`fcu.paramspec.ParamSpec.check`:
            a finite real number in range, an integer for INT32, an allowed value);
            an airframe value is also checked against the other airframe values.

        Returns
        -------
        ParamValues
            The new values; ``self`` if the value is unchanged.

        Raises
        ------
        ConfigError
            With the one-line reason (``"FCU_LAW: 7 is outside [0, 5]"``, or the unknown
            name with the closest ones as a hint).
        """
        return self.with_values({name: value})

    def with_values(self, new: Mapping[str, object]) -> ParamValues:
        """These values with several parameters changed, all or nothing.

        Each entry is validated as :meth:`with_value` does, and the airframe values
        among them together (so two that are only valid together are accepted).

        Returns
        -------
        ParamValues
            The new values; ``self`` if no value changes.

        Raises
        ------
        ConfigError
            The reason of the first invalid entry in ``new``'s order, or of the airframe
            values that break the airframe's rules together.
        """
        table = self.table
        values = list(self.values)
        for name, value in new.items():
            if not isinstance(name, str) or name not in table:
                raise ConfigError(table.unknown(name))
            i = table.index(name)
            checked = table.specs[i].check(value)
            if checked != values[i]:
                values[i] = checked
        if values == list(self.values):
            return self
        _cross_check(table, values, [n for n in table.names() if n in new])
        return ParamValues(table, tuple(values))

    # -- typed views ------------------------------------------------------------------
    def law(self) -> Law:
        """The active law, ``FCU_LAW``."""
        return Law(int(self.get("FCU_LAW")))

    def airframe(self) -> Airframe:
        """The airframe of the ``AF_*`` values."""
        return _airframe(self.table, self.values)

    def gain_set(self) -> GainSet:
        """The gains of these values as a :class:`~fcu.gains.GainSet`, for :func:`fcu.gains.build_law`.

        ``FCU_PREFILT`` becomes the set's ``prefilter`` (no per-entry overrides); a
        derivative-filter bandwidth or output limit of 0 becomes ``None``; every hybrid
        carries its own Q and R. The set's name and plant are the table's.

        Raises
        ------
        ConfigError
            If the table lacks a gain parameter.
        """
        values = self.as_dict()

        def read(name: str) -> float:
            if name not in values:
                raise ConfigError(f"parameter table has no {name}")
            return float(values[name])

        entries: dict[tuple[Law, str], AxisGains] = {}
        for law in Law:
            for axis in AXES:
                kw: dict[str, GainValue] = {}
                for gain in law.gains:
                    if gain.kind is GainKind.Q_DIAG:
                        q: list[float] = []
                        while (name := gain_param_name(law, axis, f"{gain.suffix}{len(q) + 1}")) in values:
                            q.append(read(name))
                        if not q:
                            raise ConfigError(f"parameter table has no {name}")
                        kw[gain.key] = tuple(q)
                    else:
                        x = read(gain_param_name(law, axis, gain.suffix))
                        kw[gain.key] = None if gain.kind in ZERO_IS_NONE and x == 0.0 else x
                entries[law, axis] = AxisGains(law, kw)
        plant = self.table.plant
        assert plant is not None  # ParamTable infers it when not given
        return GainSet(self.table.gains_name, plant, bool(read("FCU_PREFILT")), entries)


def _airframe(table: ParamTable, values: tuple[float | int, ...] | list[float | int]) -> Airframe:
    """The :class:`~plant.airframe.Airframe` of the ``AF_*`` entries of ``values`` (table order).

    Raises
    ------
    ConfigError
        If the table lacks an airframe parameter, or the values break the airframe's rules.
    """
    missing = [n for n in AIRFRAME_PARAMS if n not in table]
    if missing:
        raise ConfigError(f"parameter table has no airframe parameter(s) {missing}")
    return Airframe(**{attr: float(values[table.index(n)]) for n, (attr, *_rest) in AIRFRAME_PARAMS.items()})


def _cross_check(table: ParamTable, values: list[float | int], given: Iterable[str]) -> None:
    """Refuse values that break a rule between parameters, naming the ``given`` ones involved."""
    af_given = [n for n in given if n in AIRFRAME_PARAMS]
    if not af_given:
        return
    try:
        _airframe(table, values)
    except ConfigError as exc:
        if len(af_given) == 1:
            what = f"{af_given[0]}: {_fmt(values[table.index(af_given[0])])} refused"
        else:
            shown = ", ".join(f"{n} = {_fmt(values[table.index(n)])}" for n in af_given)
            what = f"{','.join(af_given)}: {shown} refused together"
        raise ConfigError(f"{what}: {exc}") from exc


__all__ = ["ParamValues"]
