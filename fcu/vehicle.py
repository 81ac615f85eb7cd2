"""The simulated vehicle as the firmware sees it: measurements in, actuator commands out.

Two adapters over ``plant/`` with one interface, so the loop does not care which plant
it flies:

* :class:`PaperVehicle`: the four paper plants (eq 44–47), stepped exactly by ZOH.
  Measurements: y = C x and the canonical state x; the reported rate (telemetry
  only) is ẏ = C A x + C B u, exact for the held input u.
* :class:`NonlinearVehicle`: the 6-DOF quadcopter (eq 36), RK4 at the loop period,
  starting at rest on the ground. Measurements are truth (no estimator yet).
"""

from __future__ import annotations

from typing import Protocol

from fcu.controller import state_measurements
from fcu.firmware import Actuation
from fcu.laws import AxisMeasurement
from plant.airframe import Airframe
from plant.linear import LinearPlant, paper_plants
from plant.quadcopter import Quadcopter, QuadState


class Vehicle(Protocol):
    """What the loop needs of a simulated vehicle."""

    plant: str

    def measurements(self) -> dict[str, AxisMeasurement]:
        """Per-axis measurement for the firmware's laws."""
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

    def measurements(self) -> dict[str, AxisMeasurement]:
        """y and the canonical state x of each axis."""
        return {axis: AxisMeasurement(ax.y, ax.x) for axis, ax in self._lin.axes.items()}

    def apply(self, act: Actuation) -> None:
        """Step every axis with its input ``act.u``."""
        self._u = act.u
        self._lin.step(act.u)

    def kinematics(self) -> QuadState:
        """Angles and z from the plant outputs; x, y and horizontal speeds are 0."""
        y = self._lin.outputs()
        rates = [ax.rate(u) for ax, u in zip(self._lin.axes.values(), self._u, strict=True)]
        return QuadState(z_m=y[3], vz_mps=rates[3], roll_rad=y[0], pitch_rad=y[1], yaw_rad=y[2],
                         roll_rate_radps=rates[0], pitch_rate_radps=rates[1], yaw_rate_radps=rates[2])


class NonlinearVehicle:
    """The nonlinear 6-DOF quadcopter, starting at rest on the ground."""

    plant = "nonlinear"

    def __init__(self, airframe: Airframe, dt: float) -> None:
        self.dt = dt
        self.quad = Quadcopter(airframe)

    def measurements(self) -> dict[str, AxisMeasurement]:
        """Angle/altitude and rate of each axis (truth)."""
        return state_measurements(self.quad.state)

    def apply(self, act: Actuation) -> None:
        """Integrate one period with the rotor commands (all zero when disarmed)."""
        omega = act.omega_cmd_radps if act.omega_cmd_radps is not None else (0.0, 0.0, 0.0, 0.0)
        self.quad.step(omega, self.dt)

    def kinematics(self) -> QuadState:
        """The full state."""
        return self.quad.state
