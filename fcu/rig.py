"""The offline rig: a control core and a vehicle flown tick by tick, as the emulator flies them.

Every offline flight (the paper's tables, the tuners, the robustness study, the
library's step helpers in :mod:`fcu.simulate`) goes through :func:`fly`. Each tick k
(simulated time ``k·dt``) does exactly what :meth:`fcu.emulator.Emulator.tick` does
once the firmware is flying, minus the state machine and the ground link:

1. ``meas = vehicle.measurements()``, or with a :class:`fcu.estimator.Navigation` (the
   instruments and the estimator, as the emulator flies them with ``SIM_ESTIMATOR`` 1)
   ``meas = navigation.read(vehicle.kinematics())``;
   With faults (:class:`fcu.faults.FaultInjector`), those due are injected and the sensor
   faults applied to ``meas``, as the emulator does after its noise;
2. ``act = core.update(setpoint, meas, dt)``: the laws, the saturation flag, the thrust
   feed-forward and the mixer (:class:`fcu.control.ControlCore`, the code the firmware
   runs in :meth:`fcu.firmware.Firmware.tick`);
3. ``vehicle.apply(act)``: one period of physics (with the motor faults on the rotor commands).

The setpoint follows a schedule (the setpoint held before the flight, then changes at
given ticks), and the core is started bumplessly on the held setpoint at tick 0, as
the firmware starts it when it arms. Given the same core, vehicle and setpoints, a
flight here and one through :class:`fcu.emulator.Emulator` are the same trajectory,
bit for bit (``tests/fcu/test_rig.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import chain
from typing import cast

import numpy as np

from fcu.control import Actuation, ControlCore
from fcu.estimator import Navigation
from fcu.faults import FaultInjector
from fcu.laws import Measurement
from fcu.vehicle import Vehicle
from plant.axes import AXES, Axis
from plant.errors import ConfigError


@dataclass(frozen=True)
class Flight:
    """A rig flight, one row per tick.

    The arrays of the commands are built from ``actuations`` on first access (the step
    helpers need one column of one of them; building all per flight would cost a
    tenth of a paper step run).

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Simulated time of each tick, ``k·dt``, s.
    axes : tuple of Axis
        The axes whose outputs are recorded (columns of ``y``).
    y : ndarray, shape (n, len(axes))
        Each recorded axis's true output at the tick, before its control (what the laws
        read, without an estimator): angle in rad or z in m (up).
    actuations : tuple of Actuation
        The command of each tick, held for the next period.
    """

    t_s: np.ndarray
    axes: tuple[Axis, ...]
    y: np.ndarray
    actuations: tuple[Actuation, ...]

    @cached_property
    def u(self) -> np.ndarray:
        """Axis control inputs, shape (n, 4), :data:`plant.axes.AXES` order (0 for an axis
        the core does not fly)."""
        return np.array([a.u for a in self.actuations], dtype=float).reshape(-1, len(AXES))

    def u_of(self, axis: str) -> np.ndarray:
        """The control input of ``axis`` at each tick, shape (n,)."""
        i = AXES.index(Axis(axis))
        return np.array([a.u[i] for a in self.actuations], dtype=float)

    @cached_property
    def omega_cmd_radps(self) -> np.ndarray | None:
        """Rotor-speed commands, shape (n, 4), rad/s; None without a mixer."""
        return _rows([a.omega_cmd_radps for a in self.actuations])

    @cached_property
    def u_achieved(self) -> np.ndarray | None:
        """The wrench ``[U1, U2, U3, U4]`` (N, N m, N m, N m) the commanded rotors produce,
        shape (n, 4); None without a mixer."""
        return _rows([a.u_achieved for a in self.actuations])

    @cached_property
    def saturated(self) -> np.ndarray:
        """The mixer saturated at the tick, shape (n,) of bool."""
        return np.array([a.saturated for a in self.actuations], dtype=bool)


def _rows(rows: list[tuple[float, float, float, float] | None]) -> np.ndarray | None:
    if any(r is None for r in rows):
        return None
    full = cast(list[tuple[float, float, float, float]], rows)
    n = len(AXES)  # one 4-tuple a tick, read as one flat run of floats
    return np.fromiter(chain.from_iterable(full), dtype=float, count=n * len(full)).reshape(-1, n)


def fly(core: ControlCore, vehicle: Vehicle, *, start: Sequence[float],
        changes: Sequence[tuple[int, Sequence[float]]] = (), dt: float, n_ticks: int,
        record: Sequence[str] | None = None,
        u_prev: Sequence[float] = (0.0, 0.0, 0.0, 0.0), navigation: Navigation | None = None,
        faults: FaultInjector | None = None) -> Flight:
    """Fly ``core`` on ``vehicle`` for ``n_ticks`` ticks of ``dt`` s (see the module docstring).

    Parameters
    ----------
    core : ControlCore
        The laws (and mixer) flown; started here with :meth:`ControlCore.start`.
    vehicle : Vehicle
        The vehicle in its initial state (a nonlinear vehicle in hover, a paper
        vehicle at rest, a perturbed one ...).
    start : sequence of 4 float
        The setpoint held before tick 0 (roll, pitch, yaw in rad, z in m up): the laws
        start on it, and it is flown until the first change.
    changes : sequence of (int, sequence of 4 float)
        ``(k, setpoint)``: the setpoint flown from tick k on (``0 <= k < n_ticks``;
        a change at tick 0 is a step at t = 0 from the ``start`` hold).
    dt : float
        Loop period, s.
    n_ticks : int
        Number of ticks flown (>= 1).
    record : sequence of str, optional
        The axes whose outputs to record (default the core's axes).
    u_prev : sequence of 4 float
        The command held before tick 0 (a PID's integral is preset to continue it).
    navigation : Navigation, optional
        The instruments and estimator the laws read (a new one: it aligns on the
        vehicle's state at tick 0); default the vehicle's exact state.
    faults : FaultInjector, optional
        Faults (:mod:`fcu.faults`; a scenario's, at simulated times), applied as the
        emulator applies them: its sensor faults on each tick's measurements, its motor
        faults on the rotor commands the vehicle gets (``actuations`` keeps the
        commanded ones). With ``navigation`` the sensor faults (GPS's too) act on its
        instruments' samples instead (it gets an ``on_raw``), as the emulator's with
        ``SIM_ESTIMATOR`` 1. Otherwise GPS and link faults change nothing here (no outer
        loop, no link).

    Returns
    -------
    Flight

    Raises
    ------
    ConfigError
        Bad period, tick count, setpoint or schedule.
    SimulationError
        The flight diverged (a non-finite state, command or measurement).
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ConfigError(f"loop period must be a positive number of seconds, got {dt!r}")
    if isinstance(n_ticks, bool) or not isinstance(n_ticks, int) or n_ticks < 1:
        raise ConfigError(f"need at least one tick, got {n_ticks!r}")
    held = _setpoint(start)
    schedule = sorted(((int(k), _setpoint(sp)) for k, sp in changes), key=lambda c: c[0])
    if any(not 0 <= k < n_ticks for k, _ in schedule):
        raise ConfigError(f"setpoint changes must fall on ticks 0..{n_ticks - 1}, got "
                          f"{[k for k, _ in schedule]}")
    axes = core.axes if record is None else tuple(Axis(a) for a in record)
    outputs = _outputs(axes)
    one = axes[0] if len(axes) == 1 else None  # a single-axis record: its output read inline
    schedule.append((n_ticks, held))  # a sentinel past the end
    measurements, update, apply = vehicle.measurements, core.update, vehicle.apply
    ys: list[object] = []
    acts: list[Actuation] = []
    sp, i = held, 0
    next_k = schedule[0][0]
    exact = navigation is None and faults is None  # the laws read the vehicle's own measurements
    if navigation is not None and faults is not None:  # the sensor faults on its instruments' samples
        faults.raw_mode = True
        navigation.on_raw = lambda raw, k: faults.raw(raw, k * dt)

    def read(t_s: float) -> Mapping[str, Measurement]:
        """What the laws read at ``t_s``: the estimate or the truth, with the faults due."""
        if faults is not None and t_s >= faults.next_s:
            faults.advance(t_s)
        m = measurements() if navigation is None else navigation.read(vehicle.kinematics())
        if faults is not None and t_s >= faults.next_s:
            m = faults.sensors(m, t_s)
        return m

    meas = measurements() if exact else read(0.0)
    core.start(held, meas, u_prev, dt)  # on tick 0's reading, as the firmware starts the laws
    for k in range(n_ticks):
        while k == next_k:
            sp = schedule[i][1]
            i += 1
            next_k = schedule[i][0]
        if k:
            meas = measurements() if exact else read(k * dt)
        truth = meas if exact else measurements()
        ys.append(truth[one].y if one is not None else outputs(truth))
        act = update(sp, meas, dt)
        acts.append(act)
        apply(faults.motors(act, k * dt) if faults is not None and faults.motor_faults else act)
    return Flight(t_s=np.arange(n_ticks) * dt, axes=axes,
                  y=np.array(ys, dtype=float).reshape(n_ticks, len(axes)), actuations=tuple(acts))


def _outputs(axes: tuple[Axis, ...]) -> Callable[[Mapping[str, Measurement]], list[float]]:
    """What the rig records of each tick's measurements: the outputs y of ``axes``."""
    return lambda meas: [meas[a].y for a in axes]


def _setpoint(values: Sequence[float]) -> tuple[float, float, float, float]:
    sp = tuple(float(v) for v in values)
    if len(sp) != len(AXES) or not all(math.isfinite(v) for v in sp):
        raise ConfigError(f"a setpoint is {len(AXES)} finite numbers ({', '.join(AXES)}), got {values!r}")
    return sp[0], sp[1], sp[2], sp[3]
