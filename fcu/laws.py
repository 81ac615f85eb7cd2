"""The six control laws of the paper (§3), one small class each behind one interface.

Every law is a discrete-time SISO controller for one axis, run once per loop period:

    u = law.update(reference, measurement, dt, limit)   # one tick; dt in s
    law.start(reference, measurement, u_prev, dt)       # bumpless start (arming, a new law or gains)
    law.reset(measurement)                              # forget history (no derivative kick)

``reference`` is the axis setpoint r (rad for roll/pitch/yaw, m for z, up), the
``measurement`` carries the output y, its rate ẏ (which seeds the derivative filters
on a start) and, for the LQR family, the state vector x in the realisation the LQR was
designed on. ``u`` is the axis control input (the
paper's u1–u4: N or N m on the nonlinear plant, the transfer-function input on the
paper plants); ``limit`` says the actuators saturated on the last tick (PID
anti-windup). The laws know nothing of MAVLink, clocks or the plant; gains are
fixed at construction.

Equations implemented (e = F·r − y; ẏ_f, ÿ_f are the filtered first and second
derivatives of the measurement, see :class:`FilteredDerivative`; F is the static
reference prefilter, 1 unless enabled):

=========  ===================================================  ==============
law        u                                                    paper
=========  ===================================================  ==============
PID        Kp·e + Ki·∫e dt − Kd·ẏ_f                             eq 48, Table 2
PD         Kp·e − Kd·ẏ_f                                        eq 49–52, T. 3
LQR        F·r − K·x                                            eq 53–57, T. 4
P-LQR      F·r − K·x + Kp·e                                     §3.4, Table 5
PD-LQR     F·r − K·x + Kp·e − Kd·ẏ_f                            §3.5, Table 6
PD2-LQR    F·r − K·x + Kp·e − Kd1·ẏ_f − Kd2·ÿ_f                 §3.6, Table 7
=========  ===================================================  ==============

Each law class also declares its gains once, as data: ``GAINS``, a tuple of
:class:`Gain` records (YAML key, constructor keyword, parameter suffix, description,
:class:`GainKind`, derivative order, required or optional, :class:`Tuning`), and
``PARAM_PREFIX``, the first part of its parameter names. The gain sets
(:mod:`fcu.gains`), the parameter table (:mod:`fcu.paramtable`), the tuner and the
generated documents all read that schema (``Law.gains``), and :func:`make_law`
constructs a law from values keyed by it, so adding a gain to a law is one edit here.

After each :meth:`ControlLaw.update` a law's ``terms`` (:class:`LawTerms`) hold that
tick's output split into its parts — reference feed-forward ``ff`` (F·r, the LQR family),
proportional ``p`` (Kp·e), integral ``i`` (PID), derivative ``d`` (the −Kd terms) and state
feedback ``sf`` (−K·x, the LQR family) — with ``u = ff + p + i + d + sf`` (before a PID's
output clamp): what the flight log and PID_TUNING report.

Derivatives act on the measurement, not the error: with a constant reference this
is eq 49–52 exactly (dr/dt = 0) and a setpoint step gives no derivative kick. The
hybrid laws are cascades: the outer P / PD / PD² loop on the output error closes
around the inner LQR state-feedback loop u = F·r − K·x, as §3.4–3.6 describe.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum, IntEnum
from math import isfinite
from types import MappingProxyType
from typing import Any, ClassVar, Protocol

from plant.errors import ConfigError, SimulationError


class Law(IntEnum):
    """The six laws; the integer value is the ``FCU_LAW`` parameter encoding."""

    PID = 0
    PD = 1
    LQR = 2
    P_LQR = 3
    PD_LQR = 4
    PD2_LQR = 5

    @property
    def label(self) -> str:
        """The paper's name (``P-LQR``), as used in ``paper_data.yaml`` and JSON output."""
        return self.name.replace("_", "-")

    @property
    def cli(self) -> str:
        """The command-line spelling (``plqr``)."""
        return self.name.replace("_", "").lower()

    @property
    def gains(self) -> tuple[Gain, ...]:
        """The law's gain schema (its class's ``GAINS``), in parameter-table order."""
        return _CLASSES[self].GAINS

    @property
    def param_prefix(self) -> str:
        """The first part of the law's parameter names (``PD2`` of ``PD2_R_D1``)."""
        return _CLASSES[self].PARAM_PREFIX

    def gain(self, key: str) -> Gain:
        """The schema record of the gain with YAML key ``key``; KeyError if the law has none."""
        for g in self.gains:
            if g.key == key:
                return g
        raise KeyError(f"{self.label} has no gain {key!r}")

    @property
    def uses_lqr(self) -> bool:
        """True for the laws with an inner LQR state-feedback loop (a Q diagonal in their schema)."""
        return any(g.kind is GainKind.Q_DIAG for g in self.gains)

    @classmethod
    def parse(cls, text: str) -> Law:
        """Accept the paper's name (``PD2-LQR``), the CLI name (``pd2lqr``) or the integer."""
        key = text.strip().upper().replace("-", "_")
        for law in cls:
            if key in (law.name, law.name.replace("_", "")) or text.strip() == str(law.value):
                return law
        names = ", ".join(f"{law.cli} ({law.label})" for law in cls)
        raise ConfigError(f"unknown control law {text!r}; expected one of {names}")


