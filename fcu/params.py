"""The firmware's parameter table: one declaration drives defaults, validation, YAML and docs.

Issue 3, item 4. As in PX4, parameters are data: :func:`build_param_table` declares
every parameter once (:class:`ParamSpec`: name, type, default, min, max, unit,
description) and everything else reads that declaration: :class:`ParamStore` validates
and holds the values, :meth:`ParamStore.load` / :meth:`ParamStore.save` persist them
(``--params FILE``), and :func:`markdown_table` documents them; the MAVLink parameter
protocol (and its wire encoding of the values) is the bridge's.

The table, in its stable order (the MAVLink ``param_index``):

* **Firmware, mission, commander** — ``FCU_LAW`` (active law, the :class:`fcu.laws.Law`
  encoding: 0 PID, 1 PD, 2 LQR, 3 P-LQR, 4 PD-LQR, 5 PD2-LQR), ``FCU_PREFILT`` (unit-DC
  reference prefilter, 0/1), and the PX4-named ``MIS_TAKEOFF_ALT``, ``MPC_LAND_SPEED``,
  ``COM_OF_LOSS_T`` (offboard setpoint loss → HOLD), ``COM_DL_LOSS_T`` (GCS heartbeat
  loss) and ``NAV_DLL_ACT`` (action on GCS loss, PX4 encoding 0 disabled, 1 hold,
  3 land; 2 is refused).
* **Simulator** — ``SIM_NOISE_ANG``, ``SIM_NOISE_RATE``, ``SIM_NOISE_Z``, ``SIM_NOISE_VZ``:
  standard deviations of the seeded measurement noise (:mod:`fcu.sensors`), 0 by default.
* **Gains** of every law on every axis, one parameter per entry of the law's gain
  schema (:attr:`fcu.laws.Law.gains`, in schema order), named
  ``<PREFIX>_<A>_<SUFFIX>``: the law's :attr:`~fcu.laws.Law.param_prefix`, the axis
  letter R, P, Y, Z for roll, pitch, yaw, z, and the gain's
  :attr:`~fcu.laws.Gain.suffix`. A Q diagonal becomes ``Q1..Qn`` (n = the gain set's
  state count for that axis: 3 for roll and pitch of the paper plant, 2 otherwise). A
  derivative-filter bandwidth or output limit of 0 is the gain set's ``None`` (raw
  difference, no limit). The hybrids carry their own Q and R, defaulting to the gain
  set's resolved (inherited) values. ``docs/mavlink.md`` lists them all (generated).
* **Airframe** — ``AF_MASS``, ``AF_ARM_LEN``, ``AF_THRUST_B``, ``AF_DRAG_D``, ``AF_IXX``,
  ``AF_IYY``, ``AF_IZZ``, ``AF_ROTOR_JR``, ``AF_OMEGA_MIN``, ``AF_OMEGA_MAX``,
  ``AF_MOTOR_TAU``, ``AF_G``: the :class:`plant.airframe.Airframe` fields, SI units.

Ranges. Gains may be anything in ±1e6: the paper tuned within ±150, but its own PID z
Kp is 98.96 and the nonlinear set has gains above 150, so ±150 would refuse shipped
values; ±1e6 only stops absurd inputs. Q ≥ 0 (≤ 1e12), R > 0 (min 1e-9), a
derivative-filter bandwidth in [0, 1e5] rad/s. Airframe ranges are generous physical
bounds, strictly positive where :class:`~plant.airframe.Airframe` requires it; a value
that breaks the airframe's own cross-field rules (``omega_min < omega_max``, hover
reachable) is refused by building the :class:`~plant.airframe.Airframe`. LQR weights get
range checks only: the firmware re-solves the LQR when they change and may still reject
the result.

Values are stored as Python ``float`` (REAL32) or ``int`` (INT32), never numpy
scalars. On MAVLink a REAL32 travels as a float32, so the bridge stores the
float32-rounded value a PARAM_SET carries, which makes the PARAM_VALUE echo equal to
what was sent.

Examples
--------
>>> from fcu.gains import load_gain_set
>>> from plant.airframe import load_airframe
>>> store = ParamStore.from_gains(load_gain_set("paper"), load_airframe())
>>> store.get("FCU_LAW"), store.law().label
(5, 'PD2-LQR')
>>> store.set("FCU_LAW", 7)
SetResult(accepted=False, name='FCU_LAW', value=5, reason='FCU_LAW: 7 is outside [0, 5]')
>>> store.set("PID_Z_P", 90.5).accepted, sorted(store.drain_changes())
(True, ['PID_Z_P'])
"""

