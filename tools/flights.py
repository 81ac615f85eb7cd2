"""Every offline flight of the tools: one law's step on a paper plant or on the nonlinear quadcopter.

``paper-tables``, ``fcu-tune``, :mod:`tools.robustness`, :mod:`tools.nonlinear_gains`
and the generated documents fly their steps through this module, and this module flies
every step through :mod:`fcu.simulate`: the firmware's own laws, control core and
vehicles, tick by tick at the loop period. There is no simulation loop here: a flight
is which laws are designed on which models, and which vehicle they fly.

* :func:`fly_paper`: one law on one paper plant (eq 44–47), designed on that plant; the
  plant flown may have its input gain scaled and a motor lag in series
  (:mod:`tools.robustness`).
* :func:`fly_nonlinear`: one law stepped on one axis of the nonlinear quadcopter
  (eq 36) from a settled hover, the other axes holding their setpoints with a law and gains of
  their own; the vehicle flown may be another airframe than the one the laws, thrust
  feed-forward and mixer were designed for (:mod:`tools.robustness`).
  :func:`fly_set` flies a gain set the firmware's way: one law on all four axes.
* :func:`fly_hold`: a gain set's law on all four axes holding the hover at
  :data:`ALTITUDE_M` while faults, wind or a gust disturb it (:mod:`tools.rejection`).
* :func:`trial`: the tuner's flight of a candidate entry, as the firmware would fly it
  within a gain set.
* :func:`start_gains`, :func:`start_set`, :func:`hold_gains`: the pole-placement gains
  on the hover linearisation that the nonlinear plant's tuning starts from and that the
  non-stepped axes hold with by default.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from functools import partial

import numpy as np

from fcu.estimator import NavigationSettings
from fcu.faults import ScheduledFault
from fcu.gains import AxisGains, GainSet, build_law
from fcu.laws import ControlLaw, GainKind, GainValue, Law
from fcu.profile import hover_axis_models
from fcu.simulate import HoldRun, StepRun, simulate_nonlinear_hold, simulate_nonlinear_step, simulate_step
from plant.airframe import Airframe, load_airframe
from plant.axes import AXES, Axis, PlantKind
from plant.errors import ConfigError
from plant.linear import AxisPlant, paper_plants
from plant.wind import WindSettings

__all__ = [
    "ALTITUDE_M",
    "DERIV_FILTER_RADPS",
    "HOLD_LAW",
    "OMEGA_RADPS",
    "OUTER_START_FRACTION",
    "STEP_AMPLITUDE",
    "fly_hold",
    "fly_nonlinear",
    "fly_paper",
    "fly_set",
    "hold_gains",
    "start_gains",
    "start_set",
    "trial",
]

#: Step flown per axis on the nonlinear plant unless told otherwise, rad or m: a unit
#: step on roll, pitch and z; 10° on yaw, because a 1 rad yaw step within the §4
#: envelope is physically impossible with Table 1's I_z and d
#: (:func:`tools.nonlinear_gains.yaw_reach_bound`).
STEP_AMPLITUDE: dict[str, float] = {"roll": 1.0, "pitch": 1.0, "yaw": math.radians(10.0), "z": 1.0}
#: Hover altitude the nonlinear steps start from, m (up; clear of the ground).
ALTITUDE_M = 10.0
#: What the non-stepped axes fly in :func:`fly_nonlinear` unless told otherwise.
HOLD_LAW = Law.PD
#: Pole-placement bandwidth of :func:`start_gains`, rad/s.
OMEGA_RADPS = 12.0
#: The hybrids' outer gains start at this fraction of the PD pole-placement gains.
OUTER_START_FRACTION = 0.1
#: Derivative-filter bandwidth of every start entry whose law has one, rad/s.
DERIV_FILTER_RADPS = 200.0


def fly_paper(law: Law, entry: AxisGains, plant: AxisPlant, *, prefilter: bool, dt: float,
              horizon_s: float = 3.0, reference: float = 1.0, input_gain: float = 1.0,
              motor_lag_s: float = 0.0) -> StepRun:
    """A step of ``law`` with ``entry`` on a paper plant, from rest.

    Parameters
    ----------
    law : Law
        The law flown.
    entry : AxisGains
        Its gains; the law (its LQR gain and prefilter) is designed on ``plant``.
    plant : AxisPlant
        The nominal paper plant of the axis (:func:`plant.linear.paper_plants`).
    prefilter : bool
        The gain set's unit-DC prefilter default (``entry.prefilter`` overrides it).
    dt : float
        Loop period, s.
    horizon_s : float
        Run length after the step, s.
    reference : float
        The step, rad or m.
    input_gain : float
        Factor on the input gain of the plant flown (> 0; 1 = nominal).
    motor_lag_s : float
        Time constant of a first-order motor lag between the law's output and the plant
        flown, s (0 = ideal motor). The law still reads the plant's own state.

    Returns
    -------
    StepRun
        Sampled at ``dt`` (:func:`fcu.simulate.simulate_step`).
    """
    built = build_law(law, entry, plant, prefilter=prefilter)
    return simulate_step(plant, built, dt=dt, horizon_s=horizon_s, reference=reference,
                         input_gain=input_gain, motor_lag_s=motor_lag_s)


def fly_nonlinear(law: Law, axis: str, entry: AxisGains, airframe: Airframe, *, dt: float,
                  horizon_s: float = 3.0, others: Mapping[Axis, AxisGains] | None = None,
                  others_law: Law = HOLD_LAW, amplitude: float | None = None,
                  flown: Airframe | None = None, faults: Sequence[ScheduledFault] = (),
                  seed: int = 0, navigation: NavigationSettings | None = None,
                  wind: WindSettings | None = None) -> StepRun:
    """A step of ``law`` on ``axis`` of the nonlinear quadcopter, from a settled hover at
    :data:`ALTITUDE_M`.

    Parameters
    ----------
    law, axis, entry : Law, str, AxisGains
        What is stepped, with which gains.
    airframe : Airframe
        The airframe every law (on its hover linearisation), the thrust feed-forward and
        the mixer are designed for.
    dt : float
        Loop period, s.
    horizon_s : float
        Run length after the step, s.
    others : mapping of axis to AxisGains, optional
        The other axes' gains, flying ``others_law`` (default :func:`hold_gains`).
    others_law : Law
        The law the other axes fly (default :data:`HOLD_LAW`; the firmware flies one
        law on all axes, see :func:`fly_set`).
    amplitude : float, optional
        Step, rad or m (default :data:`STEP_AMPLITUDE` of the axis).
    flown : Airframe, optional
        The vehicle actually flown (default ``airframe``): a perturbed vehicle under the
        nominal controller; it starts in its own hover.
    faults, seed : sequence of ScheduledFault, int
        Sensor and motor faults at simulated times from the step (a scenario file's
        :func:`fcu.faults.load_scenario`) and the seed of their random values (and of the
        instruments').
    navigation : NavigationSettings, optional
        Fly on the estimate of these instruments and filters (``SIM_ESTIMATOR`` 1); default
        the exact state.
    wind : WindSettings, optional
        The air (:mod:`plant.wind`, times from the step; turbulence seeded by ``seed``),
        acting through the drag of the airframe flown; default still air.

    Returns
    -------
    StepRun
        The deviation of ``axis`` from its start value (:func:`fcu.simulate.simulate_nonlinear_step`).

    All laws use the unit-DC prefilter.
    """
    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
    models = hover_axis_models(airframe)
    laws: dict[str, ControlLaw] = {}
    for a in AXES:
        if a == axis:
            laws[a] = build_law(law, entry, models[a], prefilter=True)
        else:
            held = (others or {}).get(a) or hold_gains(a, airframe)
            laws[a] = build_law(others_law, held, models[a], prefilter=True)
    step = STEP_AMPLITUDE[axis] if amplitude is None else amplitude
    return simulate_nonlinear_step(laws, airframe, axis, dt=dt, horizon_s=horizon_s, reference=step,
                                   altitude_m=ALTITUDE_M, flown=flown, faults=faults, seed=seed,
                                   navigation=navigation, wind=wind)


def fly_set(gains: GainSet, law: Law, axis: str, airframe: Airframe, *, dt: float,
            amplitude: float | None = None, horizon_s: float = 3.0,
            flown: Airframe | None = None, navigation: NavigationSettings | None = None,
            seed: int = 0, wind: WindSettings | None = None) -> StepRun:
    """A step of ``axis`` as the firmware flies the nonlinear set ``gains``: ``law`` on all four axes.

    ``dt`` in s, ``amplitude`` in rad or m (default :data:`STEP_AMPLITUDE`), from a settled hover;
    ``airframe``, ``flown``, ``navigation``, ``seed`` and ``wind`` as in :func:`fly_nonlinear`.
    """
    others = {a: gains.gains(law, a) for a in AXES}
    return fly_nonlinear(law, axis, gains.gains(law, axis), airframe, dt=dt, horizon_s=horizon_s,
                         others=others, others_law=law, amplitude=amplitude, flown=flown,
                         navigation=navigation, seed=seed, wind=wind)


def fly_hold(gains: GainSet, law: Law, airframe: Airframe, *, dt: float, horizon_s: float,
             faults: Sequence[ScheduledFault] = (), wind: WindSettings | None = None, seed: int = 0,
             flown: Airframe | None = None, navigation: NavigationSettings | None = None) -> HoldRun:
    """The hover at :data:`ALTITUDE_M` held by ``law`` on all four axes with the set's gains, disturbed.

    Every law is designed on ``airframe``'s hover models with the unit-DC prefilter, as
    the firmware flies the set (:func:`fly_set`). ``faults`` (times in s from the start of
    the hold), ``wind`` (its gust's start in s from the start), ``seed``, ``flown`` and
    ``navigation`` as in :func:`fly_nonlinear`; ``dt`` and ``horizon_s`` in s.

    Returns
    -------
    HoldRun
        Each axis's deviation from its setpoint (:func:`fcu.simulate.simulate_nonlinear_hold`).
    """
    models = hover_axis_models(airframe)
    laws: dict[str, ControlLaw] = {a: build_law(law, gains.gains(law, a), models[a], prefilter=True)
                                   for a in AXES}
    return simulate_nonlinear_hold(laws, airframe, dt=dt, horizon_s=horizon_s, altitude_m=ALTITUDE_M,
                                   flown=flown, faults=faults, wind=wind, seed=seed, navigation=navigation)


def trial(plant: PlantKind | str, law: Law, axis: str, gains: GainSet, *, dt: float, horizon_s: float,
          airframe: Airframe | None = None) -> Callable[[AxisGains], StepRun]:
    """The flight of a candidate entry of ``law`` on ``axis`` within ``gains``, as the firmware flies it.

    Parameters
    ----------
    plant : PlantKind or str
        ``paper``: :func:`fly_paper` on the axis's paper plant with the set's prefilter
        default; ``nonlinear``: :func:`fly_nonlinear` of the axis's step
        (:data:`STEP_AMPLITUDE`), the other axes flying ``law`` with the set's entries.
    law, axis : Law, str
        What the candidate is for.
    gains : GainSet
        The set the candidate belongs to.
    dt, horizon_s : float
        Loop period and run length, s.
    airframe : Airframe, optional
        The nonlinear plant's airframe (default ``plant/data/airframe.yaml``).

    Returns
    -------
    callable
        ``fly(entry) -> StepRun``.
    """
    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; expected one of {AXES}")
    if plant == PlantKind.PAPER:
        return partial(fly_paper, law, plant=paper_plants()[axis], prefilter=gains.prefilter, dt=dt,
                       horizon_s=horizon_s)
    if plant == PlantKind.NONLINEAR:
        others = {a: gains.gains(law, a) for a in AXES}
        return partial(fly_nonlinear, law, axis, airframe=airframe or load_airframe(), dt=dt,
                       horizon_s=horizon_s, others=others, others_law=law)
    raise ConfigError(f"unknown plant {plant!r}; expected one of {[str(k) for k in PlantKind]}")


def start_gains(law: Law, axis: str, af: Airframe) -> AxisGains:
    """Pole-placement start of ``law`` on ``axis`` of the nonlinear plant's hover linearisation,
    each gain of the law's schema (:attr:`fcu.laws.Law.gains`) set by what it is.

    The axis is a double integrator ``ÿ = b u`` (b = 1/I or 1/m) and ω =
    :data:`OMEGA_RADPS` (critically damped, fast enough for the §4 envelope). A loop on
    the error and its first and second derivatives (gain orders 0, 1, 2) with both
    poles at ``-ω`` has the gains ``ω²/b``, ``2ω/b`` and ``1/b`` (N m/rad, N m s/rad,
    N m s²/rad on the angles; N/m, N s/m, N s²/m on z).
    With an integral (order −1, PID) the poles are ``(s + ω)²(s + ω/10)``, the
    integral's zero next to the slow pole. LQR family: ``Q = diag(q1, q2)``, R = 1 gives
    ``K = (√q1, √(q2 + 2√q1/b))``; ``q1 = (ω²/b)²``, ``q2 = 2ω²/b²`` put both poles at
    ``-ω``; the outer gains (added to the LQR's) start at :data:`OUTER_START_FRACTION`
    of the gains above, so that the tuner, which scales each variable by its start,
    moves them on the axis's scale. Every derivative filter is
    :data:`DERIV_FILTER_RADPS`; no output limit.
    """
    b = float(hover_axis_models(af)[Axis(axis)].b[1, 0])
    w = OMEGA_RADPS
    by_order: dict[int, float]
    if any(g.order == -1 for g in law.gains):
        p = np.poly([-w, -w, -w / 10])
        by_order = {-1: float(p[3] / b), 0: float(p[2] / b), 1: float(p[1] / b)}
    else:
        f = OUTER_START_FRACTION if law.uses_lqr else 1.0
        by_order = {0: f * w * w / b, 1: f * 2.0 * w / b, 2: f / b}
    by_kind: dict[GainKind, GainValue] = {
        GainKind.FILTER: DERIV_FILTER_RADPS, GainKind.LIMIT: None,
        GainKind.Q_DIAG: ((w * w / b) ** 2, 2.0 * w * w / b**2), GainKind.R: 1.0}
    return AxisGains(law, {g.key: by_kind[g.kind] if g.order is None else by_order[g.order]
                           for g in law.gains})


def start_set(af: Airframe) -> GainSet:
    """All 24 pole-placement starts (:func:`start_gains`) as a ``nonlinear`` gain set (prefilter on)."""
    return GainSet("nonlinear", PlantKind.NONLINEAR, True,
                   {(law, axis): start_gains(law, axis, af) for law in Law for axis in AXES})


def hold_gains(axis: str, af: Airframe) -> AxisGains:
    """The PD gains the non-stepped axes fly by default in :func:`fly_nonlinear` (the PD start)."""
    return start_gains(Law.PD, axis, af)
