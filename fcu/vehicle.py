"""The simulated vehicle as the firmware sees it: measurements in, actuator commands out.

Two adapters over ``plant/`` with one interface, so the loop does not care which plant
it flies:

* :class:`PaperVehicle`: the paper plants (eq 44–47), stepped exactly by ZOH: all
  four, or some of them (a single-axis flight), optionally perturbed (input gain,
  motor lag; :class:`plant.linear.LinearPlant`). Measurements: y = C x, the canonical
  state x and the rate ẏ = C A x + C B u, exact for the held input u. They are the
  plant's own per-axis objects, read live: no record is built per tick (this is the
  1 kHz path), so they are valid until the next :meth:`PaperVehicle.apply`.
* :class:`NonlinearVehicle`: the 6-DOF quadcopter (eq 36), RK4 at the loop period,
  starting at rest on the ground or in a given state (hover in the air). Measurements
  are truth (:func:`axis_measurements` of its state, no estimator): angle or altitude,
  ``(y, rate)`` as the LQR state, and the rate, in four records of its own that each
  call refreshes (none built per tick), so they are valid until the next call. It flies
  in the air of :mod:`plant.wind` (steady wind, gust, Dryden turbulence; still by default), seeded by
  its ``seed``, which acts through the airframe's drag; the paper plants have no air.
  :func:`wind_settings` reads the air from the parameters (``SIH_WIND_N``, ``SIH_WIND_E``,
  ``SIM_WIND_*``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Protocol

from fcu.control import Actuation
from fcu.laws import AxisMeasurement, Measurement
from plant.airframe import Airframe
from plant.axes import AXES, PlantKind
from plant.linear import AxisPlant, LinearPlant, paper_plants
from plant.quadcopter import Quadcopter
from plant.state import AXIS_STATE_INDEX, N_STATES, QuadState, state_from_values
from plant.wind import WindSettings, air_velocity, new_wind_state

_ROLL, _PITCH, _YAW, _Z = AXES
#: The entries of the value and the rate of each axis in the state's 16, :data:`plant.axes.AXES`
#: order (the arguments of :func:`axis_measurements`), as plain ints: a constant int index into
#: a list is the interpreter's fastest read.
_ROLL_V, _ROLL_R, _PITCH_V, _PITCH_R, _YAW_V, _YAW_R, _Z_V, _Z_R = (
    int(i) for axis in AXES for i in AXIS_STATE_INDEX[axis])
#: One measurement record per axis, :data:`plant.axes.AXES` order.
AxisRecords = tuple[AxisMeasurement, AxisMeasurement, AxisMeasurement, AxisMeasurement]


class Vehicle(Protocol):
    """What the loop needs of a simulated vehicle."""

    plant: PlantKind

    def measurements(self) -> Mapping[str, Measurement]:
        """Per-axis measurement for the firmware's laws (valid until the next :meth:`apply`)."""
        ...

    def apply(self, act: Actuation) -> None:
        """Hold ``act`` for one period and advance the physics."""
        ...

    def kinematics(self) -> QuadState:
        """The state in the paper frame for telemetry (rotor speeds 0 on the paper plant)."""
        ...

    def rest(self) -> None:
        """Put the vehicle at rest after a failure: a paper plant at the origin, the
        quadcopter on the ground below where it was (a crash), rotors stopped."""
        ...


class AxisStates(Protocol):
    """The angles, rates, height and climb rate the axis laws read (:class:`~plant.state.QuadState`,
    or the estimate, :class:`fcu.estimator.EstimatorState`): rad, rad/s, m up, m/s."""

    @property
    def roll_rad(self) -> float: ...
    @property
    def pitch_rad(self) -> float: ...
    @property
    def yaw_rad(self) -> float: ...
    @property
    def roll_rate_radps(self) -> float: ...
    @property
    def pitch_rate_radps(self) -> float: ...
    @property
    def yaw_rate_radps(self) -> float: ...
    @property
    def z_m(self) -> float: ...
    @property
    def vz_mps(self) -> float: ...


def state_measurements(s: AxisStates) -> dict[str, AxisMeasurement]:
    """What each axis law reads of the quadcopter's state (the truth, or the estimate):
    :func:`axis_measurements` of its angles, rates, height and climb rate."""
    return axis_measurements(s.roll_rad, s.roll_rate_radps, s.pitch_rad, s.pitch_rate_radps, s.yaw_rad,
                             s.yaw_rate_radps, s.z_m, s.vz_mps)


