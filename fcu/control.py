"""The control core: the axis laws, the saturation flag, the thrust feed-forward and the mixer.

One :class:`ControlCore` turns a setpoint and the measurements into the actuator
command of one tick. :meth:`fcu.firmware.Firmware.tick` calls :meth:`ControlCore.update`
every tick, and so does the offline rig (:func:`fcu.rig.fly`) that the tools grade and
tune with: what is graded offline is, by construction, what the firmware flies.

Each tick, with setpoints r (roll, pitch, yaw in rad, z in m up, :data:`plant.axes.AXES`
order) and each axis's measurement (y, x, ẏ; :class:`fcu.laws.Measurement`):

1. every law computes its axis input ``u_axis = law.update(r_axis, meas_axis, dt, limit)``,
   ``limit`` being the mixer's saturation on the previous tick (PID anti-windup);
2. on the paper plants (no mixer) the four ``u`` are the plants' inputs;
3. on the nonlinear plant they become the wrench U of eq 27:

   * ``U1 = s (m·g + u_z) / (cos φ · cos θ)``: the hover feed-forward ``m g/(cos φ cos θ)``
     cancels gravity at any tilt, and dividing the altitude law's output ``u_z`` (N) by
     the same factor makes ``z̈ = u_z / m`` exactly (eq 32), so the z law sees the linear
     plant it was designed on. ``s`` is the hover thrust learnt in flight over the
     airframe's (:mod:`fcu.hover`, PX4's ``MPC_USE_HTE``; 1 on the nominal vehicle), so
     that holds on a vehicle of another weight or rotor thrust too. The tilt factor is
     floored at :data:`MIN_TILT_COS` (≈ 72°) so a vehicle on its side does not
     command unbounded thrust.
   * ``U2, U3, U4 = u_roll, u_pitch, u_yaw`` (N m),

   and the mixer (:func:`fcu.mixer.mix`, eq 29 with saturation) turns U into rotor-speed
   commands. An OFFBOARD attitude target with a thrust gives ``U1`` itself
   (:func:`thrust_from_command`; ``update(..., thrust_n=U1)``), along the body z axis
   with no tilt compensation, as PX4 flies a thrust setpoint (the hover thrust estimate
   learns from it all the same).

A core may hold a subset of the axes (one paper axis flown alone); the mixer needs all
four. :meth:`ControlCore.start` is the bumpless start each law owns
(:meth:`fcu.laws.ControlLaw.start`): on arming, and when the firmware installs a new core
(a law, gain or airframe change).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from fcu.design import AxisModel
from fcu.gains import GainSet, build_law
from fcu.hover import HoverThrust
from fcu.laws import ControlLaw, Law, LawTerms, Measurement
from fcu.mixer import Mixer
from plant.airframe import Airframe
from plant.axes import AXES, Axis
from plant.errors import ConfigError

#: Index of each axis's input in U = [U1, U2, U3, U4] (eq 27).
U_INDEX: Mapping[Axis, int] = {Axis.Z: 0, Axis.ROLL: 1, Axis.PITCH: 2, Axis.YAW: 3}
#: Floor of cos φ cos θ in the thrust feed-forward (≈ 72°): a vehicle on its side does not
#: command unbounded thrust.
MIN_TILT_COS = 0.3

# The members the tick looks up, as module constants (an Enum attribute lookup goes
# through the metaclass; a dict lookup by the identical key object is the fastest).
_ROLL, _PITCH, _YAW, _Z = AXES
_ZEROS = (0.0, 0.0, 0.0, 0.0)


@dataclass(slots=True)
class Actuation:
    """The command of one tick (read-only by convention: not frozen because one is built
    per tick and a frozen dataclass costs ~4x more to build).

    Attributes
    ----------
    u : tuple of 4 float
        Axis control inputs in :data:`plant.axes.AXES` order (the paper plants' inputs;
        on the nonlinear plant the axis laws' outputs, N m and N). 0 for an axis the
        core does not fly.
    omega_cmd_radps : tuple of 4 float or None
        Rotor-speed commands (nonlinear plant only), rad/s.
    saturated : bool
        The mixer saturated this tick.
    u_achieved : tuple of 4 float or None
        The wrench ``[U1, U2, U3, U4]`` (N, N m, N m, N m) the commanded rotor speeds
        produce (eq 28; nonlinear plant only).
    """

    u: tuple[float, float, float, float]
    omega_cmd_radps: tuple[float, float, float, float] | None
    saturated: bool
    u_achieved: tuple[float, float, float, float] | None = None


class ControlCore:
    """The laws of the flown axes, the saturation flag and, optionally, the mixer.

    Parameters
    ----------
    laws : mapping of axis to ControlLaw
        One law per flown axis (any non-empty subset of :data:`plant.axes.AXES`).
    airframe : Airframe, optional
        The airframe whose thrust feed-forward and mixer turn the axis inputs into
        rotor speeds (the nonlinear plant; needs a law on every axis). None: the axis
        inputs are the command (the paper plants).
    hover : HoverThrust, optional
        The hover thrust estimate that scales the feed-forward (with ``airframe`` only):
        the firmware hands each new core its flight's one. Default a new one at the
        airframe's hover thrust, PX4's default settings.

    Attributes
    ----------
    laws : dict of axis to ControlLaw
        The flown axes' laws, in :data:`plant.axes.AXES` order.
    axes : tuple of Axis
        The flown axes.
    airframe : Airframe or None
        The mixer's airframe.
    hover : HoverThrust or None
        The hover thrust estimate (None without a mixer).
    limit : bool
        The mixer saturated on the last tick: the next tick's laws get ``limit=True``.
    terms : tuple of 4 LawTerms
        Each axis's law's :class:`~fcu.laws.LawTerms` in :data:`plant.axes.AXES` order (an
        axis without a law: parts always 0): the parts of the last :meth:`update`'s ``u``.
    """

    def __init__(self, laws: Mapping[str, ControlLaw], airframe: Airframe | None = None,
                 hover: HoverThrust | None = None) -> None:
        unknown = sorted(str(a) for a in laws if a not in AXES)
        if unknown:
            raise ConfigError(f"unknown axis(es) {unknown}; expected some of {AXES}")
        axes = tuple(a for a in AXES if a in laws)
        if not axes:
            raise ConfigError("a control core needs the law of at least one axis")
        if airframe is not None and len(axes) != len(AXES):
            missing = [str(a) for a in AXES if a not in laws]
            raise ConfigError(f"the mixer needs a law for every axis, missing {missing}")
        self.laws: dict[str, ControlLaw] = {a: laws[a] for a in axes}
        self.axes = axes
        self.airframe = airframe
        self.limit = False
        self.terms: tuple[LawTerms, ...] = tuple(self.laws[a].terms if a in self.laws else LawTerms()
                                                 for a in AXES)
        self._full = len(axes) == len(AXES)
        # The update methods bound once (the firmware calls them 4000 times a second):
        # all four in AXES order, or (input index, axis, update) of each flown axis.
        self._updates = tuple(law.update for law in self.laws.values())
        self._terms = tuple((AXES.index(a), a, law.update) for a, law in self.laws.items())
        self._one = self._terms[0] if len(self._terms) == 1 else None
        self._allocated_n = 0.0  # the collective thrust the mixer allocated on the last tick, N
        self._weight_n = 0.0 if airframe is None else airframe.hover_thrust_n
        # With a mixer: its solve, the estimate and the estimate's tick, bound once.
        self._mixed = None
        if airframe is None:
            hover = None
        else:
            if hover is None:
                hover = HoverThrust(airframe)
            elif hover.airframe is not airframe:
                raise ConfigError("the hover thrust estimate is of another airframe than the mixer's")
            self._mixed = (Mixer(airframe).solve, hover, hover.count)
        self.hover = hover

    def start(self, setpoint: Sequence[float], meas: Mapping[str, Measurement], u_prev: Sequence[float],
              dt: float, *, limit: bool = False) -> None:
        """Bumpless start of every law at this tick (:meth:`fcu.laws.ControlLaw.start`).

        Parameters
        ----------
        setpoint : sequence of 4 float
            The setpoint held until now, :data:`plant.axes.AXES` order (rad, m up).
        meas : mapping of axis to Measurement
            This tick's measurements.
        u_prev : sequence of 4 float
            The command held until now (a PID presets its integral to continue it).
        dt : float
            Loop period, s.
        limit : bool
            The saturation flag the first :meth:`update` hands the laws.
        """
        for i, axis, _ in self._terms:
            self.laws[axis].start(setpoint[i], meas[axis], u_prev[i], dt)
        self.limit = limit
        if self.hover is not None:
            self.hover.restart(meas[_Z].rate, dt)
            self._allocated_n = 0.0  # nothing allocated before this tick: nothing to count

    def update(self, setpoint: Sequence[float], meas: Mapping[str, Measurement], dt: float,
               thrust_n: float | None = None) -> Actuation:
        """One tick: setpoints and measurements → the command to hold for the next period.

        Parameters
        ----------
        setpoint : sequence of 4 float
            Roll, pitch, yaw (rad), z (m, up): :data:`plant.axes.AXES` order.
        meas : mapping of axis to Measurement
            This tick's measurement of each flown axis.
        dt : float
            Loop period, s.
        thrust_n : float, optional
            A collective thrust U1 (N) to fly instead of the altitude law's (an OFFBOARD
            attitude target with thrust; with a mixer only). The z law still runs, its
            output unused.

        Raises
        ------
        SimulationError
            A non-finite setpoint, measurement or command (the firmware's failsafe).
        """
        limit = self.limit
        if self._full:
            roll, pitch, yaw, z = self._updates
            u = (roll(setpoint[0], meas[_ROLL], dt, limit), pitch(setpoint[1], meas[_PITCH], dt, limit),
                 yaw(setpoint[2], meas[_YAW], dt, limit), z(setpoint[3], meas[_Z], dt, limit))
        elif self._one is not None:  # one axis flown alone (the offline step runs): no list per tick
            i, axis, law_update = self._one
            value = law_update(setpoint[i], meas[axis], dt, limit)
            u = ((value, 0.0, 0.0, 0.0) if i == 0 else (0.0, value, 0.0, 0.0) if i == 1
                 else (0.0, 0.0, value, 0.0) if i == 2 else (0.0, 0.0, 0.0, value))
        else:
            v = [0.0, 0.0, 0.0, 0.0]
            for i, axis, law_update in self._terms:
                v[i] = law_update(setpoint[i], meas[axis], dt, limit)
            u = (v[0], v[1], v[2], v[3])
        mixed = self._mixed
        if mixed is None:
            return Actuation(u, None, False)
        solve, hover, count = mixed
        tilt = count(meas[_ROLL].y, meas[_PITCH].y, meas[_Z].rate, dt, self._allocated_n)
        if thrust_n is None:
            # U1 of the module docstring; the floor as max(tilt, MIN_TILT_COS) takes it (a NaN
            # passes), without the builtin's call, which costs ten times the comparison.
            thrust_n = hover.scale * (self._weight_n + u[3]) / (MIN_TILT_COS if MIN_TILT_COS > tilt else tilt)
        omega, _, saturated, achieved = solve(thrust_n, u[0], u[1], u[2])
        self._allocated_n = achieved[0]
        self.limit = saturated
        return Actuation(u, omega, saturated, achieved)

    def off(self) -> Actuation:
        """The motors-off command: zero inputs, and stopped rotors when there is a mixer."""
        return Actuation(_ZEROS, None if self.airframe is None else _ZEROS, False)


def thrust_from_command(command: float, airframe: Airframe) -> float:
    """Collective thrust U1 (N) for a normalised thrust command in [0, 1] (SET_ATTITUDE_TARGET).

    The command is the rotor speed as a fraction of ``omega_max`` (PX4's normalised motor
    output), so ``U1 = 4 b (command · omega_max)²`` (eq 28): hover is at
    ``hover_omega / omega_max`` (0.53 for the shipped airframe), 1 is full thrust.
    """
    w = min(max(command, 0.0), 1.0) * airframe.omega_max_radps
    return 4.0 * airframe.thrust_factor_b * w * w


def build_core(law: Law, gains: GainSet, models: Mapping[str, AxisModel], *, prefilter: bool,
               airframe: Airframe | None = None, axes: Sequence[str] = AXES,
               hover: HoverThrust | None = None) -> ControlCore:
    """Design ``law`` on every axis of ``axes`` from ``gains`` and assemble the core.

    Parameters
    ----------
    law : Law
        The law flown on every axis.
    gains : GainSet
        Its entry per axis (:meth:`fcu.gains.GainSet.gains`).
    models : mapping of axis to AxisModel
        The design models (LQR and prefilter; :class:`fcu.profile.PlantProfile`).
    prefilter : bool
        The unit-DC reference prefilter's default (an entry may override it).
    airframe : Airframe, optional
        The mixer's airframe (nonlinear plant), or None (paper plants).
    axes : sequence of str
        The axes flown (default all four).
    hover : HoverThrust, optional
        The hover thrust estimate the core's feed-forward uses (:class:`ControlCore`).

    Raises
    ------
    ConfigError
        A law cannot be designed (for example an LQR without a stabilising solution).
    """
    return ControlCore({axis: build_law(law, gains.gains(law, axis), models[axis], prefilter=prefilter)
                        for axis in axes}, airframe, hover)
