"""Failure injection (PX4's ``MAV_CMD_INJECT_FAILURE``): the faults in force and what they do.

One place for the fault state: :class:`FaultInjector` holds the active faults and
applies them; the emulator (:mod:`fcu.emulator`, through the firmware that owns its
injector) and the offline rig (:func:`fcu.rig.fly`) call the same methods at the same
points of a tick, so a flight with faults is the same in both, bit for bit:

* :meth:`FaultInjector.sensors` on each tick's measurements, after ``SIM_NOISE_*`` and
  before the laws (the sensor faults);
* :meth:`FaultInjector.position` on the position the outer loop reads (GPS);
* :meth:`FaultInjector.motors` on the rotor-speed commands, after the mixer;
* :meth:`FaultInjector.link_down`, asked by the MAVLink bridge (the link fault).

Units and types are MAVLink's ``FAILURE_UNIT`` and ``FAILURE_TYPE`` (values and PX4's
``failure`` command names: ``gyro``, ``accel``, ``mag``, ``baro``, ``gps``, ``motor``,
``mavlink_signal``; ``ok``, ``off``, ``stuck``, ``garbage``, ``wrong``, ``slow``,
``delayed``, ``intermittent``). What each does here (``docs/faults.md`` has the table
and what PX4's simulators implement of it):

* sensors: gyro, the three rates; accel, roll and pitch (the tilt an accelerometer
  gives); mag, yaw; baro, altitude z; gps, position x, y and velocity vx, vy;
* ``off``: the reading keeps its last value and the firmware knows it is gone (its failsafe);
* ``stuck``: the reading keeps its last value; the firmware is not told;
* ``garbage``: uniform random values over the sensor's range (:data:`GARBAGE_RANGE`);
* ``wrong``: plausible but wrong, a constant offset (:data:`WRONG_OFFSET`);
* ``slow``: new values only every :data:`SLOW_PERIOD_S`, held in between;
* ``delayed``: the values of :data:`DELAY_S` ago;
* ``intermittent``: each :data:`INTERMITTENT_PERIOD_S` window is lost (value held) with
  probability :data:`INTERMITTENT_DROP`;
* a motor: ``off`` stops the rotor; ``stuck``, it keeps the speed it had; ``garbage``,
  random speeds in [0, ``omega_max``]; ``wrong``, a partial loss of thrust: the rotor gives
  the fraction ``thrust`` of its thrust (speed × √thrust: thrust ∝ Ω²); ``slow`` and
  ``delayed`` as above on its command; ``intermittent``, it cuts out in lost windows;
* the link: ``off``, nothing in, nothing out; ``intermittent``, lost windows as above; other
  types refused.

With the estimator (``SIM_ESTIMATOR`` 1) the sensor faults act instead on the instruments'
samples, before the estimator reads them (:meth:`FaultInjector.raw`, :attr:`FaultInjector.raw_mode`).

A fault acts from the first tick at or after it is injected and lasts until an ``ok`` of
its unit (and instance). ``instance`` is PX4's param3: 0 all, else 1-based (motors 1..4;
one of every sensor here, so 0 or 1). The random values (garbage, intermittent) come from
generators of their own: seeded by the injector's seed, the unit, the instance and the
number of the injection, so the same scenario and seed give the same values whatever else
draws random numbers; the intermittent windows are a pure function of the window's index.

A scenario (:func:`load_scenario`) is a YAML list of faults at simulated times::

    faults:
      - {at: 2.0, unit: motor, type: wrong, instance: 1, thrust: 0.7}
      - {at: 5.0, unit: gps, type: off}
      - {at: 8.0, unit: gps, type: ok}

Pure logic with an explicit clock (no wall time); the random values are the standard
library's (:class:`random.Random`).
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from enum import IntEnum
from pathlib import Path
from typing import Any, Protocol

from fcu.control import Actuation
from fcu.laws import AxisMeasurement, Measurement
from plant.axes import AXES
from plant.config import load_yaml
from plant.errors import ConfigError
from plant.state import QuadState

_ROLL, _PITCH, _YAW, _Z = AXES


class RawLike(Protocol):
    """The instruments' samples of one tick (:class:`plant.imu.RawSample`), altered in place."""

    gyro: list[float]
    accel: list[float]
    baro_m: float
    gps_pos: list[float]
    gps_vel: list[float]
    heading_rad: float
    baro_new: bool
    gps_new: bool
    mag_new: bool


