"""What the firmware publishes each tick: one immutable snapshot, in the paper's frame.

The MAVLink bridge converts it to MAVLink's frames (NED, FRD) at its edge
(``mavlink_bridge``); nothing here knows MAVLink.

Frame (see ``docs/architecture.md``): inertial x forward, y left, z up; body x forward,
y left, z up; Euler angles roll φ, pitch θ, yaw ψ about those axes (eq 1–4).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from fcu.modes import FlightMode, VehicleState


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
    plant : str
        ``paper`` or ``nonlinear``.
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
    plant: str


#: Snapshot's field names in declaration order (what :func:`build_snapshot` takes).
SNAPSHOT_FIELDS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Snapshot))


def build_snapshot(values: Sequence[object]) -> Snapshot:
    """A :class:`Snapshot` from its field values in :data:`SNAPSHOT_FIELDS` order (units there).

    Equal to ``Snapshot(*values)`` but without the frozen dataclass ``__init__``, which
    sets its 22 fields one by one through ``object.__setattr__`` (~7 µs, most of the
    telemetry cost per lockstep tick); filling the instance dictionary directly gives
    the same frozen object in a fraction of that. ``tests/fcu/test_telemetry_snapshot.py``
    checks it against the constructor.
    """
    if len(values) != len(SNAPSHOT_FIELDS):
        raise ValueError(f"Snapshot has {len(SNAPSHOT_FIELDS)} fields, got {len(values)} values")
    snap = object.__new__(Snapshot)
    snap.__dict__.update(zip(SNAPSHOT_FIELDS, values, strict=True))
    return snap