class GainKind(Enum):
    """What a gain-schema entry is, which fixes its value type, range and encoding.

    Members
    -------
    GAIN
        A scalar gain (any finite real) on the output error, its integral or a
        derivative of the measurement (see :attr:`Gain.order`).
    FILTER
        The derivative-filter bandwidth N in rad/s (> 0); None = raw backward difference
        (stored as 0 in the parameter table).
    LIMIT
        A symmetric output clamp, unit of u (> 0); None = no clamp (stored as 0).
    Q_DIAG
        The LQR state weights, the diagonal of Q (each ≥ 0, one per state of the design
        realisation); parameters ``Q1..Qn``.
    R
        The LQR input weight (> 0).

    An optional ``FILTER`` or ``LIMIT`` defaults to None; an optional ``Q_DIAG`` or ``R``
    (the hybrids' inner LQR) defaults to the LQR entry's of the same axis.
    """

    GAIN = "gain"
    FILTER = "filter"
    LIMIT = "limit"
    Q_DIAG = "q_diag"
    R = "r"


class Tuning(Enum):
    """How the tuner (``fcu-tune``) varies a gain.

    Members
    -------
    FIXED
        Kept from the starting entry.
    LINEAR
        Varied within the gain bounds.
    LOG
        Each element varied as its log10 (an LQR weight); R is then fixed at 1, since
        R only scales Q.
    LOG_ON_REQUEST
        As ``LOG``, only when Q tuning is asked for (``fcu-tune --tune-q``).
    """

    FIXED = "fixed"
    LINEAR = "linear"
    LOG = "log"
    LOG_ON_REQUEST = "log on request"


#: A gain's value: a float, the Q diagonal, or None (see :class:`GainKind`).
GainValue = float | tuple[float, ...] | None


@dataclass(frozen=True)
class Gain:
    """One entry of a law's gain schema: everything the gain sets, parameter table,
    tuner and documents need to know about one gain.

    Attributes
    ----------
    key : str
        The key in a gain-set YAML entry and in :class:`fcu.gains.AxisGains` (``Kd1``).
    name : str
        The Python name: the law constructor's keyword for a ``GAIN``, ``FILTER`` or
        ``LIMIT`` (``kd1``), and the tuner's variable name (``log10_q0`` for Q).
    suffix : str
        The parameter name's last part (``D1`` of ``PD2_R_D1``); for ``Q_DIAG`` the
        stem of ``Q1..Qn``.
    kind : GainKind
        What the value is.
    text : str
        One-line description for the parameter table; ``{u}`` stands for the unit of
        the axis output (rad or m), ``{k}`` for the index of a Q entry.
    order : int or None
        ``GAIN`` only: the derivative order of the output error the gain multiplies
        (−1 its integral, 0 the error, 1 and 2 the first and second derivatives of the
        measurement); None for the other kinds.
    required : bool
        Whether a gain-set entry must give it (else see :class:`GainKind` for the default).
    tuning : Tuning
        How the tuner varies it.
    """

    key: str
    name: str
    suffix: str
    kind: GainKind
    text: str
    order: int | None = None
    required: bool = True
    tuning: Tuning = Tuning.FIXED

    def __post_init__(self) -> None:
        if (self.order is None) == (self.kind is GainKind.GAIN):
            raise ConfigError(f"gain {self.key}: an order is given exactly for kind GAIN")
        allowed = {GainKind.GAIN: (Tuning.FIXED, Tuning.LINEAR),
                   GainKind.Q_DIAG: (Tuning.FIXED, Tuning.LOG, Tuning.LOG_ON_REQUEST)}
        if self.tuning not in allowed.get(self.kind, (Tuning.FIXED,)):
            raise ConfigError(f"gain {self.key}: a {self.kind.value} cannot be tuned {self.tuning.value}")