class FailureUnit(IntEnum):
    """MAVLink's ``FAILURE_UNIT`` (the values of ``MAV_CMD_INJECT_FAILURE`` param1)."""

    GYRO = 0
    ACCEL = 1
    MAG = 2
    BARO = 3
    GPS = 4
    OPTICAL_FLOW = 5
    VIO = 6
    DISTANCE_SENSOR = 7
    AIRSPEED = 8
    BATTERY = 100
    MOTOR = 101
    SERVO = 102
    AVOIDANCE = 103
    RC_SIGNAL = 104
    MAVLINK_SIGNAL = 105

    @property
    def label(self) -> str:
        """PX4's ``failure`` command name (``gps``, ``mavlink_signal``)."""
        return self.name.lower()


class FailureType(IntEnum):
    """MAVLink's ``FAILURE_TYPE`` (param2)."""

    OK = 0
    OFF = 1
    STUCK = 2
    GARBAGE = 3
    WRONG = 4
    SLOW = 5
    DELAYED = 6
    INTERMITTENT = 7

    @property
    def label(self) -> str:
        """PX4's ``failure`` command name (``off``, ``intermittent``)."""
        return self.name.lower()


#: The units implemented here (the others are refused as unsupported).
SENSOR_UNITS = (FailureUnit.GYRO, FailureUnit.ACCEL, FailureUnit.MAG, FailureUnit.BARO)
IMPLEMENTED_UNITS = frozenset({*SENSOR_UNITS, FailureUnit.GPS, FailureUnit.MOTOR, FailureUnit.MAVLINK_SIGNAL})
#: The units of the loop record's ``failures`` flags (:mod:`fcu.recorder`): bit k is set while
#: ``RECORDED_UNITS[k]`` has a fault in force (any instance).
RECORDED_UNITS = (*SENSOR_UNITS, FailureUnit.GPS, FailureUnit.MOTOR, FailureUnit.MAVLINK_SIGNAL)
#: The link fault's types (a link is up or down).
LINK_TYPES = frozenset({FailureType.OK, FailureType.OFF, FailureType.INTERMITTENT})
#: Motors of the quadcopter (instances 1..4).
MOTORS = 4
#: ``slow``: a new value this often (s).
SLOW_PERIOD_S = 0.1
#: ``delayed``: the values of this long ago (s).
DELAY_S = 0.1
#: ``intermittent``: windows of this length (s), each lost with this probability.
INTERMITTENT_PERIOD_S = 0.1
INTERMITTENT_DROP = 0.5
#: ``wrong``: the offset added to each value of a sensor (rad/s, rad, m, m/s).
WRONG_OFFSET: Mapping[FailureUnit, tuple[float, ...]] = {
    FailureUnit.GYRO: (0.1, 0.1, 0.1),
    FailureUnit.ACCEL: (0.1, 0.1),
    FailureUnit.MAG: (0.5,),
    FailureUnit.BARO: (5.0,),
    FailureUnit.GPS: (10.0, 0.0, 0.0, 0.0),
}
#: ``garbage``: each value uniform in ±this (a gyro's 2000 deg/s full scale, rad, m, m/s).
GARBAGE_RANGE: Mapping[FailureUnit, tuple[float, ...]] = {
    FailureUnit.GYRO: (34.9, 34.9, 34.9),
    FailureUnit.ACCEL: (math.pi / 2, math.pi / 2),
    FailureUnit.MAG: (math.pi,),
    FailureUnit.BARO: (100.0,),
    FailureUnit.GPS: (100.0, 100.0, 10.0, 10.0),
}
#: The same on the instruments' raw samples (``SIM_ESTIMATOR`` 1, :meth:`FaultInjector.raw`): the
#: gyro's rates (rad/s), the accelerometer's specific force (m/s², ±16 g full scale), the
#: heading (rad), the barometric altitude (m), GPS x, y (m) and velocity (m/s).
RAW_WRONG_OFFSET: Mapping[FailureUnit, tuple[float, ...]] = {
    FailureUnit.GYRO: (0.1, 0.1, 0.1),
    FailureUnit.ACCEL: (1.0, 1.0, 0.0),
    FailureUnit.MAG: (0.5,),
    FailureUnit.BARO: (5.0,),
    FailureUnit.GPS: (10.0, 0.0, 0.0, 0.0, 0.0),
}
RAW_GARBAGE_RANGE: Mapping[FailureUnit, tuple[float, ...]] = {
    FailureUnit.GYRO: (34.9, 34.9, 34.9),
    FailureUnit.ACCEL: (156.9, 156.9, 156.9),
    FailureUnit.MAG: (math.pi,),
    FailureUnit.BARO: (100.0,),
    FailureUnit.GPS: (100.0, 100.0, 10.0, 10.0, 10.0),
}
#: A motor's ``wrong`` failure without a thrust of its own: the thrust fraction left.
DEFAULT_WRONG_THRUST = 0.5
#: A scheduled time counts as reached this much early (k·dt rounding).
_EPS = 1e-9


