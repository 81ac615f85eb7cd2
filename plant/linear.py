"""The paper's linear SISO plants (eq 44–47) and their exact zero-order-hold stepping.

Each axis is realised in MATLAB ``tf2ss`` controllable canonical form, the realisation
on which the paper's LQR gains (Table 4) were designed: with a monic denominator
``s^n + a1 s^(n-1) + … + an``,

    A = [[-a1, -a2, …, -an], [1, 0, …, 0], …, [0, …, 1, 0]],  B = [1, 0, …, 0]^T,
    C = numerator coefficients right-aligned to length n,      D = 0,

so state ``x[0]`` is the highest derivative of the internal variable and the output
``y = C x`` is the angle (rad) or the altitude z (m, up). Stepping is exact for a
piecewise-constant input: ``x[k+1] = Ad x[k] + Bd u[k]`` with ``[Ad Bd] = expm([[A B],
[0 0]] dt)`` (not Euler), so a ZOH-stepped plant equals its continuous response at the
sample instants.

A plant may be flown perturbed (robustness studies): its input gain scaled
(``x' = A x + B·g·u``) and a first-order motor lag ``v' = (u − v)/τ`` in series with
its input (:class:`LaggedAxis`, the augmented system stepped exactly by ZOH too). The
laws still read the plant's own state x, not the motor's.

Axis order everywhere is :data:`plant.axes.AXES` (roll, pitch, yaw, z).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from plant.axes import AXES
from plant.config import as_float_list, get_mapping, load_package_yaml
from plant.errors import ConfigError, SimulationError


def tf2ss_ccf(num: Sequence[float], den: Sequence[float]) -> tuple[np.ndarray, ...]:
    """Controllable canonical realisation of ``num/den``, as MATLAB ``tf2ss`` returns it.

    Parameters
    ----------
    num, den : sequence of float
        Polynomial coefficients, highest power of s first. ``den`` need not be monic;
        the transfer function must be strictly proper (``len(num) < len(den)``).

    Returns
    -------
    A, B, C, D : ndarray
        Shapes ``(n, n)``, ``(n, 1)``, ``(1, n)``, ``(1, 1)``.

    Examples
    --------
    >>> A, B, C, D = tf2ss_ccf([1.63], [1, 5, 0])
    >>> A.tolist(), B.ravel().tolist(), C.ravel().tolist()
    ([[-5.0, -0.0], [1.0, 0.0]], [1.0, 0.0], [0.0, 1.63])
    """
    den_a = np.asarray(den, dtype=float)
    num_a = np.trim_zeros(np.asarray(num, dtype=float), "f")
    if den_a.ndim != 1 or den_a.size < 2 or den_a[0] == 0.0:
        raise ConfigError(f"denominator {list(den)} must have degree >= 1 and a nonzero leading term")
    if num_a.size >= den_a.size:
        raise ConfigError(f"transfer function {list(num)}/{list(den)} is not strictly proper")
    n = den_a.size - 1
    den_a = den_a / den_a[0]
    num_a = num_a / float(np.asarray(den, dtype=float)[0])
    a = np.zeros((n, n))
    a[0, :] = -den_a[1:]
    a[1:, :-1] = np.eye(n - 1)
    b = np.zeros((n, 1))
    b[0, 0] = 1.0
    c = np.zeros((1, n))
    if num_a.size:
        c[0, n - num_a.size:] = num_a
    return a, b, c, np.zeros((1, 1))


def zoh_discretize(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Ad, Bd)`` of ``dx/dt = A x + B u`` over ``dt`` s."""
    if not (np.isfinite(dt) and dt > 0.0):
        raise ConfigError(f"time step must be a positive finite number of seconds, got {dt!r}")
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    phi = scipy.linalg.expm(block * dt)
    return phi[:n, :n].copy(), phi[:n, n:].copy()