def _lqr_weights(*, inner: bool) -> tuple[Gain, Gain]:
    """Q and R of the LQR law (``inner=False``) or of a hybrid's inner LQR loop, which
    inherits them from the LQR entry when omitted and tunes Q only on request."""
    lqr = "inner LQR" if inner else "LQR"
    return (Gain("Q_diag", "q", "Q", GainKind.Q_DIAG,
                 f"{lqr} state weight Q[{{k}},{{k}}] (state {{k}} of the design realisation)",
                 required=not inner, tuning=Tuning.LOG_ON_REQUEST if inner else Tuning.LOG),
            Gain("R", "r", "R", GainKind.R, f"{lqr} input weight R (> 0)", required=not inner))


_KP = Gain("Kp", "kp", "P", GainKind.GAIN, "proportional gain Kp, u per {u} of error",
           order=0, tuning=Tuning.LINEAR)
_KD = Gain("Kd", "kd", "D", GainKind.GAIN, "derivative gain Kd on the measurement, u per {u}/s",
           order=1, tuning=Tuning.LINEAR)
_FILTER = Gain("deriv_filter_radps", "deriv_filter_radps", "DFLT", GainKind.FILTER,
               "derivative filter bandwidth N of N s/(s+N); 0 = raw difference", required=False)


class Measurement(Protocol):
    """What a law reads each tick for one axis (any object with these attributes).

    The vehicles hand the firmware either :class:`AxisMeasurement` records or, on the
    paper plants, the plant's own per-axis objects (no allocation on the 1 kHz path);
    either way a measurement is read during the tick and not kept past the next plant
    step.

    Attributes
    ----------
    y : float
        The controlled output: angle in rad or altitude z in m (up).
    x : tuple of float
        The state in the realisation the LQR was designed on (the canonical state of
        a paper plant; ``(angle, rate)`` or ``(z, ż)`` on the nonlinear plant). Empty
        for laws that do not use it.
    rate : float
        The estimate of ẏ (rad/s or m/s): the gyro / climb-rate estimate. It seeds the
        derivative filters of a law switched in mid-flight.
    """

    @property
    def y(self) -> float: ...

    @property
    def x(self) -> tuple[float, ...]: ...

    @property
    def rate(self) -> float: ...


@dataclass(slots=True)
class AxisMeasurement:
    """A plain :class:`Measurement` record (y, x, rate; see there for units).

    Not frozen on purpose: a frozen dataclass costs ~4x more to build (``object.__setattr__``
    per field) and four are built per tick on the nonlinear plant; treat it as read-only.
    """

    y: float
    x: tuple[float, ...] = field(default=())
    rate: float = 0.0


@dataclass(frozen=True)
class LinearTerms:
    """A law's equations below saturation, as data (for the closed-loop pole check).

    With the reference at 0 every law is ``u = −g_y·y − K·x + I − Kd1·ẏ_f − Kd2·ÿ_f``,
    the integral ``I`` advancing by ``−Ki·y·dt`` after each tick, ẏ_f the filtered
    derivative of y and ÿ_f that of ẏ_f (:class:`FilteredDerivative`).

    Attributes
    ----------
    g_y : float
        Gain on the output y (Kp), u per unit of y.
    k : tuple of float
        State-feedback gain K on the design realisation's state (empty: none).
    ki : float
        Integral gain (0: no integrator).
    kd1, kd2 : float
        Gains on the first and second filtered derivatives of y.
    deriv_filter_radps : float or None
        The derivative filters' bandwidth N (None: raw backward difference).
    """

    g_y: float
    k: tuple[float, ...] = ()
    ki: float = 0.0
    kd1: float = 0.0
    kd2: float = 0.0
    deriv_filter_radps: float | None = None