@dataclass(frozen=True)
class Fault:
    """One injection (``MAV_CMD_INJECT_FAILURE``'s params 1–3, and a motor's thrust).

    Attributes
    ----------
    unit : FailureUnit
    type : FailureType
    instance : int
        0 all, else 1-based (motor 1..4).
    thrust : float or None
        A motor's ``wrong``: the fraction of its thrust it still gives (0..1); None: the
        injector's default.
    """

    unit: FailureUnit
    type: FailureType
    instance: int = 0
    thrust: float | None = None

    @property
    def text(self) -> str:
        """``"motor 1 wrong (thrust 0.7)"``, ``"gps off"``."""
        inst = f" {self.instance}" if self.instance else ""
        extra = f" (thrust {self.thrust:g})" if self.thrust is not None else ""
        return f"{self.unit.label}{inst} {self.type.label}{extra}"


@dataclass(frozen=True)
class ScheduledFault:
    """A fault of a scenario: injected at the first tick at or after ``t_s`` (simulated s)."""

    t_s: float
    fault: Fault


def unsupported(fault: Fault, *, motors: bool = True, position: bool = True) -> str:
    """Why ``fault`` cannot be injected here (``""``: it can).

    ``motors``: the vehicle has rotors (the nonlinear plant; the paper plants take axis
    inputs, no motors); ``position``: the firmware flies a position (GPS) loop.
    """
    unit, ftype, inst = fault.unit, fault.type, fault.instance
    if unit not in IMPLEMENTED_UNITS:
        return f"unit {unit.label} is not simulated"
    if unit is FailureUnit.MOTOR:
        if not motors:
            return "the plant has no motors (its inputs are the axis commands)"
        if not 0 <= inst <= MOTORS:
            return f"motor {inst}: the vehicle has motors 1..{MOTORS} (0 = all)"
        if fault.thrust is not None and not (ftype is FailureType.WRONG and 0.0 <= fault.thrust <= 1.0):
            return "a thrust is a motor's 'wrong' failure, a fraction in [0, 1]"
        return ""
    if fault.thrust is not None:
        return "only a motor's 'wrong' failure has a thrust"
    if unit is FailureUnit.GPS and not position:
        return "the plant has no position (attitude and altitude only)"
    if unit is FailureUnit.MAVLINK_SIGNAL:
        if ftype not in LINK_TYPES:
            return f"the link is up or down: {ftype.label} is not simulated (ok, off, intermittent)"
        return "" if inst == 0 else "the link fault acts on every link (instance 0)"
    return "" if inst in (0, 1) else f"{unit.label} {inst}: the vehicle has one (instance 0 or 1)"


def _window_lost(seed_text: str, window: int) -> bool:
    """Whether intermittent window ``window`` of a channel is lost (a pure function)."""
    return random.Random(f"{seed_text}:w{window}").random() < INTERMITTENT_DROP


