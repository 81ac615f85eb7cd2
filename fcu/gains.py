"""Gain sets: every law's gains for every axis, loaded from YAML and validated.

A gain set is a YAML file::

    name: paper                 # free text
    plant: paper                # the plant it was designed for: paper | nonlinear
    prefilter: false            # static unit-DC reference prefilter for every law
    laws:
      PID:    {pitch: {Kp: 13.99, Ki: 7.39, Kd: 1.70, deriv_filter_radps: 300}, ...}
      LQR:    {pitch: {Q_diag: [3.8, 32.14, 0.922], R: 1}, ...}
      P-LQR:  {pitch: {Kp: ...}, ...}                 # Q_diag, R default to the LQR entry
      ...

Law names are the paper's (``plant/data/paper_data.yaml``); axes are ``roll pitch yaw z``. Every
law × axis must be present. An entry's keys, which of them are required, their types
and ranges are the law's gain schema (:attr:`fcu.laws.Law.gains`, declared next to
each law class in :mod:`fcu.laws`), plus ``prefilter``: an entry may override the
set's ``prefilter`` with its own boolean. Unknown keys are refused (a typo must not
silently fall back to a default). An omitted derivative-filter bandwidth is a raw
difference (:class:`fcu.laws.FilteredDerivative`), an omitted output limit none, and
the hybrids' omitted LQR weights are the LQR entry's. LQR gains K are never stored:
they are computed from Q and R (:func:`fcu.design.lqr_gain`).

Shipped sets (``fcu/data/gains_<name>.yaml``): ``paper`` (Tables 2–7 as printed, the
derivative filter fitted per row, see ``docs/reproduction.md``), ``tuned`` (every law
tuned on the paper plants by ``fcu-tune``, see ``docs/comparison.md``) and
``nonlinear`` (tuned on the nonlinear quadcopter by :mod:`tools.nonlinear_gains`), and
``robust`` per plant (``gains_robust_paper.yaml``, ``gains_robust_nonlinear.yaml``: every law
tuned by ``fcu-tune --all --robust`` on the nominal plant and a set of perturbed ones
together, see ``docs/comparison.md``); :func:`default_gain_set` says which one ``fcu`` flies
on each plant, and ``load_gain_set("robust", plant)`` picks the file of the plant.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

from fcu.design import AxisModel, lqr_gain, unit_dc_prefilter
from fcu.laws import ControlLaw, Gain, GainKind, GainValue, Law, make_law
from plant.axes import PlantKind
from plant.config import as_float, as_float_list, get_mapping, load_yaml, parse_yaml
from plant.errors import ConfigError
from plant.linear import AXES

_PLANTS = tuple(str(kind) for kind in PlantKind)
#: The kinds of the LQR weights, which a hybrid inherits from the LQR entry.
_WEIGHTS = (GainKind.Q_DIAG, GainKind.R)


def _optional_positive(value: Any, where: str) -> float | None:
    return None if value is None else as_float(value, where, lo=0.0, lo_open=True)


#: How a YAML value of each kind is validated (``where`` names it in errors).
_PARSE: dict[GainKind, Callable[[Any, str], GainValue]] = {
    GainKind.GAIN: as_float,
    GainKind.FILTER: _optional_positive,
    GainKind.LIMIT: _optional_positive,
    GainKind.Q_DIAG: lambda value, where: tuple(as_float_list(value, where, lo=0.0)),
    GainKind.R: lambda value, where: as_float(value, where, lo=0.0, lo_open=True),
}


def _normal(gain: Gain, value: object, law: Law) -> GainValue:
    """``value`` as the plain type of its kind: float, tuple of float, or None."""
    if value is None:
        return None
    try:
        if gain.kind is GainKind.Q_DIAG:
            return tuple(float(v) for v in value)  # type: ignore[attr-defined]
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{law.label} {gain.key}: not a {gain.kind.value} value: {value!r}") from exc


@dataclass(frozen=True)
class AxisGains:
    """One law's gains for one axis, keyed by the law's gain schema.

    Attributes
    ----------
    law : Law
        The law whose schema (:attr:`fcu.laws.Law.gains`) the values follow.
    values : mapping of str to float, tuple of float or None
        By :attr:`fcu.laws.Gain.key`, every key of the schema, in schema order (a key
        not given is None): floats for ``GAIN``, ``FILTER``, ``LIMIT`` and ``R``, a
        tuple for ``Q_DIAG``. None means no filter, no limit, or LQR weights still to
        inherit from the set's LQR entry (see :class:`fcu.laws.GainKind`).
    prefilter : bool or None
        Unit-DC reference prefilter; None = the set's default.

    Raises
    ------
    ConfigError
        If a key is not in the law's schema or a required gain is missing.

    Examples
    --------
    >>> g = AxisGains(Law.PD, {"Kp": 2, "Kd": 0.5})
    >>> g["Kp"], g.replace(Kp=3.0)["Kp"], g.by_order(1), g.of_kind(GainKind.FILTER)
    (2.0, 3.0, 0.5, None)
    """

    law: Law
    values: Mapping[str, GainValue]
    prefilter: bool | None = None

    def __post_init__(self) -> None:
        schema = self.law.gains
        unknown = set(self.values) - {g.key for g in schema}
        if unknown:
            raise ConfigError(f"{self.law.label}: unknown gain(s) {sorted(unknown)}; "
                              f"allowed: {sorted(g.key for g in schema)}")
        missing = sorted(g.key for g in schema if g.required and self.values.get(g.key) is None)
        if missing:
            raise ConfigError(f"{self.law.label}: missing gain(s) {missing}")
        normal = {g.key: _normal(g, self.values.get(g.key), self.law) for g in schema}
        object.__setattr__(self, "values", MappingProxyType(normal))

    def __hash__(self) -> int:
        return hash((self.law, tuple(self.values.items()), self.prefilter))

    def __reduce__(self) -> tuple[type[AxisGains], tuple[Law, dict[str, GainValue], bool | None]]:
        """Pickle as the constructor's arguments (the read-only view of the values does not pickle),
        so gain sets travel to worker processes."""
        return (AxisGains, (self.law, dict(self.values), self.prefilter))

    def __getitem__(self, key: str) -> GainValue:
        """The value of the gain with YAML key ``key``; KeyError if the law has none."""
        return self.values[key]

    def replace(self, **values: GainValue) -> AxisGains:
        """A copy with the gains named by key replaced (validated as at construction)."""
        return dataclasses.replace(self, values={**self.values, **values})

    def by_order(self, order: int) -> float:
        """The ``GAIN`` on the ``order``-th derivative of the output error (−1: its
        integral, 0: the error itself); 0.0 if the law has none."""
        for g in self.law.gains:
            if g.order == order:
                value = self.values[g.key]
                assert isinstance(value, float)
                return value
        return 0.0

    def of_kind(self, kind: GainKind) -> GainValue:
        """The value of the law's gain of ``kind`` (a kind other than ``GAIN``, of which
        a law has at most one); None if the law has none or it is not given."""
        for g in self.law.gains:
            if g.kind is kind:
                return self.values[g.key]
        return None

    def lqr_weights(self) -> tuple[tuple[float, ...], float] | None:
        """The LQR weights (Q diagonal, R); None if the law has no LQR or they are not given."""
        q, r = self.of_kind(GainKind.Q_DIAG), self.of_kind(GainKind.R)
        if not isinstance(q, tuple) or not isinstance(r, float):
            return None
        return q, r


def _parse_entry(law: Law, data: Any, where: str) -> AxisGains:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a mapping of gains, got {data!r}")
    keys = {g.key for g in law.gains} | {"prefilter"}
    unknown = set(data) - keys
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)} for {law.label}; "
                          f"allowed: {sorted(keys)}")
    missing = sorted(g.key for g in law.gains if g.required and g.key not in data)
    if missing:
        raise ConfigError(f"{where}: missing key(s) {missing} for {law.label}")
    values = {g.key: _PARSE[g.kind](data[g.key], f"{where}.{g.key}") for g in law.gains if g.key in data}
    prefilter = data.get("prefilter")
    if prefilter is not None and not isinstance(prefilter, bool):
        raise ConfigError(f"{where}.prefilter: expected true or false, got {prefilter!r}")
    return AxisGains(law, values, prefilter)


@dataclass(frozen=True)
class GainSet:
    """A complete, validated gain set (see the module docstring for the YAML schema).

    Attributes
    ----------
    name : str
        The set's name.
    plant : PlantKind
        The plant the gains were designed for.
    prefilter : bool
        Default of the unit-DC reference prefilter.
    entries : mapping of (Law, axis) to AxisGains
        All 24 law × axis entries, LQR weights already inherited.
    """

    name: str
    plant: PlantKind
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
        for (law, name), g in list(entries.items()):
            base = entries[Law.LQR, name]
            inherited = {gain.key: base.of_kind(gain.kind) for gain in law.gains
                         if gain.kind in _WEIGHTS and g[gain.key] is None}
            if inherited:
                entries[law, name] = g.replace(**inherited)
        return cls(str(data.get("name", where)), PlantKind(plant), prefilter, entries)

    def gains(self, law: Law, axis: str) -> AxisGains:
        """The entry for ``law`` on ``axis``."""
        if axis not in AXES:
            raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
        return self.entries[law, axis]

    def to_mapping(self) -> dict[str, Any]:
        """The YAML-ready mapping (inherited LQR weights written out explicitly)."""
        laws: dict[str, Any] = {}
        for (law, axis), g in self.entries.items():
            items: dict[str, GainValue | bool] = {**g.values, "prefilter": g.prefilter}
            entry: dict[str, Any] = {}
            for key in sorted(items):
                value = items[key]
                if value is None:
                    continue
                entry[key] = list(value) if isinstance(value, tuple) else value
            laws.setdefault(law.label, {})[str(axis)] = entry
        return {"name": self.name, "plant": str(self.plant), "prefilter": self.prefilter, "laws": laws}


#: Shipped set names with one file per plant, ``gains_<name>_<plant>.yaml`` (:func:`load_gain_set`):
#: ``robust``, tuned by ``fcu-tune --all --robust`` on the nominal plant and perturbed ones together.
PER_PLANT_SETS: tuple[str, ...] = ("robust",)

#: The emulator's default gain set per plant (see :func:`default_gain_set`).
DEFAULT_GAIN_SETS: Mapping[PlantKind, str] = {PlantKind.PAPER: "tuned", PlantKind.NONLINEAR: "nonlinear"}


def default_gain_set(plant: PlantKind | str) -> GainSet:
    """The gain set ``fcu`` flies when ``--gains`` is not given.

    Paper plants: ``tuned`` — the six laws tuned by ``fcu-tune`` under the §4 envelope
    with the unit-DC prefilter on (every entry meets the paper's spec; the printed
    ``paper`` gains do not all track without steady-state error). Nonlinear plant:
    ``nonlinear``. ``--gains paper`` flies the printed laws exactly.
    """
    if plant not in DEFAULT_GAIN_SETS:
        raise ConfigError(f"plant must be one of {sorted(str(k) for k in DEFAULT_GAIN_SETS)}, got {plant!r}")
    return load_gain_set(DEFAULT_GAIN_SETS[PlantKind(plant)])


def names_a_file(source: str | Path) -> bool:
    """True if ``source`` is a gain-set YAML path (it has a ``/`` or ends in ``.yaml``/``.yml``),
    False if it is a shipped name (``paper``, ``robust``): how :func:`load_gain_set` reads it."""
    text = str(source)
    return "/" in text or text.endswith((".yaml", ".yml"))


def load_gain_set(source: str | Path, plant: PlantKind | str | None = None) -> GainSet:
    """Load a shipped gain set by name (``paper``) or a gain-set YAML file by path.

    Some shipped names have one file per plant (``robust``: ``gains_robust_paper.yaml`` and
    ``gains_robust_nonlinear.yaml``, see :data:`PER_PLANT_SETS`): ``plant`` picks the
    file (``robust_paper`` names it directly). ``plant`` is ignored for other names and
    paths; the caller still checks that the set's own plant is the one it flies.
    """
    text = str(source)
    if not names_a_file(text):
        data = resources.files("fcu").joinpath("data")
        if text in PER_PLANT_SETS:
            if plant is None or plant not in _PLANTS:
                names = ", ".join(f"{text}_{k}" for k in _PLANTS)
                raise ConfigError(f"gain set {text!r} ships one file per plant: give the plant "
                                  f"(one of {list(_PLANTS)}) or name {names}")
            text = f"{text}_{plant}"
        ref = data.joinpath(f"gains_{text}.yaml")
        if not ref.is_file():
            per_plant = {f"{name}_{kind}": name for name in PER_PLANT_SETS for kind in _PLANTS}
            shipped = sorted({per_plant.get(p.name[6:-5], p.name[6:-5]) for p in data.iterdir()
                              if p.name.startswith("gains_")} | set(PER_PLANT_SETS))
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
    if gains.law is not law:
        raise ConfigError(f"{law.label}: given the gains of {gains.law.label}")
    use_prefilter = prefilter if gains.prefilter is None else gains.prefilter
    k: tuple[float, ...] = ()
    if law.uses_lqr:
        weights = gains.lqr_weights()
        if weights is None:
            missing = [g.key for g in law.gains if g.kind in _WEIGHTS]
            raise ConfigError(f"{law.label}: LQR weights {' and '.join(missing)} are missing")
        k = lqr_gain(model, *weights)
    built = make_law(law, gains.values, k)
    form = built.dc_form()
    if use_prefilter and form is not None:
        built.prefilter = unit_dc_prefilter(model, form)
    return built