class LawTerms:
    """The parts of a law's last output, axis input units (0 for a part the law has not).

    Written in place by every :meth:`ControlLaw.update` (one object per law, no
    allocation per tick); ``u = ff + p + i + d + sf`` up to rounding, before a PID's
    output clamp.

    Attributes
    ----------
    ff : float
        Reference feed-forward F·r of the LQR family's inner loop.
    p : float
        Proportional term Kp·e, e = F·r − y.
    i : float
        Integral term (PID): the integrated error the output used.
    d : float
        Derivative terms on the measurement: −Kd·ẏ_f, or −Kd1·ẏ_f − Kd2·ÿ_f.
    sf : float
        State feedback −K·x of the LQR family.
    """

    __slots__ = ("d", "ff", "i", "p", "sf")

    def __init__(self) -> None:
        self.ff = self.p = self.i = self.d = self.sf = 0.0

    def clear(self) -> None:
        """Every part 0 (a law reset or started: no output yet)."""
        self.ff = self.p = self.i = self.d = self.sf = 0.0

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """``(ff, p, i, d, sf)``."""
        return (self.ff, self.p, self.i, self.d, self.sf)

    def __repr__(self) -> str:
        return "LawTerms(ff={}, p={}, i={}, d={}, sf={})".format(*self.as_tuple())


class ControlLaw(Protocol):
    """The interface every law implements."""

    law: Law
    #: Static reference gain F (1 = off); set by :func:`fcu.gains.build_law`.
    prefilter: float
    #: The parts of the last output (:class:`LawTerms`).
    terms: LawTerms

    def update(self, reference: float, measurement: Measurement, dt: float,
               limit: bool = False) -> float:
        """Run one tick of ``dt`` s and return the axis control input ``u``."""
        ...

    def reset(self, measurement: Measurement | None = None, rate: float = 0.0) -> None:
        """Forget all history; seed the derivative filters with ``measurement.y`` and its
        current ``rate`` (unit/s) if given, so a law switched in mid-flight does not kick."""
        ...

    def start(self, reference: float, measurement: Measurement, u_prev: float, dt: float) -> None:
        """Bumpless start at this tick: as :meth:`reset`, with the previous sample taken
        one period ``dt`` (s) ago on the measured rate, so the first derivative is that
        rate, not a kick; a law with integral action also presets it so that its first
        output for ``reference`` equals ``u_prev`` (the command held until now)."""
        ...

    def dc_form(self) -> tuple[float, float, tuple[float, ...]] | None:
        """Steady-state form for the prefilter, or None if the law has integral action."""
        ...

    def linear_terms(self) -> LinearTerms:
        """The law's equations below saturation (:class:`LinearTerms`)."""
        ...


def _check_finite(value: float, what: str) -> None:
    if not math.isfinite(value):
        raise SimulationError(f"{what} is not finite: {value!r}")


def _gain(value: float, name: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"gain {name} must be finite, got {value!r}")
    return v


def _start_filters(law: ControlLaw, measurement: Measurement, dt: float) -> None:
    """Reset ``law`` as if its filters had been running on the measured rate (see
    :meth:`ControlLaw.start`): previous sample ``y − ẏ·dt``, filter state ``ẏ``."""
    rate = measurement.rate
    law.reset(AxisMeasurement(measurement.y - rate * dt, measurement.x, rate), rate)


