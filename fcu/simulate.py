"""Step responses of the laws, flown on the offline rig (:func:`fcu.rig.fly`).

The firmware's own code path (:class:`fcu.control.ControlCore` and the simulated
vehicle, once per loop period) without the state machine and the scheduler, so the
tools grade the paper's 24 law × axis runs quickly and identically to what the
emulator flies:

* :func:`simulate_step`: one law on one paper plant (eq 44–47, exact ZOH), optionally
  perturbed (input gain, motor lag);
* :func:`simulate_nonlinear_step`: four laws on the nonlinear quadcopter (eq 36,
  rotors and mixer), one axis stepped from a settled hover;
* :func:`simulate_nonlinear_hold`: the four laws holding the hover while faults, wind or
  a gust disturb it (disturbance rejection, :mod:`tools.rejection`).

Each starts the laws bumplessly on the held setpoint (the value before the step) with
the vehicle at rest or in hover; a step is applied to the setpoint at t = 0. A step on
the nonlinear quadcopter is flown from a *settled* hover, as one is flown on a real
vehicle: the laws hold the hover for :data:`SETTLE_S` first (not recorded), so a
vehicle other than the airframe the firmware is configured for has its hover thrust
learnt (:mod:`fcu.hover`) and its integrators settled when the step comes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from fcu.control import U_INDEX, ControlCore
from fcu.estimator import Navigation, NavigationSettings
from fcu.faults import FaultInjector, ScheduledFault
from fcu.laws import ControlLaw
from fcu.rig import Flight, fly
from fcu.vehicle import NonlinearVehicle, PaperVehicle
from plant.airframe import Airframe
from plant.axes import AXES, Axis
from plant.errors import ConfigError
from plant.linear import AxisPlant
from plant.quadcopter import hover_state
from plant.wind import WindSettings

#: The hover flown before a step on the nonlinear quadcopter, s (the hover thrust estimate
#: settles within a few tenths of a second; :mod:`fcu.hover`).
SETTLE_S = 2.0


@dataclass(frozen=True)
class StepRun:
    """A simulated step response sampled at the loop period.

    Attributes
    ----------
    t_s : ndarray
        Sample times in s, ``0, dt, …, horizon``; the step is applied at t = 0.
    y : ndarray
        Output at each sample (rad or m), read before that tick's control.
    u : ndarray
        Control input computed at each sample and held for the next period.
    reference : float
        The step amplitude (rad or m); the output starts at 0.
    """

    t_s: np.ndarray
    y: np.ndarray
    u: np.ndarray
    reference: float


def _ticks(dt: float, horizon_s: float) -> int:
    if not (math.isfinite(dt) and dt > 0.0) or not (math.isfinite(horizon_s) and horizon_s >= 2 * dt):
        raise ConfigError(f"need dt > 0 and a horizon of at least two periods, got dt={dt!r}, "
                          f"horizon={horizon_s!r}")
    return round(horizon_s / dt) + 1


def _axis(name: str) -> Axis:
    if name not in AXES:
        raise ConfigError(f"unknown axis {name!r}; expected one of {AXES}")
    return Axis(name)


def simulate_step(plant: AxisPlant, law: ControlLaw, *, dt: float, horizon_s: float = 3.0,
                  reference: float = 1.0, input_gain: float = 1.0, motor_lag_s: float = 0.0) -> StepRun:
    """Fly a step of ``reference`` at t = 0 from rest, for ``horizon_s`` s at period ``dt`` s.

    Each tick k reads ``y[k] = C x[k]`` and the state, computes ``u[k]`` with the law
    (through the control core) and steps the plant exactly over one period with
    ``u[k]`` held (zero-order hold). The law is started at rest on the setpoint 0.

    Parameters
    ----------
    plant : AxisPlant
        A paper plant; its ``name`` is the axis it flies (roll, pitch, yaw or z).
    law : ControlLaw
        The law, designed on ``plant`` (nominal).
    dt : float
        Loop period, s.
    horizon_s : float
        Run length, s (at least two periods).
    reference : float
        Step amplitude, rad or m.
    input_gain : float
        Factor on the plant's input gain actually flown (> 0; a perturbed plant).
    motor_lag_s : float
        Time constant (s) of a first-order motor lag between the law and the plant;
        0 = ideal motor. The law reads the plant's state, not the motor's.
    """
    n = _ticks(dt, horizon_s)
    axis = _axis(plant.name)
    vehicle = PaperVehicle(dt, {axis: plant}, input_gain={axis: input_gain}, motor_lag_s=motor_lag_s)
    i = AXES.index(axis)
    stepped = [0.0, 0.0, 0.0, 0.0]
    stepped[i] = float(reference)
    flight = fly(ControlCore({axis: law}), vehicle, start=(0.0, 0.0, 0.0, 0.0), changes=[(0, stepped)],
                 dt=dt, n_ticks=n)
    return StepRun(flight.t_s, flight.y[:, 0], flight.u_of(axis), float(reference))


def simulate_nonlinear_step(laws: Mapping[str, ControlLaw], airframe: Airframe, axis: str, *, dt: float,
                            horizon_s: float = 3.0, reference: float = 1.0, altitude_m: float = 10.0,
                            flown: Airframe | None = None, faults: Sequence[ScheduledFault] = (),
                            seed: int = 0, navigation: NavigationSettings | None = None,
                            wind: WindSettings | None = None, settle_s: float = SETTLE_S) -> StepRun:
    """Fly a step on one axis of the nonlinear quadcopter, the others holding their hover setpoint.

    The vehicle starts in its hover at ``altitude_m`` (m, up; clear of the ground) with the
    rotors at its hover speed, and the laws hold that hover for ``settle_s`` s (not
    recorded; see the module docstring). Then, at t = 0, the setpoint of ``axis`` steps
    by ``reference`` (rad or m) and the run lasts ``horizon_s``. The reported ``y`` is the
    deviation from the vehicle's value at the step (as :mod:`tools.stepcmd` grades a live
    step), so the grading is that of a step of ``reference`` from 0; ``u``
    is the axis's component of the wrench the rotors are commanded to produce (N m, or
    N of total thrust on z).

    Parameters
    ----------
    laws : mapping of axis to ControlLaw
        One law per axis, designed on ``airframe``'s hover models.
    airframe : Airframe
        The airframe of the controller: the thrust feed-forward and the mixer.
    axis : str
        The axis stepped.
    dt, horizon_s, reference, altitude_m : float
        Loop period (s), run length (s), step (rad or m) and start height (m).
    settle_s : float
        The hover flown before the step, s (>= 0; rounded to whole periods).
    flown : Airframe, optional
        The airframe of the vehicle flown (default ``airframe``): a robustness study
        flies a perturbed vehicle under the nominal controller; it starts in its own hover.
    faults : sequence of ScheduledFault
        Sensor and motor faults at simulated times from the step (:mod:`fcu.faults`, a
        scenario file's :func:`~fcu.faults.load_scenario`), applied as the emulator applies
        them; ``seed`` seeds their random values.
    navigation : NavigationSettings, optional
        The laws read the estimate of these instruments and filters (:mod:`fcu.estimator`,
        as ``SIM_ESTIMATOR`` 1; aligned at the start, seeded by ``seed``); default the exact state.
    wind : WindSettings, optional
        The air the vehicle flies in (:mod:`plant.wind`; times from the step; turbulence
        seeded by ``seed``); it acts through the flown airframe's drag. Default still air.
    """
    stepped_axis = _axis(axis)
    if not (math.isfinite(settle_s) and settle_s >= 0.0):
        raise ConfigError(f"the settling hover is a number of seconds >= 0, got {settle_s!r}")
    n = _ticks(dt, horizon_s)
    k0 = round(settle_s / dt)
    base = (0.0, 0.0, 0.0, float(altitude_m))
    i = AXES.index(stepped_axis)
    stepped = list(base)
    stepped[i] += reference
    # The faults' and the gust's times are from the step.
    shift = k0 * dt
    faults = [replace(f, t_s=f.t_s + shift) for f in faults]
    if wind is not None and wind.gust_duration_s:
        wind = replace(wind, gust_start_s=wind.gust_start_s + shift)
    flight = _fly_from_hover(laws, airframe, base, [(k0, stepped)], (stepped_axis,), dt=dt,
                             n_ticks=k0 + n, flown=flown, faults=faults, seed=seed,
                             navigation=navigation, wind=wind)
    wrench = flight.u_achieved
    if wrench is None:  # unreachable: a core with an airframe mixes every tick
        raise ConfigError("the nonlinear step needs a core with a mixer")
    # Relative to the vehicle's own value at the step, as tools.stepcmd grades a live step: what
    # the settling hover left (a fraction of a millimetre) is not an undershoot of the step.
    y = flight.y[k0:, 0]
    return StepRun(flight.t_s[:n], y - y[0], wrench[k0:, U_INDEX[stepped_axis]], float(reference))


@dataclass(frozen=True)
class HoldRun:
    """A hover held by the four laws, sampled at the loop period.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Sample times, s, from the start of the hold (``0, dt, …``).
    deviation : ndarray, shape (n, 4)
        Each axis's true output minus its setpoint at the tick, read before that tick's
        control, :data:`plant.axes.AXES` order: roll, pitch, yaw in rad, z in m (up).
    """

    t_s: np.ndarray
    deviation: np.ndarray


def simulate_nonlinear_hold(laws: Mapping[str, ControlLaw], airframe: Airframe, *, dt: float,
                            horizon_s: float, altitude_m: float = 10.0, flown: Airframe | None = None,
                            faults: Sequence[ScheduledFault] = (), wind: WindSettings | None = None,
                            seed: int = 0, navigation: NavigationSettings | None = None) -> HoldRun:
    """Hold the hover at ``altitude_m`` (level, heading 0) with four laws while faults and wind act.

    The flight of :func:`simulate_nonlinear_step` without a step: the setpoint stays the
    hover's for ``horizon_s`` s of period ``dt``; ``faults`` (times from the start of the
    hold) and ``wind`` (:class:`plant.wind.WindSettings`: its gust's start is a time from
    the start too; turbulence seeded by ``seed``) disturb it. ``laws``, ``airframe``,
    ``flown``, ``seed`` and ``navigation`` as in :func:`simulate_nonlinear_step`.
    """
    base = (0.0, 0.0, 0.0, float(altitude_m))
    flight = _fly_from_hover(laws, airframe, base, [], AXES, dt=dt, n_ticks=_ticks(dt, horizon_s),
                             flown=flown, faults=faults, seed=seed, navigation=navigation, wind=wind)
    return HoldRun(flight.t_s, flight.y - np.asarray(base))


def _fly_from_hover(laws: Mapping[str, ControlLaw], airframe: Airframe, base: Sequence[float],
                    changes: Sequence[tuple[int, Sequence[float]]], record: Sequence[str], *, dt: float,
                    n_ticks: int, flown: Airframe | None, faults: Sequence[ScheduledFault], seed: int,
                    navigation: NavigationSettings | None, wind: WindSettings | None) -> Flight:
    """The rig's flight of ``laws`` on the nonlinear quadcopter from hover at the height of ``base``."""
    vehicle_af = airframe if flown is None else flown
    vehicle = NonlinearVehicle(vehicle_af, dt, hover_state(vehicle_af, z_m=base[3]), wind=wind, seed=seed)
    injector = FaultInjector(seed, faults, omega_max_radps=vehicle_af.omega_max_radps) if faults else None
    nav = None if navigation is None else Navigation(navigation, dt, seed)
    return fly(ControlCore(laws, airframe), vehicle, start=base, changes=changes, dt=dt, n_ticks=n_ticks,
               record=record, faults=injector, navigation=nav)