class _Channel:
    """One active fault on one vector of values (a sensor's, or one motor's command)."""

    __slots__ = ("delayed", "held", "held_s", "lost", "rng", "seed_text", "start_s", "type", "window")

    def __init__(self, ftype: FailureType, start_s: float, seed_text: str) -> None:
        self.type = ftype
        self.start_s = start_s
        self.seed_text = seed_text
        self.rng = random.Random(seed_text)
        self.held: tuple[float, ...] | None = None
        self.held_s = start_s
        self.delayed: deque[tuple[float, tuple[float, ...]]] = deque()
        self.window = -1
        self.lost = False

    def value(self, v: tuple[float, ...], t_s: float, span: Sequence[tuple[float, float]],
              offset: Sequence[float]) -> tuple[float, ...]:
        """The faulty reading of the true ``v`` at ``t_s``; ``span``: garbage's (low, high) per
        value; ``offset``: wrong's offsets."""
        ftype = self.type
        if self.held is None:  # the first sample under the fault: the last good one
            self.held, self.held_s = v, t_s
        if ftype is FailureType.OFF or ftype is FailureType.STUCK:
            return self.held
        if ftype is FailureType.WRONG:
            return tuple(a + b for a, b in zip(v, offset, strict=True))
        if ftype is FailureType.GARBAGE:
            uniform = self.rng.uniform
            return tuple(uniform(lo, hi) for lo, hi in span)
        if ftype is FailureType.SLOW:
            if t_s - self.held_s >= SLOW_PERIOD_S - _EPS:
                self.held, self.held_s = v, t_s
            return self.held
        if ftype is FailureType.DELAYED:
            past = self.delayed
            past.append((t_s, v))
            while len(past) > 1 and past[1][0] <= t_s - DELAY_S + _EPS:
                past.popleft()
            return past[0][1]
        # INTERMITTENT
        if not self.lost_at(t_s):
            self.held = v
        return self.held

    def lost_at(self, t_s: float) -> bool:
        """Intermittent: whether the window holding ``t_s`` is lost."""
        w = math.floor((t_s - self.start_s) / INTERMITTENT_PERIOD_S + _EPS)
        if w != self.window:
            self.window = w
            self.lost = _window_lost(self.seed_text, w)
        return self.lost