def axis_measurements(roll: float, roll_rate: float, pitch: float, pitch_rate: float, yaw: float,
                      yaw_rate: float, z: float, vz: float) -> dict[str, AxisMeasurement]:
    """What each axis law reads, from each axis's value and rate: angle (rad) or z (m, up) as y,
    ``(y, ẏ)`` as the LQR state and ẏ (rad/s, m/s) as the rate; new records
    (:func:`refresh_axis_measurements` writes the same into existing ones)."""
    records = (AxisMeasurement(0.0), AxisMeasurement(0.0), AxisMeasurement(0.0), AxisMeasurement(0.0))
    refresh_axis_measurements(records, roll, roll_rate, pitch, pitch_rate, yaw, yaw_rate, z, vz)
    return dict(zip(AXES, records, strict=True))


def refresh_axis_measurements(records: AxisRecords, roll: float, roll_rate: float, pitch: float,
                              pitch_rate: float, yaw: float, yaw_rate: float, z: float, vz: float) -> None:
    """Write what each axis law reads (see :func:`axis_measurements`) into ``records``, one per axis
    in :data:`plant.axes.AXES` order, in place: rad, rad/s, m up, m/s. Writing three fields costs a
    fifth of building a record, which the nonlinear vehicle would otherwise do four times a tick."""
    r, p, w, z_ = records
    r.y, r.x, r.rate = roll, (roll, roll_rate), roll_rate
    p.y, p.x, p.rate = pitch, (pitch, pitch_rate), pitch_rate
    w.y, w.x, w.rate = yaw, (yaw, yaw_rate), yaw_rate
    z_.y, z_.x, z_.rate = z, (z, vz), vz


class PaperVehicle:
    """The paper's independent SISO plants (see the module docstring), starting at rest.

    Parameters
    ----------
    dt : float
        Loop period, s.
    plants : mapping of axis to AxisPlant, optional
        The axes flown (default all four of :func:`plant.linear.paper_plants`).
    input_gain : mapping of axis to float, optional
        Factor on each axis's input gain (a perturbed plant; default 1).
    motor_lag_s : float
        Time constant (s) of a first-order motor lag before every plant input; 0 = ideal.
    """

    plant = PlantKind.PAPER

    def __init__(self, dt: float, plants: Mapping[str, AxisPlant] | None = None, *,
                 input_gain: Mapping[str, float] | None = None, motor_lag_s: float = 0.0) -> None:
        self.dt = dt
        self._lin = LinearPlant(paper_plants() if plants is None else plants, dt, input_gain=input_gain,
                                motor_lag_s=motor_lag_s)
        self._u = (0.0, 0.0, 0.0, 0.0)
        axes = self._lin.axes
        # One axis flown alone (the offline step runs): its input index and step, called
        # directly (it checks its input itself).
        self._only = next((AXES.index(a), ax.step) for a, ax in axes.items()) if len(axes) == 1 else None
        # Per flown axis: its plant, the state entries of its value and rate, its input's index.
        self._entries = tuple((axes[axis], *AXIS_STATE_INDEX[axis], k) for k, axis in enumerate(AXES)
                              if axis in axes)

    def measurements(self) -> Mapping[str, Measurement]:
        """y, the canonical state x and the rate of each axis: the live plant axes."""
        return self._lin.axes

    def apply(self, act: Actuation) -> None:
        """Step every flown axis with its input in ``act.u``."""
        self._u = u = act.u
        only = self._only
        if only is None:
            self._lin.step(u)
        else:
            only[1](u[only[0]])

    def rest(self) -> None:
        """Every axis at rest at the origin (state and held input zero)."""
        self._lin.reset()
        self._u = (0.0, 0.0, 0.0, 0.0)

    def kinematics(self) -> QuadState:
        """Each flown axis's output and its rate in that axis's entries of the state (angle
        and Euler rate, rad and rad/s, or z and ż, m and m/s); everything else 0."""
        values = [0.0] * N_STATES
        u = self._u
        for plant, value, rate, k in self._entries:
            values[value] = plant.y
            values[rate] = plant.output_rate(u[k])
        return state_from_values(values)


