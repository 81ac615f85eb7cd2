"""What the firmware does differently on each plant, in one injected record.

The firmware (:class:`fcu.firmware.Firmware`) is the same state machine on both plants;
a :class:`PlantProfile` carries everything that differs:

===========================  ==================================  ==================================
                             paper plants (eq 44–47)             nonlinear quadcopter (eq 36)
===========================  ==================================  ==================================
arming                       straight to AIRBORNE (no ground),   ARMED on the ground, AIRBORNE once
                             holding every axis's output         up; level attitude held
pre-arm tilt check           no                                  yes (:data:`fcu.modes.PREARM_MAX_TILT_RAD`)
command                      the laws' outputs (no mixer)        thrust feed-forward + mixer: rotor
                                                                 speeds (stopped when disarmed)
AUTO.TAKEOFF                 z setpoint steps to the target      z ramps up
AUTO.LAND floor              the take-off height                 1 m below it (presses on the ground)
design models                the paper's plants                  the hover linearisation per axis
                                                                 (:func:`hover_axis_models`)
vehicle                      :class:`fcu.vehicle.PaperVehicle`   :class:`fcu.vehicle.NonlinearVehicle`
LQR state under noise        canonical state, exact              ``(y, ẏ)``: the noisy readings
outer loop                   none: attitude and altitude only    position → velocity → attitude
                                                                 (:mod:`fcu.guidance`): HOLD, LAND,
                                                                 RTL, missions, POSCTL, idle on the
                                                                 ground until a climb is asked
===========================  ==================================  ==================================

:data:`PAPER` and :data:`NONLINEAR` are the two profiles; :func:`profile_for` picks one
by :class:`plant.axes.PlantKind`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from fcu.control import U_INDEX
from fcu.design import AxisModel
from fcu.vehicle import NonlinearVehicle, PaperVehicle, Vehicle
from plant.airframe import Airframe
from plant.axes import AXES, PlantKind
from plant.errors import ConfigError
from plant.linear import paper_plants
from plant.quadcopter import small_angle_model


@dataclass(frozen=True)
class AxisStateSpace:
    """A continuous SISO model ``dx/dt = a x + b u, y = c x`` (an :class:`fcu.design.AxisModel`)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def hover_axis_models(airframe: Airframe) -> dict[str, AxisStateSpace]:
    """Per-axis blocks of the §2.4 small-angle model about hover (eq 37 linearised).

    Each axis is a double integrator with state ``(y, ẏ)`` (rad and rad/s, or m and
    m/s up) and input its wrench component: ``z̈ = u_z/m``, ``φ̈ = U2/I_x``,
    ``θ̈ = U3/I_y``, ``ψ̈ = U4/I_z``. Eq 38 orders both the states and the inputs by
    the wrench index of :data:`fcu.control.U_INDEX`.
    """
    a_full, b_full = small_angle_model(airframe)
    models: dict[str, AxisStateSpace] = {}
    for axis in AXES:
        k = U_INDEX[axis]
        i = 2 * k
        models[axis] = AxisStateSpace(a_full[i:i + 2, i:i + 2].copy(), b_full[i:i + 2, k:k + 1].copy(),
                                      np.array([[1.0, 0.0]]))
    return models


def _paper_models(airframe: Airframe) -> Mapping[str, AxisModel]:
    # The paper's plants do not depend on the airframe (eq 44–47 are given numerically).
    return paper_plants()


def _paper_vehicle(airframe: Airframe, dt: float, seed: int = 0) -> Vehicle:
    return PaperVehicle(dt)


def _nonlinear_vehicle(airframe: Airframe, dt: float, seed: int = 0) -> Vehicle:
    return NonlinearVehicle(airframe, dt, seed=seed)


@dataclass(frozen=True)
class PlantProfile:
    """The plant-specific behaviour of the firmware (see the module docstring).

    Attributes
    ----------
    kind : PlantKind
        Which plant.
    armed_on_ground : bool
        Arming leaves the vehicle ARMED on the ground until it is
        :data:`fcu.firmware.AIRBORNE_HEIGHT_M` up; False: arming goes straight to AIRBORNE.
    prearm_tilt_check : bool
        Arming (unless forced) is refused above :data:`fcu.modes.PREARM_MAX_TILT_RAD` of tilt.
    level_on_arm : bool
        Arming holds level attitude with the current heading and altitude; False: it
        holds every axis's current output.
    mixer : bool
        The laws' outputs go through the thrust feed-forward and the mixer to rotor
        speeds (:class:`fcu.control.ControlCore` with an airframe); False: they are the
        plant inputs.
    takeoff_ramp : bool
        AUTO.TAKEOFF ramps the z setpoint at :data:`fcu.firmware.TAKEOFF_SPEED_MPS`;
        False: it steps to the target.
    land_floor_m : float
        How far below the take-off height AUTO.LAND's descending z setpoint may go, m.
    state_is_output_and_rate : bool
        The LQR state is ``(y, ẏ)`` and carries the noisy readings
        (:class:`fcu.sensors.NoisySensors`); False: it is a canonical state, kept exact.
    design_models : callable
        ``design_models(airframe)``: the per-axis models the laws are designed on.
    vehicle : callable
        ``vehicle(airframe, dt, seed)``: the simulated vehicle the emulator flies by default,
        at rest (on the ground, on the nonlinear plant); ``dt`` in s, ``seed`` the
        turbulence's (:mod:`plant.wind`; the paper plants have no air).
    outer_loop : bool
        Position control above the laws (:mod:`fcu.guidance`; the vehicle's position
        and velocity are read) and the modes that need it; False: the paper's attitude
        and altitude scope.
    """

    kind: PlantKind
    armed_on_ground: bool
    prearm_tilt_check: bool
    level_on_arm: bool
    mixer: bool
    takeoff_ramp: bool
    land_floor_m: float
    state_is_output_and_rate: bool
    design_models: Callable[[Airframe], Mapping[str, AxisModel]]
    vehicle: Callable[[Airframe, float, int], Vehicle]
    outer_loop: bool = False


#: The paper's four independent linear plants.
PAPER = PlantProfile(kind=PlantKind.PAPER, armed_on_ground=False, prearm_tilt_check=False, level_on_arm=False,
                     mixer=False, takeoff_ramp=False, land_floor_m=0.0, state_is_output_and_rate=False,
                     design_models=_paper_models, vehicle=_paper_vehicle)
#: The nonlinear 6-DOF quadcopter with rotors, mixer and ground contact.
NONLINEAR = PlantProfile(kind=PlantKind.NONLINEAR, armed_on_ground=True, prearm_tilt_check=True,
                         level_on_arm=True, mixer=True, takeoff_ramp=True, land_floor_m=1.0,
                         state_is_output_and_rate=True, design_models=hover_axis_models,
                         vehicle=_nonlinear_vehicle, outer_loop=True)


def profile_for(kind: PlantKind | str) -> PlantProfile:
    """The profile of ``kind`` (``paper`` or ``nonlinear``).

    Raises
    ------
    ConfigError
        An unknown plant kind.
    """
    for profile in (PAPER, NONLINEAR):
        if kind == profile.kind:
            return profile
    names = " or ".join(repr(str(k)) for k in PlantKind)
    raise ConfigError(f"plant must be {names}, got {kind!r}")