class FaultInjector:
    """The faults in force and their effects (see the module docstring).

    Parameters
    ----------
    seed : int
        Seed of the random values (garbage, intermittent), >= 0.
    scenario : sequence of ScheduledFault
        Faults injected at given simulated times (:meth:`advance`).
    state_is_output_and_rate : bool
        The laws' state ``x`` is ``(y, ẏ)`` (the nonlinear plant) and carries the faulty
        values; False: the paper plants' canonical state, which no sensor gives, stays exact.
    omega_max_radps : float
        The rotors' top speed (garbage motor commands are drawn in [0, it]), rad/s.

    Attributes
    ----------
    next_s : float
        The loop calls :meth:`advance` / applies the faults from this simulated time on:
        -inf while a fault is active, else the next scenario time (inf: none).
    sensing, motor_faults : bool
        A sensor fault (gyro, accel, mag, baro) / a motor fault is active.
    gps, link : bool
        A GPS fault / a link fault is active.
    lost : frozenset of FailureUnit
        The units that are ``off`` (the firmware's failsafes read it).
    raw_mode : bool
        The sensor faults act on the instruments' raw samples (:meth:`raw`, with
        ``SIM_ESTIMATOR`` 1: the estimator reads them), so :meth:`sensors` and
        :meth:`position` pass their input through.
    """

    def __init__(self, seed: int = 0, scenario: Sequence[ScheduledFault] = (), *,
                 state_is_output_and_rate: bool = True, omega_max_radps: float = 0.0) -> None:
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError(f"seed must be a non-negative integer, got {seed!r}")
        self.seed = seed
        self.state_from_output = state_is_output_and_rate
        self.omega_max_radps = float(omega_max_radps)
        self._scenario = deque(sorted(scenario, key=lambda s: s.t_s))
        self._channels: dict[tuple[FailureUnit, int], _Channel] = {}
        self._injections = 0
        self._thrust_of: dict[int, float] = {}  # motor index (0-based) -> thrust fraction of 'wrong'
        self.raw_mode = False
        self._refresh()

    def _refresh(self) -> None:
        ch = self._channels
        self.sensing = any(u in SENSOR_UNITS for u, _ in ch)
        self.motor_faults = any(u is FailureUnit.MOTOR for u, _ in ch)
        self.gps = (FailureUnit.GPS, 1) in ch
        self.link = (FailureUnit.MAVLINK_SIGNAL, 0) in ch
        self.lost = frozenset(u for (u, _), c in ch.items() if c.type is FailureType.OFF)
        units = {u for u, _ in ch}
        self.units_mask = sum(1 << k for k, u in enumerate(RECORDED_UNITS) if u in units)
        self._sensors = tuple((u, c) for u in SENSOR_UNITS if (c := ch.get((u, 1))) is not None)
        self._raw_units = tuple((u, c) for u in (*SENSOR_UNITS, FailureUnit.GPS)
                                if (c := ch.get((u, 1))) is not None)
        self._motors = tuple((i, c) for i in range(MOTORS)
                             if (c := ch.get((FailureUnit.MOTOR, i + 1))) is not None)
        self._thrust = {i: math.sqrt(self._thrust_of.get(i, DEFAULT_WRONG_THRUST)) for i, _ in self._motors} \
            if self.motor_faults else {}
        self.next_s = -math.inf if ch else (self._scenario[0].t_s - _EPS if self._scenario else math.inf)

    @property
    def active(self) -> tuple[Fault, ...]:
        """The faults in force (one per unit and instance; motors one each)."""
        return tuple(Fault(u, c.type, i, self._thrust_of.get(i - 1) if u is FailureUnit.MOTOR
                           and c.type is FailureType.WRONG else None)
                     for (u, i), c in sorted(self._channels.items()))

    def inject(self, fault: Fault, t_s: float) -> None:
        """Put ``fault`` in force from ``t_s`` (an ``ok`` clears its unit and instance; for
        motors and instance 0, all of them). Check :func:`unsupported` first."""
        unit = fault.unit
        keys: list[tuple[FailureUnit, int]]
        if unit is FailureUnit.MOTOR:
            keys = [(unit, i) for i in range(1, MOTORS + 1)] if fault.instance == 0 \
                else [(unit, fault.instance)]
        elif unit is FailureUnit.MAVLINK_SIGNAL:
            keys = [(unit, 0)]
        else:
            keys = [(unit, 1)]
        thrust = dict(self._thrust_of)
        for key in keys:
            self._channels.pop(key, None)
            if unit is FailureUnit.MOTOR:
                thrust.pop(key[1] - 1, None)
            if fault.type is FailureType.OK:
                continue
            self._injections += 1
            seed_text = f"{self.seed}:{int(unit)}:{key[1]}:{self._injections}"
            self._channels[key] = _Channel(fault.type, t_s, seed_text)
            if unit is FailureUnit.MOTOR and fault.type is FailureType.WRONG:
                thrust[key[1] - 1] = DEFAULT_WRONG_THRUST if fault.thrust is None else fault.thrust
        self._thrust_of = thrust
        self._refresh()

    def advance(self, t_s: float) -> tuple[Fault, ...]:
        """Inject the scenario's faults due at ``t_s`` (simulated s); returns them, in order."""
        due: list[Fault] = []
        while self._scenario and self._scenario[0].t_s <= t_s + _EPS:
            fault = self._scenario.popleft().fault
            self.inject(fault, t_s)
            due.append(fault)
        return tuple(due)

    @property
    def pending(self) -> tuple[ScheduledFault, ...]:
        """The scenario's faults still to come."""
        return tuple(self._scenario)

    # ------------------------------------------------------------------ effects
    def sensors(self, meas: Mapping[str, Measurement], t_s: float) -> Mapping[str, Measurement]:
        """``meas`` with the active sensor faults applied (a new mapping; ``meas`` is not changed)."""
        if not self.sensing or self.raw_mode:
            return meas
        r, p, w, z = meas[_ROLL], meas[_PITCH], meas[_YAW], meas[_Z]
        ys = [r.y, p.y, w.y, z.y]
        rates = [r.rate, p.rate, w.rate, z.rate]
        for unit, ch in self._sensors:
            if unit is FailureUnit.GYRO:
                rates[0], rates[1], rates[2] = _apply(ch, unit, (rates[0], rates[1], rates[2]), t_s)
            elif unit is FailureUnit.ACCEL:
                ys[0], ys[1] = _apply(ch, unit, (ys[0], ys[1]), t_s)
            elif unit is FailureUnit.MAG:
                (ys[2],) = _apply(ch, unit, (ys[2],), t_s)
            else:  # BARO
                (ys[3],) = _apply(ch, unit, (ys[3],), t_s)
        out: dict[str, Measurement] = {}
        for k, (axis, m) in enumerate(zip(AXES, (r, p, w, z), strict=True)):
            y, rate = ys[k], rates[k]
            out[axis] = AxisMeasurement(y, (y, rate) if self.state_from_output else m.x, rate)
        return out

    def position(self, state: QuadState, t_s: float) -> QuadState:
        """``state`` (what the outer loop reads) with the GPS fault applied to x, y, vx, vy."""
        ch = self._channels.get((FailureUnit.GPS, 1))
        if ch is None or self.raw_mode:
            return state
        x, y, vx, vy = _apply(ch, FailureUnit.GPS, (state.x_m, state.y_m, state.vx_mps, state.vy_mps), t_s)
        return replace(state, x_m=x, y_m=y, vx_mps=vx, vy_mps=vy)

    def motors(self, act: Actuation, t_s: float) -> Actuation:
        """``act`` with the motor faults applied to its rotor-speed commands (rad/s)."""
        omega = act.omega_cmd_radps
        if not self.motor_faults or omega is None:
            return act
        w = list(omega)
        top = self.omega_max_radps
        span = ((0.0, top),)
        for i, ch in self._motors:
            ftype = ch.type
            if ftype is FailureType.OFF:
                w[i] = 0.0
            elif ftype is FailureType.WRONG:
                w[i] = w[i] * self._thrust[i]
            elif ftype is FailureType.INTERMITTENT:
                w[i] = 0.0 if ch.lost_at(t_s) else w[i]
            else:
                (w[i],) = ch.value((w[i],), t_s, span, (0.0,))
        return Actuation(act.u, (w[0], w[1], w[2], w[3]), act.saturated, act.u_achieved)

    def raw(self, raw: RawLike, t_s: float) -> None:
        """Apply the sensor faults to the instruments' samples of ``t_s`` in place (the
        estimator's input, ``SIM_ESTIMATOR`` 1): gyro → ``gyro``, accel → ``accel``, mag →
        ``heading_rad``, baro → ``baro_m``, GPS → ``gps_pos`` and ``gps_vel``; the slower
        sensors (mag, baro, GPS: held between their samples) on their new samples only; ``off``
        also clears the unit's new-sample flag (the estimator stops fusing it)."""
        for unit, ch in self._raw_units:
            span = tuple((-a, a) for a in RAW_GARBAGE_RANGE[unit])
            offset = RAW_WRONG_OFFSET[unit]
            off = ch.type is FailureType.OFF
            if unit is FailureUnit.GYRO:
                raw.gyro[0], raw.gyro[1], raw.gyro[2] = ch.value(tuple(raw.gyro), t_s, span, offset)
            elif unit is FailureUnit.ACCEL:
                raw.accel[0], raw.accel[1], raw.accel[2] = ch.value(tuple(raw.accel), t_s, span, offset)
            # The slower sensors hold their last sample between samples: a fault acts on each new
            # one (and once at its start, to know the value it holds), never twice on the same.
            elif unit is FailureUnit.MAG:
                if raw.mag_new or ch.held is None:
                    (raw.heading_rad,) = ch.value((raw.heading_rad,), t_s, span, offset)
                raw.mag_new = raw.mag_new and not off
            elif unit is FailureUnit.BARO:
                if raw.baro_new or ch.held is None:
                    (raw.baro_m,) = ch.value((raw.baro_m,), t_s, span, offset)
                raw.baro_new = raw.baro_new and not off
            else:
                if raw.gps_new or ch.held is None:
                    pos, vel = raw.gps_pos, raw.gps_vel
                    v = ch.value((pos[0], pos[1], vel[0], vel[1], vel[2]), t_s, span, offset)
                    pos[0], pos[1] = v[0], v[1]
                    vel[0], vel[1], vel[2] = v[2], v[3], v[4]
                raw.gps_new = raw.gps_new and not off

    def link_down(self, t_s: float) -> bool:
        """The MAVLink link is down at ``t_s`` (off, or a lost intermittent window)."""
        ch = self._channels.get((FailureUnit.MAVLINK_SIGNAL, 0))
        if ch is None:
            return False
        return ch.type is FailureType.OFF or ch.lost_at(t_s)


