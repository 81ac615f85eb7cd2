"""What the firmware publishes each tick: one immutable snapshot, in the paper's frame.

The MAVLink bridge converts it to MAVLink's frames (NED, FRD) at its edge
(``mavlink_bridge``); nothing here knows MAVLink.

Frame (see ``docs/architecture.md``): inertial x forward, y left, z up; body x forward,
y left, z up; Euler angles roll φ, pitch θ, yaw ψ about those axes (eq 1–4).

:class:`Snapshot` is the one declaration of the telemetry's fields. Everything else is
derived from it by name: which fields come from the vehicle's state (the
:class:`~plant.state.QuadState` fields of the same name), which are floats to check
(:func:`snapshot_floats`), and the bridge's record of it for its send process
(:mod:`mavlink_bridge.offload`). Adding a field is an edit here and one in its
producer (:class:`fcu.emulator.Emulator`).
"""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Callable
from dataclasses import dataclass
from itertools import chain
from math import isfinite
from operator import attrgetter
from typing import Any

from fcu.modes import FlightMode, VehicleState
from plant.axes import PlantKind
from plant.state import QuadState


@dataclass(frozen=True)
class Snapshot:
    """The vehicle and firmware state after one tick. Every float is finite.

    Attributes
    ----------
    time_s : float
        Simulated time since boot, s.
    roll_rad, pitch_rad, yaw_rad : float
        Attitude (paper frame), rad.
    roll_rate_radps, pitch_rate_radps, yaw_rate_radps : float
        Euler rates, rad/s.
    x_m, y_m, z_m : float
        Position (x forward, y left, z up), m.
    vx_mps, vy_mps, vz_mps : float
        Velocity in the same frame, m/s.
    rotor_radps : tuple of 4 float
        Rotor speeds Ω1..Ω4, rad/s (zeros on the paper plants).
    u : tuple of 4 float
        Axis control inputs (roll, pitch, yaw, z) of the last tick.
    setpoint : tuple of 4 float
        Active setpoint: roll, pitch, yaw (rad), z (m up).
    setpoint_time_s : float
        Tick time at which that setpoint took effect, s.
    mode : FlightMode
    state : VehicleState
    law_value : int
        The active law's ``FCU_LAW`` encoding.
    saturated : bool
        The mixer saturated on the last tick.
    plant : PlantKind
        The plant flown (equal to its string, ``"paper"`` or ``"nonlinear"``).
    target_position : tuple of 3 float
        The outer loop's position reference x, y, z (m, paper frame); the vehicle's own
        position when the outer loop is not flying (OFFBOARD attitude, the paper plants).
    target_velocity : tuple of 3 float
        Its velocity reference (m/s), zeros when the outer loop is not flying.
    target_active : bool
        The outer loop flies the vehicle (its references above are targets, not the vehicle's
        own state).
    mission_current : int
        The mission item being flown (its seq; 0 with no mission).
    mission_reached : int
        The seq of the last mission item reached, -1 if none.
    ff, p, i, d, sf : tuple of 4 float
        The parts of each axis's ``u`` (roll, pitch, yaw, z; axis input units), as the
        axis's law split its last output (:class:`fcu.laws.LawTerms`): reference
        feed-forward F·r, proportional Kp·e, integral, derivative and the state feedback
        −K·x, with ``u = ff + p + i + d + sf`` before a PID's output clamp. 0 for a part
        the law has not, and all 0 while disarmed (the laws do not run); armed on the
        ground with idling rotors (the nonlinear plant) the laws do not run either, and
        these are their last run's.
    imu_valid : bool
        The instruments are on (``SIM_ESTIMATOR`` 1, nonlinear plant): the ``imu_*`` fields
        are their last readings and the ``estimate_*`` fields the estimator's; otherwise
        they are all 0.
    imu_gyro : tuple of 3 float
        Gyroscope reading (body x, y, z; paper frame), rad/s.
    imu_accel : tuple of 3 float
        Accelerometer reading, specific force (body x, y, z, z up: ``(0, 0, g)`` level), m/s².
    imu_baro_m : float
        Barometric altitude, last sample, m (up).
    estimate_position, estimate_velocity : tuple of 3 float
        The estimated position (m) and velocity (m/s), paper frame.
    estimate_attitude, estimate_rates : tuple of 3 float
        The estimated roll, pitch, yaw (rad) and rates (rad/s).
    estimate_ratios : tuple of 4 float
        The estimator's innovation test ratios (:func:`fcu.estimator.innovation_ratios`): GPS
        velocity, GPS horizontal position, barometric altitude, heading.
    estimate_accuracy : tuple of 2 float
        Horizontal and vertical position accuracy, m (the GPS's and the barometer's noise).
    """

    time_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_radps: float
    pitch_rate_radps: float
    yaw_rate_radps: float
    x_m: float
    y_m: float
    z_m: float
    vx_mps: float
    vy_mps: float
    vz_mps: float
    rotor_radps: tuple[float, float, float, float]
    u: tuple[float, float, float, float]
    setpoint: tuple[float, float, float, float]
    setpoint_time_s: float
    mode: FlightMode
    state: VehicleState
    law_value: int
    saturated: bool
    plant: PlantKind
    target_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    target_active: bool = False
    mission_current: int = 0
    mission_reached: int = -1
    ff: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    p: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    i: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    d: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    sf: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    imu_valid: bool = False
    imu_gyro: tuple[float, float, float] = (0.0, 0.0, 0.0)
    imu_accel: tuple[float, float, float] = (0.0, 0.0, 0.0)
    imu_baro_m: float = 0.0
    estimate_position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    estimate_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    estimate_attitude: tuple[float, float, float] = (0.0, 0.0, 0.0)
    estimate_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    estimate_ratios: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    estimate_accuracy: tuple[float, float] = (0.0, 0.0)