from __future__ import annotations

import builtins
import contextlib
import difflib
import logging
import os
import stat
import tempfile
import threading
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from fcu.gains import AxisGains, GainSet
from fcu.laws import GainKind, GainValue, Law
from fcu.paramspec import MAX_NAME_LEN, ParamKind, ParamSpec
from fcu.paramspec import format_value as _fmt
from plant.airframe import Airframe
from plant.errors import ConfigError
from plant.linear import AXES

logger = logging.getLogger(__name__)

#: Bound on every proportional / integral / derivative gain (see the module docstring).
GAIN_LIMIT = 1e6
#: Upper bound of an LQR weight (Q entries and R).
LQR_WEIGHT_MAX = 1e12
#: Lower bound of R: strictly positive (the LQR needs R > 0).
LQR_R_MIN = 1e-9
#: Upper bound of a derivative-filter bandwidth, rad/s.
DFLT_MAX_RADPS = 1e5

_AXIS_LETTER: dict[str, str] = {"roll": "R", "pitch": "P", "yaw": "Y", "z": "Z"}
_AXIS_UNIT: dict[str, str] = {"roll": "rad", "pitch": "rad", "yaw": "rad", "z": "m"}
#: Range and unit of a gain parameter of each kind: (min, max, unit).
_KIND_RANGE: dict[GainKind, tuple[float, float, str]] = {
    GainKind.GAIN: (-GAIN_LIMIT, GAIN_LIMIT, ""),
    GainKind.FILTER: (0.0, DFLT_MAX_RADPS, "rad/s"),
    GainKind.LIMIT: (0.0, GAIN_LIMIT, ""),
    GainKind.Q_DIAG: (0.0, LQR_WEIGHT_MAX, ""),
    GainKind.R: (LQR_R_MIN, LQR_WEIGHT_MAX, ""),
}
#: The kinds whose ``None`` (raw difference, no limit) is stored as 0.
_ZERO_IS_NONE = (GainKind.FILTER, GainKind.LIMIT)

#: Airframe parameters: name -> (Airframe field, unit, min, max, description).
_AIRFRAME: dict[str, tuple[str, str, float, float, str]] = {
    "AF_MASS": ("mass_kg", "kg", 1e-3, 1e3, "total mass m"),
    "AF_ARM_LEN": ("arm_length_m", "m", 1e-3, 10.0, "arm length l, centre of gravity to rotor axis"),
    "AF_THRUST_B": ("thrust_factor_b", "N s^2", 1e-12, 1.0, "rotor thrust factor b: T = b Ω²"),
    "AF_DRAG_D": ("drag_factor_d", "N m s^2", 1e-15, 1.0, "rotor drag factor d: Q = d Ω²"),
    "AF_IXX": ("ixx_kgm2", "kg m^2", 1e-9, 1e3, "moment of inertia I_x about body x"),
    "AF_IYY": ("iyy_kgm2", "kg m^2", 1e-9, 1e3, "moment of inertia I_y about body y"),
    "AF_IZZ": ("izz_kgm2", "kg m^2", 1e-9, 1e3, "moment of inertia I_z about body z"),
    "AF_ROTOR_JR": ("rotor_inertia_kgm2", "kg m^2", 0.0, 1.0, "inertia J_r of one rotor about its spin axis"),
    "AF_OMEGA_MIN": ("omega_min_radps", "rad/s", 0.0, 1e5, "lowest rotor speed (below AF_OMEGA_MAX)"),
    "AF_OMEGA_MAX": ("omega_max_radps", "rad/s", 1.0, 1e5,
                     "highest rotor speed (must reach the hover speed)"),
    "AF_MOTOR_TAU": ("motor_tau_s", "s", 1e-5, 10.0, "first-order motor time constant"),
    "AF_G": ("g_mps2", "m/s^2", 0.0, 100.0, "gravitational acceleration g"),
}


def _gain_name(law: Law, axis: str, suffix: str) -> str:
    return f"{law.param_prefix}_{_AXIS_LETTER[axis]}_{suffix}"