class FilteredDerivative:
    """Derivative of a sampled signal through a first-order low-pass filter.

    Continuous model ``D(s) = N·s / (s + N)`` (N = ``cutoff_radps``, rad/s),
    discretised by the backward-Euler map ``s → (1 − z⁻¹)/dt``::

        d[k] = (d[k−1] + N·(v[k] − v[k−1])) / (1 + N·dt)

    which is ArduPilot's form (raw difference, then a first-order IIR with
    ``alpha = N·dt / (1 + N·dt)``). ``cutoff_radps=None`` gives the raw backward
    difference ``(v[k] − v[k−1]) / dt``. The first sample after :meth:`reset` only
    seeds the history and returns 0, so a law never kicks on start-up.

    Parameters
    ----------
    cutoff_radps : float or None
        Filter bandwidth N in rad/s (> 0), or None for no filter.
    """

    __slots__ = ("_d", "_n", "_prev")

    def __init__(self, cutoff_radps: float | None) -> None:
        if cutoff_radps is not None and not (math.isfinite(cutoff_radps) and cutoff_radps > 0.0):
            raise ConfigError(f"derivative filter cutoff must be a positive number of rad/s, "
                              f"got {cutoff_radps!r}")
        self._n = cutoff_radps
        self._prev: float | None = None
        self._d = 0.0

    def reset(self, value: float | None = None, derivative: float = 0.0) -> None:
        """Forget history; ``value`` becomes the previous sample and ``derivative``
        (unit/s) the filter state, so a running signal continues without a kick."""
        self._prev = value
        self._d = derivative if value is not None else 0.0

    @property
    def value(self) -> float:
        """The last output, unit/s."""
        return self._d

    @property
    def cutoff_radps(self) -> float | None:
        """The bandwidth N, rad/s (None: raw backward difference)."""
        return self._n

    def coefficients(self, dt: float) -> tuple[float, float]:
        """``(a, b)`` of :meth:`update` written as ``d[k] = a·d[k−1] + b·(v[k] − v[k−1])``.

        ``a = 1/(1 + N·dt)``, ``b = N/(1 + N·dt)``; raw difference ``a = 0``, ``b = 1/dt``
        (``dt`` in s).
        """
        if self._n is None:
            return 0.0, 1.0 / dt
        return 1.0 / (1.0 + self._n * dt), self._n / (1.0 + self._n * dt)

    def update(self, value: float, dt: float) -> float:
        """Feed one sample taken ``dt`` s after the previous one; return the derivative (unit/s)."""
        prev = self._prev
        self._prev = value
        if prev is None:
            return 0.0
        if self._n is None:
            self._d = (value - prev) / dt
        else:
            self._d = (self._d + self._n * (value - prev)) / (1.0 + self._n * dt)
        return self._d


class PID:
    """Parallel PID, eq 48 (Table 2), derivative on measurement, with anti-windup.

    ``u = Kp·e + Ki·∫e dt − Kd·ẏ_f`` with ``e = F·r − y``. The integral is the
    forward-Euler sum of past errors (the current error enters at the next tick).

    Anti-windup (ArduPilot ``AC_PID`` style, conditional integration): the integral is
    frozen while the actuator is saturated in the direction the error would drive it —
    either because the caller passes ``limit=True`` (the mixer saturated on the last
    tick) or because the output exceeds ``u_limit`` (then ``u`` is also clamped).

    Parameters
    ----------
    kp, ki, kd : float
        Gains (units of u per unit error, per unit error·s, per unit error/s).
    deriv_filter_radps : float or None
        Derivative filter bandwidth N in rad/s (see :class:`FilteredDerivative`).
    prefilter : float
        Static reference gain F (1 = off).
    u_limit : float or None
        Optional symmetric output clamp |u| ≤ u_limit.
    """

    law = Law.PID
    PARAM_PREFIX: ClassVar[str] = "PID"
    GAINS: ClassVar[tuple[Gain, ...]] = (
        _KP,
        Gain("Ki", "ki", "I", GainKind.GAIN, "integral gain Ki, u per {u} s of integrated error",
             order=-1, tuning=Tuning.LINEAR),
        _KD,
        _FILTER,
        Gain("u_limit", "u_limit", "ULIM", GainKind.LIMIT,
             "output clamp |u| <= ULIM (axis input unit) with anti-windup; 0 = none", required=False),
    )

    def __init__(self, *, kp: float, ki: float, kd: float, deriv_filter_radps: float | None = None,
                 prefilter: float = 1.0, u_limit: float | None = None) -> None:
        self.kp, self.ki, self.kd = _gain(kp, "Kp"), _gain(ki, "Ki"), _gain(kd, "Kd")
        self.prefilter = _gain(prefilter, "prefilter")
        if u_limit is not None and not (math.isfinite(u_limit) and u_limit > 0):
            raise ConfigError(f"u_limit must be a positive finite number, got {u_limit!r}")
        self.u_limit = u_limit
        self._deriv = FilteredDerivative(deriv_filter_radps)
        self.integral = 0.0
        self.terms = LawTerms()

    def reset(self, measurement: Measurement | None = None, rate: float = 0.0) -> None:
        """Zero the integral and seed the derivative with ``measurement.y`` and ``rate``."""
        self.integral = 0.0
        self._deriv.reset(None if measurement is None else measurement.y, rate)
        self.terms.clear()

    def start(self, reference: float, measurement: Measurement, u_prev: float, dt: float) -> None:
        """Bumpless start (:meth:`ControlLaw.start`): the integral is preset so that the
        first output for ``reference`` is ``u_prev``."""
        _start_filters(self, measurement, dt)
        if self.ki != 0.0:
            e = self.prefilter * reference - measurement.y
            self.integral = u_prev - self.kp * e + self.kd * measurement.rate

    def update(self, reference: float, measurement: Measurement, dt: float,
               limit: bool = False) -> float:
        """One tick: returns u; ``limit`` says the actuator saturated on the last tick."""
        y = measurement.y
        if not isfinite(reference + y):  # a finite sum: both finite (else look closer)
            _check_finite(reference, "reference")
            _check_finite(y, "measurement")
        e = self.prefilter * reference - y
        terms = self.terms
        terms.p, terms.i, terms.d = self.kp * e, self.integral, -self.kd * self._deriv.update(y, dt)
        u = terms.p + terms.i + terms.d
        if self.u_limit is not None and abs(u) > self.u_limit:
            u = math.copysign(self.u_limit, u)
            limit = True
        # Integrate unless saturated in the direction this error would push further.
        if not (limit and e * u > 0.0):
            self.integral += self.ki * e * dt
        return u

    def dc_form(self) -> None:
        """Integral action already gives unit DC gain: no prefilter form."""
        return None

    def linear_terms(self) -> LinearTerms:
        """``u = −Kp·y + I − Kd·ẏ_f`` with ``I`` advancing by ``−Ki·y·dt`` (reference 0)."""
        return LinearTerms(self.kp, (), self.ki, self.kd, 0.0, self._deriv.cutoff_radps)


