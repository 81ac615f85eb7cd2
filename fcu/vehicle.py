"""The simulated vehicle as the firmware sees it: measurements in, actuator commands out.

Two adapters over ``plant/`` with one interface, so the loop does not care which plant
it flies:

* :class:`PaperVehicle`: the four paper plants (eq 44–47), stepped exactly by ZOH.
  Measurements: y = C x, the canonical state x and the rate ẏ = C A x + C B u, exact
  for the held input u. They are the plant's own per-axis objects, read live: no
  record is built per tick (this is the 1 kHz path), so they are valid until the
  next :meth:`PaperVehicle.apply`.
* :class:`NonlinearVehicle`: the 6-DOF quadcopter (eq 36), RK4 at the loop period,
  starting at rest on the ground. Measurements are truth (no estimator yet): angle or
  altitude, ``(y, rate)`` as the LQR state, and the rate.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from fcu.controller import state_measurements
from fcu.firmware import Actuation
from fcu.laws import Measurement
from plant.airframe import Airframe
from plant.linear import LinearPlant, paper_plants
from plant.quadcopter import Quadcopter, QuadState, state_from_values


class Vehicle(Protocol):
    """What the loop needs of a simulated vehicle."""

    plant: str

    def measurements(self) -> Mapping[str, Measurement]:
        """Per-axis measurement for the firmware's laws (valid until the next :meth:`apply`)."""
        ...

    def apply(self, act: Actuation) -> None:
        """Hold ``act`` for one period and advance the physics."""
        ...

    def kinematics(self) -> QuadState:
        """The state in the paper frame for telemetry (rotor speeds 0 on the paper plant)."""
        ...


class PaperVehicle:
    """The paper's four independent SISO plants (see the module docstring)."""

    plant = "paper"

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self._lin = LinearPlant(paper_plants(), dt)
        self._u = (0.0, 0.0, 0.0, 0.0)

    def measurements(self) -> Mapping[str, Measurement]:
        """y, the canonical state x and the rate of each axis: the live plant axes."""
        return self._lin.axes

    def apply(self, act: Actuation) -> None:
        """Step every axis with its input ``act.u``."""
        self._u = act.u
        self._lin.step(act.u)

    def kinematics(self) -> QuadState:
        """Angles and z from the plant outputs; x, y and horizontal speeds are 0."""
        a = self._lin.axes
        roll, pitch, yaw, z = a["roll"], a["pitch"], a["yaw"], a["z"]
        u = self._u
        r_roll, r_pitch, r_yaw, r_z = (roll.output_rate(u[0]), pitch.output_rate(u[1]),
                                       yaw.output_rate(u[2]), z.output_rate(u[3]))
        # The state-vector layout of plant.quadcopter (x, v, angles, rates, rotors).
        return state_from_values((0.0, 0.0, z.y, 0.0, 0.0, r_z, roll.y, pitch.y, yaw.y,
                                  r_roll, r_pitch, r_yaw, 0.0, 0.0, 0.0, 0.0))


class NonlinearVehicle:
    """The nonlinear 6-DOF quadcopter, starting at rest on the ground."""

    plant = "nonlinear"

    def __init__(self, airframe: Airframe, dt: float) -> None:
        self.dt = dt
        self.quad = Quadcopter(airframe)

    def measurements(self) -> Mapping[str, Measurement]:
        """Angle/altitude and rate of each axis (truth)."""
        return state_measurements(self.quad.state)

    def apply(self, act: Actuation) -> None:
        """Integrate one period with the rotor commands (all zero when disarmed)."""
        omega = act.omega_cmd_radps if act.omega_cmd_radps is not None else (0.0, 0.0, 0.0, 0.0)
        self.quad.step(omega, self.dt)

    def kinematics(self) -> QuadState:
        """The full state."""
        return self.quad.state