def _gain_specs(law: Law, axis: str, g: AxisGains, base: AxisGains) -> list[ParamSpec]:
    """The parameters of ``law``'s gain schema on ``axis``, in schema order (a Q diagonal
    as ``Q1..Qn``), defaults from ``g``; LQR weights ``g`` lacks come from ``base``, the
    set's LQR entry."""
    group = f"{law.label} {axis}"
    specs: list[ParamSpec] = []
    for gain in law.gains:
        lo, hi, unit = _KIND_RANGE[gain.kind]
        value = g[gain.key]
        if value is None and gain.kind not in _ZERO_IS_NONE:
            value = base.of_kind(gain.kind)
            if value is None:
                raise ConfigError(f"gain set: {group} has no {gain.key}")
        if isinstance(value, tuple):
            specs.extend(ParamSpec(_gain_name(law, axis, f"{gain.suffix}{k}"), "REAL32", q, lo, hi, unit,
                                   f"{group}: {gain.text.format(u=_AXIS_UNIT[axis], k=k)}", group)
                         for k, q in enumerate(value, start=1))
        else:
            specs.append(ParamSpec(_gain_name(law, axis, gain.suffix), "REAL32",
                                   0.0 if value is None else value, lo, hi, unit,
                                   f"{group}: {gain.text.format(u=_AXIS_UNIT[axis])}", group))
    return specs


def build_param_table(gains: GainSet, airframe: Airframe) -> tuple[ParamSpec, ...]:
    """Declare every parameter, with defaults taken from a gain set and an airframe.

    Parameters
    ----------
    gains : GainSet
        Supplies the default of every gain, LQR weight and ``FCU_PREFILT``; its LQR
        state counts fix how many ``Q`` parameters each axis has.
    airframe : Airframe
        Supplies the defaults of the ``AF_*`` parameters.

    Returns
    -------
    tuple of ParamSpec
        In the stable order that is the MAVLink ``param_index`` (see the module
        docstring).

    Raises
    ------
    ConfigError
        If a gain set or airframe value lies outside its parameter's range, or the gain
        set has a per-entry prefilter override that differs from its default (the table
        has a single ``FCU_PREFILT`` switch and cannot express it).
    """
    overrides = sorted(f"{law.label} {axis}" for (law, axis), g in gains.entries.items()
                       if g.prefilter is not None and g.prefilter != gains.prefilter)
    if overrides:
        raise ConfigError(f"gain set {gains.name!r}: per-entry prefilter overrides {overrides} cannot be "
                          "expressed by the single FCU_PREFILT parameter")
    fw = "Firmware"
    specs: list[ParamSpec] = [
        ParamSpec("FCU_LAW", "INT32", int(Law.PD2_LQR), 0, len(Law) - 1, "",
                  "active control law on every axis", fw, tuple((int(law), law.label) for law in Law)),
        ParamSpec("FCU_PREFILT", "INT32", int(gains.prefilter), 0, 1, "",
                  "static unit-DC reference prefilter for every law", fw, ((0, "off"), (1, "on"))),
        ParamSpec("MIS_TAKEOFF_ALT", "REAL32", 2.5, 0.5, 100.0, "m",
                  "takeoff altitude above the takeoff point", "Mission"),
        ParamSpec("MPC_LAND_SPEED", "REAL32", 0.7, 0.2, 3.0, "m/s",
                  "descent speed when landing", "Multicopter position control"),
        ParamSpec("COM_OF_LOSS_T", "REAL32", 1.0, 0.1, 60.0, "s",
                  "offboard setpoint loss timeout; then the vehicle holds position (HOLD)", "Commander"),
        ParamSpec("COM_DL_LOSS_T", "REAL32", 10.0, 1.0, 300.0, "s",
                  "GCS heartbeat (data link) loss timeout; then NAV_DLL_ACT", "Commander"),
        ParamSpec("NAV_DLL_ACT", "INT32", 3, 0, 3, "",
                  "action on GCS data link loss (PX4 encoding; 2 return is not supported)", "Navigator",
                  ((0, "disabled"), (1, "hold"), (3, "land"))),
        ParamSpec("SIM_NOISE_ANG", "REAL32", 0.0, 0.0, 0.1, "rad",
                  "attitude measurement noise, standard deviation (seeded by --seed)", "Simulator"),
        ParamSpec("SIM_NOISE_RATE", "REAL32", 0.0, 0.0, 1.0, "rad/s",
                  "angular rate measurement noise, standard deviation", "Simulator"),
        ParamSpec("SIM_NOISE_Z", "REAL32", 0.0, 0.0, 1.0, "m",
                  "altitude measurement noise, standard deviation", "Simulator"),
        ParamSpec("SIM_NOISE_VZ", "REAL32", 0.0, 0.0, 1.0, "m/s",
                  "climb rate measurement noise, standard deviation", "Simulator"),
    ]
    for law in Law:
        for axis in AXES:
            specs.extend(_gain_specs(law, axis, gains.gains(law, axis), gains.gains(Law.LQR, axis)))
    for name, (attr, unit, lo, hi, text) in _AIRFRAME.items():
        specs.append(ParamSpec(name, "REAL32", getattr(airframe, attr), lo, hi, unit, text, "Airframe"))
    return tuple(specs)


