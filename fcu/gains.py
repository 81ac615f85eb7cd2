"""Gain sets: every law's gains for every axis, loaded from YAML and validated.

A gain set is a YAML file::

    name: paper                 # free text
    plant: paper                # the plant it was designed for: paper | nonlinear
    prefilter: false            # static unit-DC reference prefilter for every law
    laws:
      PID:    {pitch: {Kp: 13.99, Ki: 7.39, Kd: 1.70, deriv_filter_radps: 300}, ...}
      PD:     {pitch: {Kp: ..., Kd: ..., deriv_filter_radps: ...}, ...}
      LQR:    {pitch: {Q_diag: [3.8, 32.14, 0.922], R: 1}, ...}
      P-LQR:  {pitch: {Kp: ...}, ...}                 # Q_diag, R default to the LQR entry
      PD-LQR: {pitch: {Kp: ..., Kd: ..., deriv_filter_radps: ...}, ...}
      PD2-LQR: {pitch: {Kp: ..., Kd1: ..., Kd2: ..., deriv_filter_radps: ...}, ...}

Law names are the paper's (``paper_data.yaml``); axes are ``roll pitch yaw z``. Every
law × axis must be present. Unknown keys are refused (a typo must not silently fall
back to a default). ``deriv_filter_radps`` is the bandwidth N of the derivative
filter (:class:`fcu.laws.FilteredDerivative`); omit it for a raw difference. An entry
may override the set's ``prefilter`` with its own boolean. LQR gains K are never
stored: they are computed from Q and R (:func:`fcu.design.lqr_gain`).

Shipped sets (``fcu/data/gains_<name>.yaml``): ``paper`` (Tables 2–7 as printed, the
derivative filter fitted per row, see ``docs/reproduction.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from fcu.design import AxisModel, lqr_gain, unit_dc_prefilter
from fcu.laws import LQR, PD, PD2LQR, PDLQR, PID, PLQR, ControlLaw, Law
from plant.config import as_float, as_float_list, get_mapping, load_yaml, parse_yaml
from plant.errors import ConfigError
from plant.linear import AXES

#: The keys each law accepts in a gain-set entry.
_KEYS: dict[Law, frozenset[str]] = {
    Law.PID: frozenset({"Kp", "Ki", "Kd", "deriv_filter_radps", "u_limit", "prefilter"}),
    Law.PD: frozenset({"Kp", "Kd", "deriv_filter_radps", "prefilter"}),
    Law.LQR: frozenset({"Q_diag", "R", "prefilter"}),
    Law.P_LQR: frozenset({"Kp", "Q_diag", "R", "prefilter"}),
    Law.PD_LQR: frozenset({"Kp", "Kd", "deriv_filter_radps", "Q_diag", "R", "prefilter"}),
    Law.PD2_LQR: frozenset({"Kp", "Kd1", "Kd2", "deriv_filter_radps", "Q_diag", "R", "prefilter"}),
}
#: The keys each law requires (Q_diag and R come from the LQR entry when omitted).
_REQUIRED: dict[Law, frozenset[str]] = {
    Law.PID: frozenset({"Kp", "Ki", "Kd"}),
    Law.PD: frozenset({"Kp", "Kd"}),
    Law.LQR: frozenset({"Q_diag", "R"}),
    Law.P_LQR: frozenset({"Kp"}),
    Law.PD_LQR: frozenset({"Kp", "Kd"}),
    Law.PD2_LQR: frozenset({"Kp", "Kd1", "Kd2"}),
}
_PLANTS = ("paper", "nonlinear")


@dataclass(frozen=True)
class AxisGains:
    """One law's gains for one axis; fields a law does not use stay at their defaults.

    Attributes
    ----------
    kp, ki, kd, kd1, kd2 : float
        Proportional, integral, derivative and (PD2-LQR) first/second-derivative gains.
    q_diag : tuple of float or None
        LQR state weights (diagonal of Q); None = inherit from the set's LQR entry.
    r : float or None
        LQR input weight R; None = inherit.
    deriv_filter_radps : float or None
        Derivative filter bandwidth N in rad/s; None = raw backward difference.
    u_limit : float or None
        PID output clamp (anti-windup), same unit as u.
    prefilter : bool or None
        Unit-DC reference prefilter; None = the set's default.
    """

    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    kd1: float = 0.0
    kd2: float = 0.0
    q_diag: tuple[float, ...] | None = None
    r: float | None = None
    deriv_filter_radps: float | None = None
    u_limit: float | None = None
    prefilter: bool | None = None


_YAML_NAMES = {"Kp": "kp", "Ki": "ki", "Kd": "kd", "Kd1": "kd1", "Kd2": "kd2", "Q_diag": "q_diag",
               "R": "r", "deriv_filter_radps": "deriv_filter_radps", "u_limit": "u_limit",
               "prefilter": "prefilter"}


def _parse_entry(law: Law, data: Any, where: str) -> AxisGains:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping of gains, got {data!r}")
    unknown = set(data) - _KEYS[law]
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)} for {law.label}; "
                          f"allowed: {sorted(_KEYS[law])}")
    missing = _REQUIRED[law] - set(data)
    if missing:
        raise ConfigError(f"{where}: missing key(s) {sorted(missing)} for {law.label}")
    values: dict[str, Any] = {}
    for key, value in data.items():
        name = _YAML_NAMES[key]
        if key == "Q_diag":
            values[name] = tuple(as_float_list(value, f"{where}.Q_diag", lo=0.0))
        elif key == "R":
            values[name] = as_float(value, f"{where}.R", lo=0.0, lo_open=True)
        elif key in ("deriv_filter_radps", "u_limit"):
            values[name] = None if value is None else as_float(value, f"{where}.{key}", lo=0.0,
                                                               lo_open=True)
        elif key == "prefilter":
            if not isinstance(value, bool):
                raise ConfigError(f"{where}.prefilter: expected true or false, got {value!r}")
            values[name] = value
        else:
            values[name] = as_float(value, f"{where}.{key}")
    return AxisGains(**values)


@dataclass(frozen=True)
class GainSet:
    """A complete, validated gain set (see the module docstring for the YAML schema).

    Attributes
    ----------
    name : str
        The set's name.
    plant : str
        ``paper`` or ``nonlinear``: the plant the gains were designed for.
    prefilter : bool
        Default of the unit-DC reference prefilter.
    entries : mapping of (Law, axis) to AxisGains
        All 24 law × axis entries, LQR weights already inherited.
    """

    name: str
    plant: str
    prefilter: bool
    entries: Mapping[tuple[Law, str], AxisGains] = field(repr=False)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> GainSet:
        """Validate a parsed gain-set YAML; ``where`` names the source in errors."""
        unknown = set(data) - {"name", "plant", "prefilter", "laws", "description"}
        if unknown:
            raise ConfigError(f"{where}: unknown top-level key(s) {sorted(unknown)}")
        plant = data.get("plant", "paper")
        if plant not in _PLANTS:
            raise ConfigError(f"{where}.plant: expected one of {_PLANTS}, got {plant!r}")
        prefilter = data.get("prefilter", False)
        if not isinstance(prefilter, bool):
            raise ConfigError(f"{where}.prefilter: expected true or false, got {prefilter!r}")
        laws = get_mapping(data, "laws", where)
        known = {law.label for law in Law}
        extra = set(laws) - known
        if extra:
            raise ConfigError(f"{where}.laws: unknown law(s) {sorted(extra)}; expected {sorted(known)}")
        entries: dict[tuple[Law, str], AxisGains] = {}
        for law in Law:
            section = get_mapping(laws, law.label, f"{where}.laws")
            bad_axes = set(section) - set(AXES)
            if bad_axes:
                raise ConfigError(f"{where}.laws.{law.label}: unknown axis(es) {sorted(bad_axes)}")
            for axis in AXES:
                if axis not in section:
                    raise ConfigError(f"{where}.laws.{law.label}: missing axis '{axis}'")
                entries[law, axis] = _parse_entry(law, section[axis], f"{where}.laws.{law.label}.{axis}")
        for (law, axis), g in list(entries.items()):
            if law.uses_lqr and law is not Law.LQR:
                base = entries[Law.LQR, axis]
                entries[law, axis] = replace(g, q_diag=g.q_diag if g.q_diag is not None else base.q_diag,
                                             r=g.r if g.r is not None else base.r)
        return cls(str(data.get("name", where)), plant, prefilter, entries)

    def gains(self, law: Law, axis: str) -> AxisGains:
        """The entry for ``law`` on ``axis``."""
        if axis not in AXES:
            raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
        return self.entries[law, axis]

    def to_mapping(self) -> dict[str, Any]:
        """The YAML-ready mapping (inherited LQR weights written out explicitly)."""
        laws: dict[str, Any] = {}
        for (law, axis), g in self.entries.items():
            entry: dict[str, Any] = {}
            for key in sorted(_KEYS[law]):
                value = getattr(g, _YAML_NAMES[key])
                if value is None:
                    continue
                entry[key] = list(value) if isinstance(value, tuple) else value
            laws.setdefault(law.label, {})[axis] = entry
        return {"name": self.name, "plant": self.plant, "prefilter": self.prefilter, "laws": laws}


#: The emulator's default gain set per plant (see :func:`default_gain_set`).
DEFAULT_GAIN_SETS = {"paper": "tuned", "nonlinear": "nonlinear"}


def default_gain_set(plant: str) -> GainSet:
    """The gain set ``fcu`` flies when ``--gains`` is not given.

    Paper plants: ``tuned`` — the six laws tuned by ``fcu-tune`` under the §4 envelope
    with the unit-DC prefilter on (every entry meets the paper's spec; the printed
    ``paper`` gains do not all track without steady-state error). Nonlinear plant:
    ``nonlinear``. ``--gains paper`` flies the printed laws exactly.
    """
    if plant not in DEFAULT_GAIN_SETS:
        raise ConfigError(f"plant must be one of {sorted(DEFAULT_GAIN_SETS)}, got {plant!r}")
    return load_gain_set(DEFAULT_GAIN_SETS[plant])


def load_gain_set(source: str | Path) -> GainSet:
    """Load a shipped gain set by name (``paper``) or a gain-set YAML file by path."""
    text = str(source)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        ref = resources.files("fcu").joinpath("data", f"gains_{text}.yaml")
        if not ref.is_file():
            shipped = sorted(p.name[6:-5] for p in resources.files("fcu").joinpath("data").iterdir()
                             if p.name.startswith("gains_"))
            raise ConfigError(f"no shipped gain set {text!r}; shipped: {shipped}, or give a YAML path")
        return GainSet.from_mapping(parse_yaml(ref.read_text(encoding="utf-8"), f"gains_{text}.yaml"),
                                    f"gains_{text}.yaml")
    return GainSet.from_mapping(load_yaml(text), text)


def build_law(law: Law, gains: AxisGains, model: AxisModel, *, prefilter: bool = False) -> ControlLaw:
    """Construct the law for one axis: compute K (LQR family) and the prefilter F.

    Parameters
    ----------
    law : Law
        Which law.
    gains : AxisGains
        Its entry from a :class:`GainSet`.
    model : AxisModel
        The axis model: the LQR is designed on it and the prefilter makes the closed
        loop with it have unit DC gain.
    prefilter : bool
        The set's default for the unit-DC prefilter; ``gains.prefilter`` overrides it.
    """
    use_prefilter = prefilter if gains.prefilter is None else gains.prefilter
    n = gains.deriv_filter_radps
    built: ControlLaw
    if law is Law.PID:
        built = PID(kp=gains.kp, ki=gains.ki, kd=gains.kd, deriv_filter_radps=n, u_limit=gains.u_limit)
    elif law is Law.PD:
        built = PD(kp=gains.kp, kd=gains.kd, deriv_filter_radps=n)
    else:
        if gains.q_diag is None or gains.r is None:
            raise ConfigError(f"{law.label}: LQR weights Q_diag and R are missing")
        k = lqr_gain(model, gains.q_diag, gains.r)
        if law is Law.LQR:
            built = LQR(k=k)
        elif law is Law.P_LQR:
            built = PLQR(k=k, kp=gains.kp)
        elif law is Law.PD_LQR:
            built = PDLQR(k=k, kp=gains.kp, kd=gains.kd, deriv_filter_radps=n)
        else:
            built = PD2LQR(k=k, kp=gains.kp, kd1=gains.kd1, kd2=gains.kd2, deriv_filter_radps=n)
    form = built.dc_form()
    if use_prefilter and form is not None:
        built.prefilter = unit_dc_prefilter(model, form)
    return built