class PD:
    """PD, eq 49–52 (Table 3): ``u = Kp·(F·r − y) − Kd·ẏ_f`` (derivative on measurement).

    Parameters
    ----------
    kp, kd : float
        Gains.
    deriv_filter_radps : float or None
        Derivative filter bandwidth N in rad/s.
    prefilter : float
        Static reference gain F (1 = off).
    """

    law = Law.PD
    PARAM_PREFIX: ClassVar[str] = "PD"
    GAINS: ClassVar[tuple[Gain, ...]] = (_KP, _KD, _FILTER)

    def __init__(self, *, kp: float, kd: float, deriv_filter_radps: float | None = None,
                 prefilter: float = 1.0) -> None:
        self.kp, self.kd = _gain(kp, "Kp"), _gain(kd, "Kd")
        self.prefilter = _gain(prefilter, "prefilter")
        self._deriv = FilteredDerivative(deriv_filter_radps)
        self.terms = LawTerms()

    def reset(self, measurement: Measurement | None = None, rate: float = 0.0) -> None:
        """Seed the derivative with ``measurement.y`` and ``rate``."""
        self._deriv.reset(None if measurement is None else measurement.y, rate)
        self.terms.clear()

    def start(self, reference: float, measurement: Measurement, u_prev: float, dt: float) -> None:
        """Bumpless start (:meth:`ControlLaw.start`); no integral to preset."""
        _start_filters(self, measurement, dt)

    def update(self, reference: float, measurement: Measurement, dt: float,
               limit: bool = False) -> float:
        """One tick: returns u (``limit`` is accepted for the common interface)."""
        y = measurement.y
        if not isfinite(reference + y):  # a finite sum: both finite (else look closer)
            _check_finite(reference, "reference")
            _check_finite(y, "measurement")
        terms = self.terms
        terms.p, terms.d = self.kp * (self.prefilter * reference - y), -self.kd * self._deriv.update(y, dt)
        return terms.p + terms.d

    def dc_form(self) -> tuple[float, float, tuple[float, ...]]:
        """At steady state ``u = Kp·r − Kp·y``."""
        return self.kp, self.kp, ()

    def linear_terms(self) -> LinearTerms:
        """``u = −Kp·y − Kd·ẏ_f`` (reference 0)."""
        return LinearTerms(self.kp, (), 0.0, self.kd, 0.0, self._deriv.cutoff_radps)