#: Snapshot's field names in declaration order.
SNAPSHOT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Snapshot))
#: The fields :func:`build_snapshot` copies from the vehicle's state (same names, same units).
KINEMATIC_FIELDS: tuple[str, ...] = tuple(
    name for name in SNAPSHOT_FIELDS if name in {f.name for f in dataclasses.fields(QuadState)})
#: The fields the firmware gives :func:`build_snapshot` by name.
FIRMWARE_FIELDS: tuple[str, ...] = tuple(name for name in SNAPSHOT_FIELDS if name not in KINEMATIC_FIELDS)


def _fields_where(test: Callable[[Any], bool]) -> tuple[str, ...]:
    """Snapshot's fields whose type passes ``test``, in declaration order."""
    hints = typing.get_type_hints(Snapshot)
    return tuple(name for name in SNAPSHOT_FIELDS if test(hints[name]))


#: The scalar float fields, and the fields that are tuples of floats.
FLOAT_FIELDS: tuple[str, ...] = _fields_where(lambda t: t is float)
VECTOR_FIELDS: tuple[str, ...] = _fields_where(
    lambda t: typing.get_origin(t) is tuple and set(typing.get_args(t)) == {float})


def _getter(names: tuple[str, ...]) -> Callable[[object], tuple[Any, ...]]:
    """The attributes ``names`` of an object as one tuple, in one C call (also for 0 or 1 name)."""
    if len(names) > 1:
        return attrgetter(*names)
    if names:
        one = attrgetter(names[0])
        return lambda obj: (one(obj),)
    return lambda obj: ()


_KINEMATICS = _getter(KINEMATIC_FIELDS)
_FIRMWARE_NAMES = frozenset(FIRMWARE_FIELDS)
_FLOATS = _getter(FLOAT_FIELDS)
_VECTORS = _getter(VECTOR_FIELDS)


def build_snapshot(kinematics: QuadState, **fields: object) -> Snapshot:
    """A :class:`Snapshot` of the vehicle's state and the firmware's fields, by name.

    Parameters
    ----------
    kinematics : QuadState
        The vehicle state (paper frame): supplies :data:`KINEMATIC_FIELDS`.
    **fields
        Every one of :data:`FIRMWARE_FIELDS` (units in :class:`Snapshot`), no other.

    Equal to ``Snapshot(...)`` but without the frozen dataclass ``__init__``, which
    sets its fields one by one through ``object.__setattr__`` (~7 µs, most of the
    telemetry cost per lockstep tick); filling the instance dictionary directly gives
    the same frozen object in a fraction of that. ``tests/fcu/test_telemetry_snapshot.py``
    checks it against the constructor.

    Raises
    ------
    ValueError
        If a firmware field is missing or an unknown one is given.
    """
    if fields.keys() != _FIRMWARE_NAMES:
        missing = sorted(_FIRMWARE_NAMES - fields.keys())
        unknown = sorted(fields.keys() - _FIRMWARE_NAMES)
        raise ValueError(f"Snapshot fields missing {missing}, unknown {unknown}")
    snap = object.__new__(Snapshot)
    values = snap.__dict__
    values.update(zip(KINEMATIC_FIELDS, _KINEMATICS(kinematics), strict=True))
    values.update(fields)
    return snap


def snapshot_floats(s: Snapshot) -> tuple[float, ...]:
    """Every float of ``s``: the :data:`FLOAT_FIELDS`, then the entries of the :data:`VECTOR_FIELDS`."""
    return (*_FLOATS(s), *chain.from_iterable(_VECTORS(s)))


def finite_snapshot(s: Snapshot) -> bool:
    """True if every float in the snapshot is finite.

    A finite sum means every term is finite; only otherwise (or on overflow of the sum)
    are the floats looked at one by one.
    """
    values = snapshot_floats(s)
    return isfinite(sum(values)) or all(map(isfinite, values))