@dataclass(frozen=True)
class SetResult:
    """The outcome of :meth:`ParamStore.set`.

    Attributes
    ----------
    accepted : bool
        Whether the new value is now in force.
    name : str
        The parameter name as given.
    value : float or int or None
        The value now in force: the new one if accepted, the old one if refused
        (``None`` only for an unknown name), ready for the PARAM_VALUE echo.
    reason : str
        Why it was refused (``"FCU_LAW: 7 is outside [0, 5]"``); ``""`` if accepted.
    """

    accepted: bool
    name: str
    value: float | int | None
    reason: str


class ParamStore:
    """The live parameter values, validated against their :class:`ParamSpec` table.

    Changes are pull-based: every accepted change that alters a value bumps
    :attr:`version` and is remembered until the firmware calls :meth:`drain_changes`
    (once per tick) and re-solves the LQR or rebuilds the laws. The store never calls
    back. Its methods are safe to call from another thread (a MAVLink bridge).

    Parameters
    ----------
    specs : sequence of ParamSpec
        The table, usually :func:`build_param_table`; names must be unique.
    gains_name : str
        Name given to the :class:`~fcu.gains.GainSet` that :meth:`gain_set` returns.
    plant : {"paper", "nonlinear"}, optional
        Plant of that gain set; by default inferred from the table (three roll LQR
        states: the paper plant; two: the nonlinear plant).

    Raises
    ------
    ConfigError
        If two specs share a name.
    """

    def __init__(self, specs: Sequence[ParamSpec], *, gains_name: str = "params",
                 plant: str | None = None) -> None:
        self._specs = tuple(specs)
        self._index = {s.name: i for i, s in enumerate(self._specs)}
        if len(self._index) != len(self._specs):
            counts = Counter(s.name for s in self._specs)
            dup = sorted(n for n, c in counts.items() if c > 1)
            raise ConfigError(f"parameter table: duplicate name(s) {dup}")
        self._values: dict[str, float | int] = {s.name: s.default for s in self._specs}
        self._changed: set[str] = set()
        self._version = 0
        self._lock = threading.Lock()
        self._gains_name = gains_name
        self._plant = plant if plant is not None else (
            "paper" if _gain_name(Law.LQR, "roll", "Q3") in self._index else "nonlinear")

    @classmethod
    def from_gains(cls, gains: GainSet, airframe: Airframe) -> ParamStore:
        """The store of :func:`build_param_table` ``(gains, airframe)``, keeping the set's name and plant."""
        return cls(build_param_table(gains, airframe), gains_name=gains.name, plant=gains.plant)

    # -- the table ------------------------------------------------------------------
    def __len__(self) -> int:
        """Number of parameters (MAVLink ``param_count``)."""
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def specs(self) -> tuple[ParamSpec, ...]:
        """The table, in ``param_index`` order."""
        return self._specs

    def names(self) -> list[str]:
        """Every parameter name, in table (``param_index``) order."""
        return [s.name for s in self._specs]

    def index(self, name: str) -> int:
        """The ``param_index`` of ``name``; raises :class:`ConfigError` if unknown."""
        if name not in self._index:
            raise ConfigError(self._unknown(name))
        return self._index[name]

    def spec(self, name: str) -> ParamSpec:
        """The declaration of ``name``; raises :class:`ConfigError` if unknown."""
        return self._specs[self.index(name)]

    def _unknown(self, name: object) -> str:
        if not isinstance(name, str):
            return f"{name!r}: parameter names are strings"
        hint = ""
        by_upper = {n.upper(): n for n in self._index}
        if name.upper() in by_upper:
            hint = f"; did you mean {by_upper[name.upper()]}? (names are case-sensitive)"
        else:
            close = difflib.get_close_matches(name, list(self._index), n=3)
            if close:
                hint = f"; did you mean {' or '.join(close)}?"
        return f"{name}: unknown parameter{hint}"

    # -- values ---------------------------------------------------------------------
    def get(self, name: str) -> float | int:
        """The value of ``name`` now in force; raises :class:`ConfigError` if unknown."""
        index = self.index(name)
        with self._lock:
            return self._values[self._specs[index].name]

    def values(self) -> dict[str, float | int]:
        """A snapshot of every value, in table order."""
        with self._lock:
            return dict(self._values)

    def set(self, name: str, value: object) -> SetResult:
        """Set one parameter, or refuse and keep the old value; never raises on a bad value.

        Parameters
        ----------
        name : str
            Parameter name, case-sensitive (as MAVLink ``param_id``).
        value : object
            New value; see :meth:`ParamSpec.check`. An airframe value is also checked
            against the other airframe values (the :class:`~plant.airframe.Airframe`
            is built with it).

        Returns
        -------
        SetResult
            ``accepted`` with the new value, or refused with the old value and why.
        """
        if not isinstance(name, str) or name not in self._index:
            reason = self._unknown(name)
            logger.info("parameter set refused: %s", reason)
            return SetResult(False, str(name), None, reason)
        spec = self._specs[self._index[name]]
        with self._lock:
            old = self._values[name]
            try:
                new = spec.check(value)
                self._cross_check({**self._values, name: new}, (name,))
            except ConfigError as exc:
                logger.info("parameter set refused: %s", exc)
                return SetResult(False, name, old, str(exc))
            self._apply({name: new})
        return SetResult(True, name, new, "")

    def _cross_check(self, values: Mapping[str, float | int], changed: Iterable[str]) -> None:
        """Refuse a combination of values that breaks a rule between parameters."""
        af_changed = [n for n in changed if n in _AIRFRAME]
        if af_changed:
            try:
                self._build_airframe(values)
            except ConfigError as exc:
                if len(af_changed) == 1:
                    what = f"{af_changed[0]}: {_fmt(values[af_changed[0]])} refused"
                else:
                    shown = ", ".join(f"{n} = {_fmt(values[n])}" for n in af_changed)
                    what = f"{','.join(af_changed)}: {shown} refused together"
                raise ConfigError(f"{what}: {exc}") from exc

    def _apply(self, new: Mapping[str, float | int]) -> list[str]:
        """Store validated values (lock held); returns the names whose value changed."""
        changed = [n for n, v in new.items() if self._values[n] != v]
        for n in changed:
            logger.info("parameter %s: %s -> %s", n, _fmt(self._values[n]), _fmt(new[n]))
            self._values[n] = new[n]
        if changed:
            self._changed.update(changed)
            self._version += 1
        return changed

    @property
    def version(self) -> int:
        """Incremented by every set or load that changed at least one value."""
        with self._lock:
            return self._version

    def drain_changes(self) -> builtins.set[str]:
        """The names changed since the last call (then forgotten); the firmware polls this each tick."""
        with self._lock:
            changed, self._changed = self._changed, set()
        return changed

    # -- typed views ----------------------------------------------------------------
    def law(self) -> Law:
        """The active law, ``FCU_LAW``."""
        return Law(int(self.get("FCU_LAW")))

    def airframe(self) -> Airframe:
        """The airframe of the ``AF_*`` values."""
        return self._build_airframe(self.values())

    def _build_airframe(self, values: Mapping[str, float | int]) -> Airframe:
        missing = [n for n in _AIRFRAME if n not in values]
        if missing:
            raise ConfigError(f"parameter table has no airframe parameter(s) {missing}")
        return Airframe(**{attr: float(values[n]) for n, (attr, *_rest) in _AIRFRAME.items()})

    def gain_set(self) -> GainSet:
        """The gains now in force as a :class:`~fcu.gains.GainSet`, for :func:`fcu.gains.build_law`.

        ``FCU_PREFILT`` becomes the set's ``prefilter`` (no per-entry overrides); a
        derivative-filter bandwidth or output limit of 0 becomes ``None``; every hybrid
        carries its own Q and R.

        Raises
        ------
        ConfigError
            If the table lacks a gain parameter.
        """
        values = self.values()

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
                        while _gain_name(law, axis, f"{gain.suffix}{len(q) + 1}") in values:
                            q.append(read(_gain_name(law, axis, f"{gain.suffix}{len(q) + 1}")))
                        if not q:
                            raise ConfigError(f"parameter table has no {_gain_name(law, axis, gain.suffix)}1")
                        kw[gain.key] = tuple(q)
                    else:
                        x = read(_gain_name(law, axis, gain.suffix))
                        kw[gain.key] = None if gain.kind in _ZERO_IS_NONE and x == 0.0 else x
                entries[law, axis] = AxisGains(law, kw)
        return GainSet(self._gains_name, self._plant, bool(read("FCU_PREFILT")), entries)

    # -- persistence ----------------------------------------------------------------
    def load(self, path: str | Path) -> list[str]:
        """Apply a YAML file mapping parameter names to values, all or nothing.

        Every entry is validated as :meth:`set` would (and the airframe values
        together); names missing from the file keep their current values. An empty
        file is an empty mapping.

        Parameters
        ----------
        path : str or Path
            The file (as written by :meth:`save`).

        Returns
        -------
        list of str
            The names whose value changed, in table order.

        Raises
        ------
        ConfigError
            If the file cannot be read or parsed, or lists every problem
            (``FILE:NAME: reason``, one per line) if any entry is unknown or invalid;
            then nothing is applied.
        """
        p = Path(path)
        try:
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from exc
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError(f"{p}: not valid YAML: {exc}") from exc
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(f"{p}: expected a mapping of parameter names to values, "
                              f"got {type(data).__name__}")
        problems: list[str] = []
        new: dict[str, float | int] = {}
        for key, value in data.items():
            if not isinstance(key, str) or key not in self._index:
                problems.append(f"{p}:{self._unknown(key)}")
                continue
            try:
                new[key] = self._specs[self._index[key]].check(value)
            except ConfigError as exc:
                problems.append(f"{p}:{exc}")
        with self._lock:
            if not problems:
                try:
                    self._cross_check({**self._values, **new}, [n for n in self._index if n in new])
                except ConfigError as exc:
                    problems.append(f"{p}:{exc}")
            if problems:
                raise ConfigError(f"{p}: {len(problems)} invalid parameter(s), nothing applied:\n"
                                  + "\n".join(problems))
            changed = self._apply({n: new[n] for n in self._index if n in new})
        logger.info("%s: loaded %d parameter(s), %d changed", p, len(new), len(changed))
        return changed

    def save(self, path: str | Path) -> None:
        """Write every value to a YAML file, atomically, in table order.

        The file is written to a temporary file in the same directory, flushed and
        fsynced, then renamed over ``path`` (``os.replace``): a crash or error leaves
        either the old file or the new one, never a torn one. Each line is
        ``NAME: value  # unit, description``; values are plain YAML ints and floats.

        Raises
        ------
        ConfigError
            If the file cannot be written (the old file is left as it was).
        """
        p = Path(path)
        values = self.values()
        lines = ["# FCU parameters (fcu.params), written by ParamStore.save; load with --params.\n"]
        for s in self._specs:
            entry = yaml.safe_dump({s.name: values[s.name]}, default_flow_style=False).rstrip("\n")
            unit = f"[{s.unit}] " if s.unit else ""
            choices = f" Values: {s.values_text()}." if s.values else ""
            lines.append(f"{entry}  # {unit}{s.description}{choices}\n")
        text = "".join(lines)
        tmp: str | None = None
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            mode = stat.S_IMODE(p.stat().st_mode) if p.exists() else 0o644
            os.chmod(tmp, mode)
            os.replace(tmp, p)
            tmp = None
            _fsync_dir(p.parent)
        except OSError as exc:
            raise ConfigError(f"{p}: cannot write: {exc.strerror or exc}") from exc
        finally:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)
        logger.info("%s: saved %d parameters", p, len(values))


def _fsync_dir(directory: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# -- documentation -------------------------------------------------------------------
def markdown_table(specs: Iterable[ParamSpec]) -> str:
    """A Markdown table of the parameters (name, type, default, min, max, unit, description).

    Enumerated parameters list their values in the description. Ends with a newline.
    """

    def cell(text: str) -> str:
        return text.replace("|", "\\|").replace("\n", " ")

    rows = ["| name | type | default | min | max | unit | description |",
            "|---|---|---|---|---|---|---|"]
    for s in specs:
        desc = s.description + (f" Values: {s.values_text()}." if s.values else "")
        rows.append(f"| `{s.name}` | {s.kind} | {_fmt(s.default)} | {_fmt(s.min)} | {_fmt(s.max)} | "
                    f"{cell(s.unit)} | {cell(desc)} |")
    return "\n".join(rows) + "\n"


__all__ = [
    "DFLT_MAX_RADPS",
    "GAIN_LIMIT",
    "LQR_R_MIN",
    "LQR_WEIGHT_MAX",
    "MAX_NAME_LEN",
    "ParamKind",
    "ParamSpec",
    "ParamStore",
    "SetResult",
    "build_param_table",
    "markdown_table",
]