def wind_settings(get: Callable[[str], float]) -> WindSettings:
    """The air of the parameters: ``SIH_WIND_N``, ``SIH_WIND_E`` (PX4's SIH: wind from north
    and from east, m/s), ``SIM_WIND_W20`` (Dryden turbulence, wind at 6 m, m/s) and the gust's
    ``SIM_WIND_GST_N``, ``SIM_WIND_GST_E`` (m/s), ``SIM_WIND_GST_T0`` and ``SIM_WIND_GST_DUR`` (s)."""
    return WindSettings(float(get("SIH_WIND_N")), float(get("SIH_WIND_E")), float(get("SIM_WIND_W20")),
                        float(get("SIM_WIND_GST_N")), float(get("SIM_WIND_GST_E")),
                        float(get("SIM_WIND_GST_T0")), float(get("SIM_WIND_GST_DUR")))


class NonlinearVehicle:
    """The nonlinear 6-DOF quadcopter.

    Parameters
    ----------
    airframe : Airframe
        The vehicle flown.
    dt : float
        Loop period, s.
    state : QuadState, optional
        Initial state (default at rest on the ground at the origin, rotors stopped;
        :func:`plant.quadcopter.hover_state` for a start in the air).
    wind : WindSettings, optional
        The air it flies in (:mod:`plant.wind`; default still air); :meth:`set_wind`
        changes it in flight.
    seed : int
        Seed of the turbulence (>= 0; its own stream, apart from the measurement noise).
    """

    plant = PlantKind.NONLINEAR

    def __init__(self, airframe: Airframe, dt: float, state: QuadState | None = None, *,
                 wind: WindSettings | None = None, seed: int = 0) -> None:
        self.dt = dt
        self.quad = Quadcopter(airframe, state)
        # The records measurements() refreshes and hands out (valid until its next call).
        self._meas: dict[str, AxisMeasurement] = {axis: AxisMeasurement(0.0) for axis in AXES}
        self._records = (self._meas[_ROLL], self._meas[_PITCH], self._meas[_YAW], self._meas[_Z])
        self._air = new_wind_state(seed)
        self.set_wind(WindSettings() if wind is None else wind)

    wind: WindSettings
    _wind_on: bool

    @property
    def air_acts(self) -> bool:
        """True if the air can push the vehicle: its airframe has a drag (``linear_drag_nspm`` > 0)."""
        return self.quad.airframe.linear_drag_nspm > 0.0

    def set_wind(self, wind: WindSettings) -> None:
        """Fly in ``wind`` from the next :meth:`apply` on (the turbulence's state and the gust's
        clock, time since the vehicle was made, carry on)."""
        self.wind = wind
        self._wind_on = wind.enabled

    def measurements(self) -> Mapping[str, Measurement]:
        """Angle/altitude and rate of each axis (truth) from the plant's values (no
        :class:`~plant.state.QuadState` built per tick): the vehicle's four records, refreshed
        (:func:`refresh_axis_measurements`), valid until the next call."""
        v = self.quad.values
        refresh_axis_measurements(self._records, v[_ROLL_V], v[_ROLL_R], v[_PITCH_V], v[_PITCH_R], v[_YAW_V],
                                  v[_YAW_R], v[_Z_V], v[_Z_R])
        return self._meas

    def apply(self, act: Actuation) -> None:
        """Integrate one period with the rotor commands (all zero when disarmed)."""
        omega = act.omega_cmd_radps
        if omega is None:
            omega = (0.0, 0.0, 0.0, 0.0)
        quad = self.quad
        if not self._wind_on:
            self._air.ticks += 1  # the gust's clock runs in still air too
            quad.advance(omega, self.dt)
            return
        s = quad.state
        quad.advance(omega, self.dt, air_velocity(self._air, self.wind, s.z_m, s.vx_mps, s.vy_mps, self.dt))

    def kinematics(self) -> QuadState:
        """The full state."""
        return self.quad.state

    def rest(self) -> None:
        """On the ground, level and still, rotors stopped, at the horizontal position and
        heading it had (the origin and 0 for any that is not finite)."""
        s = self.quad.state

        def finite(v: float) -> float:
            return v if math.isfinite(v) else 0.0
        self.quad.reset(QuadState(x_m=finite(s.x_m), y_m=finite(s.y_m), yaw_rad=finite(s.yaw_rad)))