class _LQRCascade:
    """Shared machinery of the LQR family: ``u = F·r − K·x + Kp·e − Kd1·ẏ_f − Kd2·ÿ_f``.

    ÿ_f is the filtered derivative of ẏ_f (two first-order filtered differentiators in
    series), so it is zero on the first two ticks after a reset.
    """

    law: Law
    PARAM_PREFIX: ClassVar[str]
    GAINS: ClassVar[tuple[Gain, ...]]

    def __init__(self, *, k: Sequence[float], kp: float = 0.0, kd1: float = 0.0, kd2: float = 0.0,
                 deriv_filter_radps: float | None = None, prefilter: float = 1.0) -> None:
        self.k = tuple(_gain(v, f"K[{i}]") for i, v in enumerate(k))
        if not self.k:
            raise ConfigError("LQR gain K must have at least one element")
        self.kp, self.kd1, self.kd2 = _gain(kp, "Kp"), _gain(kd1, "Kd1"), _gain(kd2, "Kd2")
        self.prefilter = _gain(prefilter, "prefilter")
        self._d1 = FilteredDerivative(deriv_filter_radps)
        self._d2 = FilteredDerivative(deriv_filter_radps)
        self.terms = LawTerms()
        self._two = len(self.k) == 2  # the hover models' (y, ẏ) state: the tick's fast path

    def reset(self, measurement: Measurement | None = None, rate: float = 0.0) -> None:
        """Seed the first derivative with ``measurement.y`` and ``rate``; the second
        derivative starts from ``rate`` with zero output."""
        self._d1.reset(None if measurement is None else measurement.y, rate)
        self._d2.reset(None if measurement is None else rate)
        self.terms.clear()

    def start(self, reference: float, measurement: Measurement, u_prev: float, dt: float) -> None:
        """Bumpless start (:meth:`ControlLaw.start`); no integral to preset."""
        _start_filters(self, measurement, dt)

    def update(self, reference: float, measurement: Measurement, dt: float,
               limit: bool = False) -> float:
        """One tick: returns u (``limit`` is accepted for the common interface)."""
        y, x = measurement.y, measurement.x
        # Unrolled for the 2-state axes (this runs four times per tick), checked otherwise.
        if self._two and len(x) == 2:
            k0, k1 = self.k
            x0, x1 = x
            kx = k0 * x0 + k1 * x1
        else:
            kx = self._feedback(x)
        # One check for all inputs (this runs 4000 times a second): a sum is finite
        # exactly when every term is, short of overflow near 1e308.
        if not isfinite(reference + y + kx):
            _check_finite(reference, "reference")
            _check_finite(y, "measurement")
            raise SimulationError(f"state measurement is not finite: {x!r}")
        r = self.prefilter * reference
        terms = self.terms
        terms.ff, terms.sf = r, -kx
        u = r - kx
        kp, kd1, kd2 = self.kp, self.kd1, self.kd2
        if kp:
            terms.p = p = kp * (r - y)
            u += p
        if kd1 or kd2:
            dy = self._d1.update(y, dt)
            d1 = kd1 * dy
            u -= d1
            if kd2:
                d2 = kd2 * self._d2.update(dy, dt)
                u -= d2
                terms.d = -d1 - d2
            else:
                terms.d = -d1
        return u

    def _feedback(self, x: Sequence[float]) -> float:
        """``K·x`` of a state of another size than 2 (the 3-state paper axes' unrolled), or the
        error of a state of the wrong size."""
        k = self.k
        n = len(k)
        if len(x) != n:
            raise SimulationError(f"{self.law.label} needs a state of {n} values, got {len(x)}")
        if n == 3:
            return k[0] * x[0] + k[1] * x[1] + k[2] * x[2]
        kx = 0.0
        for ki, xi in zip(k, x, strict=True):
            kx += ki * xi
        return kx

    def dc_form(self) -> tuple[float, float, tuple[float, ...]]:
        """At steady state ``u = (1 + Kp)·r − Kp·y − K·x``."""
        return 1.0 + self.kp, self.kp, self.k

    def linear_terms(self) -> LinearTerms:
        """``u = −Kp·y − K·x − Kd1·ẏ_f − Kd2·ÿ_f`` (reference 0)."""
        return LinearTerms(self.kp, self.k, 0.0, self.kd1, self.kd2, self._d1.cutoff_radps)