def _apply(ch: _Channel, unit: FailureUnit, v: tuple[float, ...], t_s: float) -> tuple[float, ...]:
    span = tuple((-a, a) for a in GARBAGE_RANGE[unit])
    return ch.value(v, t_s, span, WRONG_OFFSET[unit])


def apply_sensor_faults(meas: Mapping[str, Measurement], faults: FaultInjector, t_s: float
                        ) -> Mapping[str, Measurement]:
    """The measurements the laws read at ``t_s`` under ``faults`` (:meth:`FaultInjector.sensors`)."""
    return faults.sensors(meas, t_s)


# ---------------------------------------------------------------------- scenarios
_UNITS = {u.label: u for u in FailureUnit}
_TYPES = {t.label: t for t in FailureType}
_KEYS = ("at", "unit", "type", "instance", "thrust")


def load_scenario(path: str | Path) -> tuple[ScheduledFault, ...]:
    """The faults of a scenario file (see the module docstring), in time order.

    Raises
    ------
    ConfigError
        One line naming the file and the entry: unreadable or bad YAML, an unknown key,
        unit or type, a negative or non-finite time, a bad instance or thrust.
    """
    p = Path(path)
    try:
        data = load_yaml(p)
    except ConfigError as exc:
        raise ConfigError(" ".join(str(exc).split())) from exc
    return parse_scenario(data, str(p))