@dataclass(frozen=True)
class AxisPlant:
    """One paper plant (eq 44–47) in controllable canonical form.

    Attributes
    ----------
    name : str
        ``roll``, ``pitch``, ``yaw`` or ``z``.
    num, den : tuple of float
        The transfer function, highest power of s first. Input: the axis control input
        ``u`` (the paper's u2, u3, u4, u1); output: angle in rad or altitude in m (up).
    a, b, c : ndarray
        The continuous realisation (see the module docstring).
    """

    name: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    a: np.ndarray = field(repr=False)
    b: np.ndarray = field(repr=False)
    c: np.ndarray = field(repr=False)

    @classmethod
    def from_tf(cls, name: str, num: Sequence[float], den: Sequence[float]) -> AxisPlant:
        """Build the plant from its transfer function coefficients."""
        a, b, c, _ = tf2ss_ccf(num, den)
        return cls(name, tuple(float(v) for v in num), tuple(float(v) for v in den), a, b, c)

    @property
    def order(self) -> int:
        """Number of states."""
        return int(self.a.shape[0])

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Ad, Bd)`` for ZOH stepping with period ``dt`` s."""
        return zoh_discretize(self.a, self.b, dt)


def paper_plants(data: Mapping[str, Any] | None = None) -> dict[str, AxisPlant]:
    """The four plants of eq 44–47, read from the packaged ``paper_data.yaml``.

    Parameters
    ----------
    data : mapping, optional
        A mapping with a ``plants`` section in the ``paper_data.yaml`` schema; the
        packaged copy of the paper's numbers when omitted.
    """
    if data is None:
        data = load_package_yaml("plant", "paper_data.yaml")
    section = get_mapping(data, "plants", "paper_data")
    out: dict[str, AxisPlant] = {}
    for axis in AXES:
        entry = get_mapping(section, axis, "plants")
        num = as_float_list(entry.get("num"), f"plants.{axis}.num")
        den = as_float_list(entry.get("den"), f"plants.{axis}.den")
        out[axis] = AxisPlant.from_tf(axis, num, den)
    return out


class DiscreteAxis:
    """One axis plant stepped exactly by ZOH with period ``dt``; the state is a tuple.

    Pure-Python arithmetic on tuples: for the 2–3 states of the paper's plants this is
    several times faster than NumPy's per-call overhead, which matters in a 1 kHz loop
    and when the tools simulate 24 closed loops.

    Parameters
    ----------
    plant : AxisPlant
        The continuous plant.
    dt : float
        Step period in s.
    input_gain : float
        Factor g on the input matrix (``x' = A x + B·g·u``; > 0, 1 = the plant as given).
    """

    __slots__ = ("_ad", "_bd", "_c", "_ca", "_cb", "_k", "_u", "dt", "n", "plant", "x", "y")

    def __init__(self, plant: AxisPlant, dt: float, *, input_gain: float = 1.0) -> None:
        _check_input_gain(input_gain)
        self.plant = plant
        self._realise(plant.a, plant.b if input_gain == 1.0 else plant.b * input_gain, plant.c, dt)

    def _realise(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float) -> None:
        """Step the realisation ``(a, b, c)`` from now on (state zeroed)."""
        ad, bd = zoh_discretize(a, b, dt)
        self.dt = float(dt)
        self.n = int(a.shape[0])
        self._ad = tuple(tuple(float(v) for v in row) for row in ad)
        self._bd = tuple(float(v) for v in bd[:, 0])
        self._c = tuple(float(v) for v in c[0])
        self._ca = tuple(float(v) for v in (c @ a)[0])
        self._cb = float((c @ b)[0, 0])
        # Every coefficient of one step in one flat tuple, row by row (Ad row, then its Bd
        # entry), then C: a single unpack in :meth:`step` instead of an index per number.
        self._k = (*(v for row, b_i in zip(self._ad, self._bd, strict=True) for v in (*row, b_i)),
                   *self._c)
        #: Canonical state (see the module docstring), as a tuple of floats.
        self.x: tuple[float, ...] = (0.0,) * self.n
        #: Output ``C x``: angle in rad or altitude in m (a plain attribute, not a property:
        #: the laws read it every tick; like ``x``, set only by :meth:`step` and :meth:`reset`).
        self.y = 0.0
        self._u = 0.0

    def output_rate(self, u: float) -> float:
        """Output rate ``ẏ = C A x + C B u`` (unit/s) for the input ``u`` held now."""
        ca, x = self._ca, self.x
        if self.n == 3:  # unrolled for the paper's plants, as in :meth:`step`
            return ca[0] * x[0] + ca[1] * x[1] + ca[2] * x[2] + self._cb * u
        if self.n == 2:
            return ca[0] * x[0] + ca[1] * x[1] + self._cb * u
        return sum(c * xi for c, xi in zip(ca, x, strict=True)) + self._cb * u

    @property
    def rate(self) -> float:
        """Output rate ẏ now (unit/s), with the input of the last :meth:`step` still held
        (the left limit; the paper plants have relative degree ≥ 2, so C B = 0 and the
        input does not enter)."""
        return self.output_rate(self._u)

    def reset(self, x: Sequence[float] | None = None) -> None:
        """Set the state (zeros when omitted)."""
        self._u = 0.0
        if x is None:
            self.x = (0.0,) * self.n
            self.y = 0.0
            return
        vals = tuple(float(v) for v in x)
        if len(vals) != self.n or not all(np.isfinite(vals)):
            raise SimulationError(f"{self.plant.name} state must be {self.n} finite numbers, got {x!r}")
        self.x = vals
        self.y = sum(c * xi for c, xi in zip(self._c, vals, strict=True))

    def step(self, u: float) -> float:
        """Advance one period with input ``u`` held constant; return the new output."""
        if not math.isfinite(u):
            raise SimulationError(f"{self.plant.name} plant input is not finite: {u!r}")
        self._u = u
        x = self.x
        n = self.n
        # Unrolled for the paper's 2- and 3-state plants: this is the loop's hot path.
        if n == 3:
            x0, x1, x2 = x
            a00, a01, a02, b0, a10, a11, a12, b1, a20, a21, a22, b2, c0, c1, c2 = self._k
            n0 = a00 * x0 + a01 * x1 + a02 * x2 + b0 * u
            n1 = a10 * x0 + a11 * x1 + a12 * x2 + b1 * u
            n2 = a20 * x0 + a21 * x1 + a22 * x2 + b2 * u
            self.x = (n0, n1, n2)
            self.y = y = c0 * n0 + c1 * n1 + c2 * n2
            return y
        if n == 2:
            x0, x1 = x
            a00, a01, b0, a10, a11, b1, c0, c1 = self._k
            n0 = a00 * x0 + a01 * x1 + b0 * u
            n1 = a10 * x0 + a11 * x1 + b1 * u
            self.x = (n0, n1)
            self.y = y = c0 * n0 + c1 * n1
            return y
        ad, bd, c = self._ad, self._bd, self._c
        self.x = tuple(
            sum(a * xi for a, xi in zip(row, x, strict=True)) + b * u
            for row, b in zip(ad, bd, strict=True)
        )
        self.y = sum(ci * xi for ci, xi in zip(c, self.x, strict=True))
        return self.y


def _check_input_gain(g: float) -> None:
    if not (math.isfinite(g) and g > 0.0):
        raise ConfigError(f"input gain must be a positive finite number, got {g!r}")


class LaggedAxis:
    """One axis plant behind a first-order motor lag, the pair stepped exactly by ZOH.

    The system flown is ``x' = A x + B·g·v``, ``y = C x`` with the motor
    ``v' = (u − v)/τ``: the augmented state ``(x, v)`` is stepped like a
    :class:`DiscreteAxis` (same arithmetic), with ``u`` held over each period. As a
    measurement it offers the plant's own output ``y``, state ``x`` (without ``v``: the
    motor is not measured) and rate ``ẏ``.

    Parameters
    ----------
    plant : AxisPlant
        The continuous plant.
    dt : float
        Step period in s.
    motor_lag_s : float
        Motor time constant τ in s (> 0).
    input_gain : float
        Factor g on the plant's input matrix (> 0).
    """

    __slots__ = ("_aug", "_n", "motor_lag_s", "plant")

    def __init__(self, plant: AxisPlant, dt: float, motor_lag_s: float, *, input_gain: float = 1.0) -> None:
        _check_input_gain(input_gain)
        if not (math.isfinite(motor_lag_s) and motor_lag_s > 0.0):
            raise ConfigError(f"motor lag must be a positive finite number of seconds, got {motor_lag_s!r}")
        n = plant.order
        a = np.zeros((n + 1, n + 1))
        a[:n, :n] = plant.a
        a[:n, n:] = plant.b * input_gain
        a[n, n] = -1.0 / motor_lag_s
        b = np.zeros((n + 1, 1))
        b[n, 0] = 1.0 / motor_lag_s
        c = np.hstack([plant.c, np.zeros((1, 1))])
        self.plant = plant
        self.motor_lag_s = float(motor_lag_s)
        self._n = n
        self._aug = DiscreteAxis(plant, dt)
        self._aug._realise(a, b, c, dt)

    @property
    def dt(self) -> float:
        """Step period, s."""
        return self._aug.dt

    @property
    def y(self) -> float:
        """Output ``C x``: angle in rad or altitude in m."""
        return self._aug.y

    @property
    def x(self) -> tuple[float, ...]:
        """The plant's canonical state (the motor's state left out)."""
        return self._aug.x[:self._n]

    @property
    def rate(self) -> float:
        """Output rate ẏ now, unit/s (the motor's output enters through B·g)."""
        return self._aug.rate

    def output_rate(self, u: float) -> float:
        """Output rate ẏ (unit/s); the command ``u`` reaches the plant only through the
        motor, so it does not enter directly."""
        return self._aug.output_rate(u)

    def reset(self, x: Sequence[float] | None = None) -> None:
        """Set the plant state (zeros when omitted); the motor starts at rest (v = 0)."""
        self._aug.reset(None if x is None else (*x, 0.0))

    def step(self, u: float) -> float:
        """Advance one period with the command ``u`` held constant; return the new output."""
        return self._aug.step(u)


def discrete_axis(plant: AxisPlant, dt: float, *, input_gain: float = 1.0,
                  motor_lag_s: float = 0.0) -> DiscreteAxis | LaggedAxis:
    """``plant`` stepped by ZOH at period ``dt`` s, optionally perturbed.

    ``input_gain`` scales its input matrix (> 0); ``motor_lag_s`` > 0 puts a motor lag of
    that time constant (s) in series with its input (:class:`LaggedAxis`); 0 = ideal motor.
    """
    if motor_lag_s == 0.0:
        return DiscreteAxis(plant, dt, input_gain=input_gain)
    return LaggedAxis(plant, dt, motor_lag_s, input_gain=input_gain)


class LinearPlant:
    """Paper plants flown together, each stepped exactly by ZOH and independent of the others.

    Parameters
    ----------
    plants : mapping of axis name to AxisPlant
        Usually :func:`paper_plants`, or some of its axes (a single-axis flight).
    dt : float
        Step period in s (the firmware loop period).
    input_gain : mapping of axis name to float, optional
        Factor on each axis's input matrix (axes not given: 1).
    motor_lag_s : float
        Time constant (s) of a motor lag in series with every axis's input; 0 = none.

    Inputs are always four numbers in :data:`AXES` order; those of axes not flown are
    ignored. Outputs are those of the flown axes, in :data:`AXES` order.
    """

    def __init__(self, plants: Mapping[str, AxisPlant], dt: float, *,
                 input_gain: Mapping[str, float] | None = None, motor_lag_s: float = 0.0) -> None:
        unknown = sorted(str(a) for a in plants if a not in AXES)
        if unknown or not plants:
            raise ConfigError(f"linear plant axes must be some of {AXES}, got {sorted(map(str, plants))}")
        gains = {} if input_gain is None else input_gain
        if any(a not in plants for a in gains):
            raise ConfigError(f"input gain given for an axis not flown: {sorted(map(str, gains))}")
        if not (math.isfinite(motor_lag_s) and motor_lag_s >= 0.0):
            raise ConfigError(f"motor lag must be >= 0 s, got {motor_lag_s!r}")
        self.dt = float(dt)
        self.axes: dict[str, DiscreteAxis | LaggedAxis] = {
            axis: discrete_axis(plants[axis], dt, input_gain=gains.get(axis, 1.0), motor_lag_s=motor_lag_s)
            for axis in AXES if axis in plants}
        self._ordered = tuple(self.axes.values())
        #: (index in the input, axis) of each flown axis.
        self._inputs = tuple((AXES.index(axis), ax) for axis, ax in self.axes.items())
        self._full = len(self._ordered) == len(AXES)

    def outputs(self) -> tuple[float, ...]:
        """Outputs of the flown axes in :data:`AXES` order: roll, pitch, yaw in rad, z in m."""
        return tuple(ax.y for ax in self._ordered)

    def reset(self) -> None:
        """Zero every axis state."""
        for ax in self._ordered:
            ax.reset()

    def step(self, u: Sequence[float]) -> tuple[float, ...]:
        """Advance one period with the inputs ``u`` (roll, pitch, yaw, z) held constant.

        Returns the new outputs of the flown axes. Raises :class:`SimulationError` on a
        non-finite input (no axis is advanced then).
        """
        # A sum is finite exactly when every term is (short of overflow): one check.
        if len(u) != len(AXES) or not math.isfinite(sum(u)):
            raise SimulationError(f"plant input must be {len(AXES)} finite numbers, got {u!r}")
        if self._full:
            roll, pitch, yaw, z = self._ordered  # unrolled: the loop's hot path
            return (roll.step(float(u[0])), pitch.step(float(u[1])), yaw.step(float(u[2])),
                    z.step(float(u[3])))
        return tuple(ax.step(float(u[i])) for i, ax in self._inputs)