class LQR(_LQRCascade):
    """LQR state feedback, eq 53–57 (Table 4), with the setpoint fed to the input.

    ``u = F·r − K·x``; K comes from :func:`fcu.design.lqr_gain` on the design model.
    """

    law = Law.LQR
    PARAM_PREFIX: ClassVar[str] = "LQR"
    GAINS: ClassVar[tuple[Gain, ...]] = _lqr_weights(inner=False)

    def __init__(self, *, k: Sequence[float], prefilter: float = 1.0) -> None:
        super().__init__(k=k, prefilter=prefilter)


class PLQR(_LQRCascade):
    """P-LQR, §3.4 (Table 5): ``u = F·r − K·x + Kp·(F·r − y)``."""

    law = Law.P_LQR
    PARAM_PREFIX: ClassVar[str] = "PLQR"
    GAINS: ClassVar[tuple[Gain, ...]] = (_KP, *_lqr_weights(inner=True))

    def __init__(self, *, k: Sequence[float], kp: float, prefilter: float = 1.0) -> None:
        super().__init__(k=k, kp=kp, prefilter=prefilter)


class PDLQR(_LQRCascade):
    """PD-LQR, §3.5 (Table 6): ``u = F·r − K·x + Kp·(F·r − y) − Kd·ẏ_f``."""

    law = Law.PD_LQR
    PARAM_PREFIX: ClassVar[str] = "PDLQR"
    GAINS: ClassVar[tuple[Gain, ...]] = (_KP, _KD, _FILTER, *_lqr_weights(inner=True))

    def __init__(self, *, k: Sequence[float], kp: float, kd: float,
                 deriv_filter_radps: float | None = None, prefilter: float = 1.0) -> None:
        super().__init__(k=k, kp=kp, kd1=kd, deriv_filter_radps=deriv_filter_radps, prefilter=prefilter)


class PD2LQR(_LQRCascade):
    """PD2-LQR, §3.6 (Table 7), the paper's proposed law.

    ``u = F·r − K·x + Kp·(F·r − y) − Kd1·ẏ_f − Kd2·ÿ_f``: the outer proportional +
    first-derivative + second-derivative loop on the output closes around the inner
    LQR loop.
    """

    law = Law.PD2_LQR
    PARAM_PREFIX: ClassVar[str] = "PD2"
    GAINS: ClassVar[tuple[Gain, ...]] = (
        _KP,
        Gain("Kd1", "kd1", "D1", GainKind.GAIN,
             "first-derivative gain Kd1 on the measurement, u per {u}/s", order=1, tuning=Tuning.LINEAR),
        Gain("Kd2", "kd2", "D2", GainKind.GAIN,
             "second-derivative gain Kd2 on the measurement, u per {u}/s^2", order=2, tuning=Tuning.LINEAR),
        _FILTER,
        *_lqr_weights(inner=True),
    )

    def __init__(self, *, k: Sequence[float], kp: float, kd1: float, kd2: float,
                 deriv_filter_radps: float | None = None, prefilter: float = 1.0) -> None:
        super().__init__(k=k, kp=kp, kd1=kd1, kd2=kd2, deriv_filter_radps=deriv_filter_radps,
                         prefilter=prefilter)


#: Each law's class, for its schema and its constructor.
_CLASSES: Mapping[Law, type[PID] | type[PD] | type[_LQRCascade]] = MappingProxyType(
    {cls.law: cls for cls in (PID, PD, LQR, PLQR, PDLQR, PD2LQR)})


def make_law(law: Law, gains: Mapping[str, Any], k: Sequence[float] = ()) -> ControlLaw:
    """Construct ``law`` from its schema's values.

    Parameters
    ----------
    law : Law
        Which law.
    gains : mapping of str to value
        By :attr:`Gain.key`; the ``GAIN``, ``FILTER`` and ``LIMIT`` entries of the
        law's schema are passed to its constructor by :attr:`Gain.name` (the LQR
        weights are not: they enter through ``k``).
    k : sequence of float
        The LQR gain K (laws with an inner LQR loop only).
    """
    kwargs: dict[str, Any] = {g.name: gains[g.key] for g in law.gains
                              if g.kind in (GainKind.GAIN, GainKind.FILTER, GainKind.LIMIT)}
    if law.uses_lqr:
        kwargs["k"] = k
    built: ControlLaw = _CLASSES[law](**kwargs)
    return built