def parse_scenario(data: Mapping[str, Any], where: str) -> tuple[ScheduledFault, ...]:
    """The faults of a scenario's parsed YAML mapping (``where`` names it in errors)."""
    extra = sorted(set(data) - {"faults"})
    if extra:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(map(str, extra))} (expected 'faults')")
    items = data.get("faults")
    if not isinstance(items, list):
        raise ConfigError(f"{where}: 'faults' must be a list of faults ({{at, unit, type, ...}})")
    out = [_entry(item, f"{where}: faults[{k}]") for k, item in enumerate(items)]
    return tuple(sorted(out, key=lambda s: s.t_s))


def _entry(item: object, where: str) -> ScheduledFault:
    if not isinstance(item, dict):
        raise ConfigError(f"{where}: expected a mapping with at, unit, type, got {type(item).__name__}")
    unknown = sorted(str(k) for k in item if k not in _KEYS)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)} (expected {', '.join(_KEYS)})")
    for key in ("at", "unit", "type"):
        if key not in item:
            raise ConfigError(f"{where}: missing '{key}'")
    at = item["at"]
    if isinstance(at, bool) or not isinstance(at, (int, float)) or not math.isfinite(at) or at < 0:
        raise ConfigError(f"{where}: 'at' must be a time >= 0 s, got {at!r}")
    unit = _UNITS.get(str(item["unit"]).lower())
    if unit is None:
        raise ConfigError(f"{where}: unknown unit {item['unit']!r} (one of {', '.join(_UNITS)})")
    raw = item["type"]
    ftype = FailureType.OFF if raw is False else _TYPES.get(str(raw).lower())  # YAML 1.1 reads off as false
    if ftype is None:
        raise ConfigError(f"{where}: unknown type {item['type']!r} (one of {', '.join(_TYPES)})")
    inst = item.get("instance", 0)
    if isinstance(inst, bool) or not isinstance(inst, int) or inst < 0:
        raise ConfigError(f"{where}: 'instance' must be an integer >= 0 (0 = all), got {inst!r}")
    thrust = item.get("thrust")
    if thrust is not None and (isinstance(thrust, bool) or not isinstance(thrust, (int, float))):
        raise ConfigError(f"{where}: 'thrust' must be a number in [0, 1], got {thrust!r}")
    fault = Fault(unit, ftype, inst, None if thrust is None else float(thrust))
    why = unsupported(fault)
    if why:
        raise ConfigError(f"{where}: {fault.text}: {why}")
    return ScheduledFault(float(at), fault)
