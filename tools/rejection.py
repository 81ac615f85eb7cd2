"""Disturbance rejection: a gust or a fault hits a vehicle holding still, graded against a spec.

Usage::

    python -m tools.rejection [--disturb gust[:N[:E[:DUR]]] | --disturb UNIT:TYPE[:INSTANCE[:THRUST]]]
                              [--clear-after S] [--law pd2-lqr] [--kdv 0.5] [--altitude 10] [--w20 0]
                              [--seed 0] [--spec FILE]

Two disturbances (:func:`parse_disturbance`), each with the flight that shows it:

* **a gust** (``gust:N:E:DUR``, default ``gust`` = 5 m/s from north for 2 s): a 1-cosine
  gust (:mod:`plant.wind`, ``SIM_WIND_GST_*``) blows through the drag ``--kdv``
  (``AF_KDV``, N/(m/s)) at the nonlinear quadcopter in **HOLD**. A horizontal gust moves
  the position, which only the outer position loop above the paper's laws corrects (the
  attitude and altitude laws alone would let the vehicle drift), so this flight is the
  firmware's (:class:`fcu.emulator.Emulator` in lockstep, no ground link): the offline
  rig flies the control core alone, without the outer loop. Graded: the **horizontal**
  and **vertical** distance from the position held at the gust's start, m.
* **a fault** (``UNIT:TYPE[:INSTANCE[:THRUST]]``, PX4's failure names, :mod:`fcu.faults`;
  e.g. ``motor:wrong:1:0.5``, motor 1 at half its thrust), cleared after
  ``--clear-after`` s (an ``ok`` of its unit; default: held to the end): the paper's four
  laws hold the hover on the **offline rig** (:func:`tools.flights.fly_hold`, the
  firmware's control core). Graded: each axis's deviation from its setpoint, **roll**,
  **pitch**, **yaw** in rad and **z** in m.

The vehicle holds for :data:`SETTLE_S` before the disturbance starts at t0. From t0,
for the spec's window, each graded deviation gives:

* **peak deviation**: its largest value and when it came (s after t0);
* **recovery time**: the time after t0 from which it stays within the spec's band until
  the end of the window (nan if it never does: a law without integral action keeps a
  steady error under a fault that persists).

``stepcmd --disturb`` flies the same disturbances over MAVLink against a running
vehicle and grades them here (:func:`grade_deviations`), from the vehicle's log for a
fault and from LOCAL_POSITION_NED for a gust.

The spec is YAML in the style of the step envelope (:func:`load_rejection_spec`): the
window, and a bound for any of the deviations its flight measures (units: rad for the
angles, m otherwise)::

    window_s: 5.0
    roll: {peak_max: 0.75, band: 0.0175, recovery_max_s: 1.5}
    z: {peak_max: 0.1, band: 0.02, recovery_max_s: 1.5}

The shipped specs are :meth:`RejectionSpec.gust` and :meth:`RejectionSpec.fault`.
Exit code 0 if every line passes, 1 if one fails, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from plant.config import get_float, load_yaml, refuse_unknown_keys
from plant.errors import ConfigError
from tools import cli

if TYPE_CHECKING:
    from fcu.faults import Fault, ScheduledFault

PROG = "python -m tools.rejection"
#: Loop rate of the offline flights, Hz.
RATE_HZ = 1000.0
#: Seconds of hold before the disturbance starts.
SETTLE_S = 2.0


class Quantity(Enum):
    """A graded deviation (its value is its name in a spec file)."""

    HORIZONTAL = "horizontal"  #: horizontal distance from the position held at t0, m
    VERTICAL = "vertical"  #: height difference from the position held at t0, m
    ROLL = "roll"  #: |roll − its setpoint|, rad
    PITCH = "pitch"  #: |pitch − its setpoint|, rad
    YAW = "yaw"  #: |yaw − its setpoint|, rad
    Z = "z"  #: |z − its setpoint|, m

    @property
    def unit(self) -> str:
        """``"rad"`` for the angles, ``"m"`` for the distances."""
        return "rad" if self in (Quantity.ROLL, Quantity.PITCH, Quantity.YAW) else "m"


#: What the HOLD flight of a gust measures, and what the hover hold of a fault measures.
POSITION_QUANTITIES = (Quantity.HORIZONTAL, Quantity.VERTICAL)
AXIS_QUANTITIES = (Quantity.ROLL, Quantity.PITCH, Quantity.YAW, Quantity.Z)
_BOUND_KEYS = ("peak_max", "band", "recovery_max_s")


@dataclass(frozen=True)
class Bound:
    """The bounds on one deviation.

    Attributes
    ----------
    peak_max : float
        Largest deviation allowed (rad or m, the quantity's unit).
    band : float
        The band the deviation must stay within once recovered (same unit).
    recovery_max_s : float
        Latest recovery allowed after the disturbance's start, s.
    """

    peak_max: float
    band: float
    recovery_max_s: float


@dataclass(frozen=True)
class RejectionSpec:
    """A disturbance-rejection spec: the window graded (s from the disturbance's start) and
    the bounds of the deviations graded, in :class:`Quantity` order."""

    window_s: float
    bounds: tuple[tuple[Quantity, Bound], ...]

    def bound(self, q: Quantity) -> Bound | None:
        """The bound of ``q`` (None: not graded)."""
        return dict(self.bounds).get(q)

    @classmethod
    def gust(cls) -> RejectionSpec:
        """The shipped spec of a gust in HOLD (met by the shipped gains in the default
        5 m/s, 2 s gust through a drag of 0.5 N/(m/s))."""
        return cls(15.0, ((Quantity.HORIZONTAL, Bound(1.0, 0.1, 8.0)),
                          (Quantity.VERTICAL, Bound(0.1, 0.05, 8.0))))

    @classmethod
    def fault(cls) -> RejectionSpec:
        """The shipped spec of a fault in the hover hold: back within 1° and 2 cm of the
        setpoint 1.5 s after the fault's start, with a peak below 0.75 rad and 0.1 m (met by
        the shipped nonlinear gains when motor 1 loses half its thrust for 0.5 s)."""
        att = Bound(0.75, math.radians(1.0), 1.5)
        return cls(5.0, ((Quantity.ROLL, att), (Quantity.PITCH, att), (Quantity.YAW, att),
                         (Quantity.Z, Bound(0.1, 0.02, 1.5))))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> RejectionSpec:
        """From the mapping of the module docstring; unknown keys are refused.

        Raises
        ------
        ConfigError
            A missing, unknown, non-numeric or non-positive value, or no bound at all,
            naming its key path.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        names = {q.value: q for q in Quantity}
        refuse_unknown_keys(data, {"window_s", *names}, where)
        bounds = []
        for name, q in names.items():
            if name not in data:
                continue
            sub = data[name]
            w = f"{where}.{name}"
            if not isinstance(sub, Mapping):
                raise ConfigError(f"{w}: expected a mapping of {', '.join(_BOUND_KEYS)}")
            refuse_unknown_keys(sub, set(_BOUND_KEYS), w)
            bounds.append((q, Bound(*(get_float(sub, k, w, lo=0.0, lo_open=True) for k in _BOUND_KEYS))))
        if not bounds:
            raise ConfigError(f"{where}: no deviation bounded; give one of {', '.join(names)}")
        return cls(get_float(data, "window_s", where, lo=0.0, lo_open=True), tuple(bounds))

    def check_measured(self, measured: Sequence[Quantity], flight: str) -> None:
        """Refuse a spec that bounds a deviation the flight does not measure (ConfigError)."""
        missing = [q.value for q, _ in self.bounds if q not in measured]
        if missing:
            raise ConfigError(f"the spec bounds {', '.join(missing)}, which {flight} does not measure "
                              f"(it measures {', '.join(q.value for q in measured)})")


def load_rejection_spec(path: str | Path) -> RejectionSpec:
    """The spec of a YAML file (module docstring), or :class:`ConfigError` naming the file."""
    return RejectionSpec.from_mapping(load_yaml(path), str(path))


# ----------------------------------------------------------------------------- disturbances
@dataclass(frozen=True)
class Gust:
    """A 1-cosine gust (:mod:`plant.wind`): peak from north and from east (m/s), length (s)."""

    north_mps: float = 5.0
    east_mps: float = 0.0
    duration_s: float = 2.0

    @property
    def text(self) -> str:
        """``"gust 5 m/s from north, 0 from east, 2 s"``."""
        return f"gust {self.north_mps:g} m/s from north, {self.east_mps:g} from east, {self.duration_s:g} s"


@dataclass(frozen=True)
class FaultHit:
    """A fault (:class:`fcu.faults.Fault`) and how long it lasts (s; None: to the end)."""

    fault: Fault
    clear_after_s: float | None = None

    @property
    def text(self) -> str:
        """``"motor 1 wrong (thrust 0.5) for 0.5 s"``."""
        return self.fault.text + ("" if self.clear_after_s is None else f" for {self.clear_after_s:g} s")

    def scenario(self, t0_s: float) -> tuple[ScheduledFault, ...]:
        """The fault at ``t0_s`` and, if it is cleared, its unit's ``ok`` after it (simulated s)."""
        from fcu.faults import FailureType, Fault, ScheduledFault

        hit = (ScheduledFault(t0_s, self.fault),)
        if self.clear_after_s is None:
            return hit
        ok = Fault(self.fault.unit, FailureType.OK, self.fault.instance)
        return (*hit, ScheduledFault(t0_s + self.clear_after_s, ok))


Disturbance = Gust | FaultHit


def parse_disturbance(text: str, clear_after_s: float | None = None) -> Disturbance:
    """``gust[:N[:E[:DUR]]]`` or ``UNIT:TYPE[:INSTANCE[:THRUST]]`` (PX4's failure names).

    ``clear_after_s``: a fault's length (s, > 0; None: held); refused for a gust.

    Raises
    ------
    ConfigError
        A malformed text, a value out of range, a fault the nonlinear plant cannot have.

    Examples
    --------
    >>> parse_disturbance("gust:3:1")
    Gust(north_mps=3.0, east_mps=1.0, duration_s=2.0)
    >>> parse_disturbance("motor:wrong:1:0.5", 0.5).text
    'motor 1 wrong (thrust 0.5) for 0.5 s'
    """
    from fcu.faults import parse_scenario

    parts = text.strip().split(":")
    if parts[0].lower() == "gust":
        if clear_after_s is not None:
            raise ConfigError("a gust has its own length (gust:N:E:DUR); --clear-after is for a fault")
        if len(parts) > 4:
            raise ConfigError(f"expected gust[:N[:E[:DUR]]], got {text!r}")
        try:
            values = [float(p) for p in parts[1:]]
        except ValueError:
            raise ConfigError(f"gust: N, E and DUR must be numbers (m/s, m/s, s), got {text!r}") from None
        gust = Gust(*values)
        if not all(math.isfinite(v) for v in values) or not gust.duration_s > 0.0:
            raise ConfigError(f"gust: finite speeds and a positive length are needed, got {text!r}")
        return gust
    if not 2 <= len(parts) <= 4:
        raise ConfigError(f"expected gust[:N[:E[:DUR]]] or UNIT:TYPE[:INSTANCE[:THRUST]], got {text!r}")
    if clear_after_s is not None and not (math.isfinite(clear_after_s) and clear_after_s > 0.0):
        raise ConfigError(f"--clear-after must be a positive number of seconds, got {clear_after_s!r}")
    item: dict[str, Any] = {"at": 0.0, "unit": parts[0], "type": parts[1]}
    try:
        if len(parts) > 2:
            item["instance"] = int(parts[2])
        if len(parts) > 3:
            item["thrust"] = float(parts[3])
    except ValueError:
        raise ConfigError(f"a fault's INSTANCE is an integer and its THRUST a number, got {text!r}") from None
    (scheduled,) = parse_scenario({"faults": [item]}, "--disturb")
    return FaultHit(scheduled.fault, clear_after_s)


# ---------------------------------------------------------------------------------- grading
@dataclass(frozen=True)
class Rejection:
    """How one deviation rejected the disturbance (times in s after its start; peak in rad or m)."""

    peak: float
    peak_t_s: float
    recovery_s: float


def rejection_metrics(t_s: Sequence[float] | np.ndarray, deviation: Sequence[float] | np.ndarray,
                      band: float) -> Rejection:
    """Peak and recovery of a deviation sampled at ``t_s`` (s from the disturbance's start, from 0).

    The recovery time is the first sample time after which every sample is within
    ``band``; nan if the last sample is outside it.

    Examples
    --------
    >>> r = rejection_metrics([0.0, 1.0, 2.0, 3.0, 4.0], [0.0, 0.5, 0.2, 0.05, 0.01], 0.1)
    >>> r.peak, r.peak_t_s, r.recovery_s
    (0.5, 1.0, 3.0)
    """
    t = np.asarray(t_s, dtype=float)
    d = np.asarray(deviation, dtype=float)
    if t.size == 0 or t.size != d.size:
        raise ConfigError(f"need as many times as deviations (at least one), got {t.size} and {d.size}")
    if not np.all(np.isfinite(d)):
        raise ConfigError("a deviation is not finite (the flight diverged)")
    k = int(np.argmax(d))
    outside = np.flatnonzero(d > band)
    if outside.size == 0:
        recovery = float(t[0])
    elif outside[-1] == d.size - 1:
        recovery = math.nan
    else:
        recovery = float(t[outside[-1] + 1])
    return Rejection(float(d[k]), float(t[k]), recovery)


@dataclass(frozen=True)
class RejectionRun:
    """The deviations of a disturbed flight from the disturbance's start over the window.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Times after the disturbance's start, s (from 0).
    deviations : tuple of (Quantity, ndarray of shape (n,))
        Each measured deviation (rad or m, >= 0).
    """

    t_s: np.ndarray
    deviations: tuple[tuple[Quantity, np.ndarray], ...]

    def deviation(self, q: Quantity) -> np.ndarray:
        """The samples of ``q`` (KeyError if not measured)."""
        return dict(self.deviations)[q]


def grade_deviations(run: RejectionRun, spec: RejectionSpec) -> list[tuple[str, bool, str, Rejection]]:
    """One ``(name, passed, detail, metrics)`` per bound line of ``spec`` (two per deviation bounded).

    Raises
    ------
    ConfigError
        The spec bounds a deviation the run does not measure.
    """
    spec.check_measured([q for q, _ in run.deviations], "this flight")
    lines = []
    for q, b in spec.bounds:
        r = rejection_metrics(run.t_s, run.deviation(q), b.band)
        u = q.unit
        lines.append((f"{q.value} peak < {b.peak_max:g} {u}", r.peak < b.peak_max,
                      f"{r.peak:.4g} {u} at {r.peak_t_s:.3f} s", r))
        ok = math.isfinite(r.recovery_s) and r.recovery_s <= b.recovery_max_s
        shown = "never within the window" if math.isnan(r.recovery_s) else f"{r.recovery_s:.3f} s"
        lines.append((f"{q.value} within ±{b.band:.4g} {u} by {b.recovery_max_s:g} s", ok, shown, r))
    return lines


def position_deviations(t_s: np.ndarray, xyz_m: np.ndarray) -> RejectionRun:
    """The horizontal and vertical deviations of positions ``xyz_m`` (shape (n, 3), m, any
    right-handed frame with z vertical) from the first, at ``t_s`` (s from the start)."""
    p = np.asarray(xyz_m, dtype=float)
    return RejectionRun(np.asarray(t_s, dtype=float) - float(t_s[0]),
                        ((Quantity.HORIZONTAL, np.hypot(p[:, 0] - p[0, 0], p[:, 1] - p[0, 1])),
                         (Quantity.VERTICAL, np.abs(p[:, 2] - p[0, 2]))))


def axis_deviations(t_s: np.ndarray, deviation: np.ndarray) -> RejectionRun:
    """The deviations of the four axes (``deviation``: output − setpoint, shape (n, 4), roll,
    pitch, yaw in rad and z in m) as absolute values, at ``t_s`` (s from the start)."""
    d = np.abs(np.asarray(deviation, dtype=float))
    return RejectionRun(np.asarray(t_s, dtype=float) - float(t_s[0]),
                        tuple((q, d[:, i]) for i, q in enumerate(AXIS_QUANTITIES)))


# --------------------------------------------------------------------------- offline flights
def fly_gust(gust: Gust = Gust(), *, law: str = "pd2-lqr", kdv: float = 0.5, altitude_m: float = 10.0,
             w20_mps: float = 0.0, seed: int = 0, window_s: float = 15.0) -> RejectionRun:
    """Fly ``gust`` in HOLD (module docstring); the deviations from its start for ``window_s`` s.

    Raises
    ------
    ConfigError
        An unknown law, or a value the parameters refuse (out of range).
    """
    from fcu.emulator import Emulator, ScriptedCommand
    from fcu.firmware import Firmware
    from fcu.gains import default_gain_set
    from fcu.laws import Law
    from fcu.loop import LoopConfig
    from fcu.modes import FlightMode
    from fcu.paramvalues import ParamValues
    from fcu.vehicle import NonlinearVehicle
    from plant.airframe import load_airframe
    from plant.quadcopter import hover_state

    if not (math.isfinite(altitude_m) and altitude_m > 0.0):
        raise ConfigError(f"--altitude must be a positive height in m, got {altitude_m!r}")
    values = ParamValues.from_gains(default_gain_set("nonlinear"), load_airframe()).with_values({
        "FCU_LAW": int(Law.parse(law)), "AF_KDV": kdv, "SIM_WIND_W20": w20_mps,
        "SIM_WIND_GST_N": gust.north_mps, "SIM_WIND_GST_E": gust.east_mps, "SIM_WIND_GST_T0": SETTLE_S,
        "SIM_WIND_GST_DUR": gust.duration_s})
    fw = Firmware(values, "nonlinear")
    dt = 1.0 / RATE_HZ
    vehicle = NonlinearVehicle(fw.airframe, dt, hover_state(fw.airframe, z_m=altitude_m), seed=seed)
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.AUTO_LOITER)))
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), script=script, vehicle=vehicle, seed=seed)
    k0 = round(SETTLE_S * RATE_HZ)
    n = round(window_s * RATE_HZ) + 1
    for _ in range(k0):
        emu.tick()
    xyz = np.empty((n, 3))
    for k in range(n):
        s = vehicle.kinematics()
        xyz[k] = (s.x_m, s.y_m, s.z_m)
        emu.tick()
    if fw.mode is not FlightMode.AUTO_LOITER:
        raise ConfigError(f"the vehicle left HOLD during the gust ({fw.mode.name})")
    return position_deviations(np.arange(n) * dt, xyz)


def fly_fault(hit: FaultHit, *, law: str = "pd2-lqr", kdv: float = 0.0, w20_mps: float = 0.0,
              seed: int = 0, window_s: float = 5.0) -> RejectionRun:
    """Hold the hover on the offline rig with the shipped nonlinear gains of ``law``, the fault
    hitting at :data:`SETTLE_S`; the four axes' deviations from its start for ``window_s`` s.

    ``kdv`` (N/(m/s)) and ``w20_mps`` (Dryden turbulence, seeded by ``seed``, as the fault's
    random values) add the air; ``seed`` also seeds the fault's random values.

    Raises
    ------
    ConfigError
        An unknown law, a bad value; :class:`plant.errors.SimulationError` if it diverged.
    """
    from dataclasses import replace

    from fcu.gains import default_gain_set
    from fcu.laws import Law
    from plant.airframe import load_airframe
    from plant.wind import WindSettings
    from tools.flights import fly_hold

    if not (math.isfinite(kdv) and kdv >= 0.0) or not (math.isfinite(w20_mps) and w20_mps >= 0.0):
        raise ConfigError(f"--kdv and --w20 must be numbers >= 0, got {kdv!r} and {w20_mps!r}")
    af = load_airframe()
    flown = replace(af, linear_drag_nspm=kdv) if kdv else None
    dt = 1.0 / RATE_HZ
    run = fly_hold(default_gain_set("nonlinear"), Law.parse(law), af, dt=dt, horizon_s=SETTLE_S + window_s,
                   faults=hit.scenario(SETTLE_S), wind=WindSettings(w20_mps=w20_mps) if w20_mps else None,
                   seed=seed, flown=flown)
    k0 = round(SETTLE_S * RATE_HZ)
    return axis_deviations(run.t_s[k0:], run.deviation[k0:])


def default_spec(disturbance: Disturbance) -> RejectionSpec:
    """The shipped spec of a disturbance's kind."""
    return RejectionSpec.gust() if isinstance(disturbance, Gust) else RejectionSpec.fault()


def main(argv: list[str] | None = None) -> int:
    """Entry point: fly, print the grades, exit 0 (pass), 1 (fail) or 2 (bad input)."""
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--disturb", default="gust", metavar="WHAT",
                   help="gust[:N[:E[:DUR]]] (m/s from north, from east, s; default gust = 5:0:2) or a fault "
                        "UNIT:TYPE[:INSTANCE[:THRUST]] (e.g. motor:wrong:1:0.5)")
    p.add_argument("--clear-after", type=float, metavar="S", help="a fault's length, s (default: held)")
    p.add_argument("--law", default="pd2-lqr", help="control law (pid, pd, lqr, p-lqr, pd-lqr, pd2-lqr)")
    p.add_argument("--kdv", type=float, metavar="K",
                   help="drag AF_KDV, N/(m/s) (default 0.5 for a gust, 0 for a fault)")
    p.add_argument("--altitude", type=float, default=10.0, metavar="M", help="a gust's hold height, m (10)")
    p.add_argument("--w20", type=float, default=0.0, metavar="M_S",
                   help="Dryden turbulence SIM_WIND_W20, m/s (0: none)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the turbulence and of a fault's random values (0)")
    p.add_argument("--spec", type=Path, metavar="FILE", help="rejection spec YAML (default: the shipped)")

    def body() -> int:
        args = p.parse_args(argv)
        if args.seed < 0:
            raise cli.UsageError(f"--seed must be a non-negative integer, got {args.seed}")
        disturbance = parse_disturbance(args.disturb, args.clear_after)
        spec = default_spec(disturbance) if args.spec is None else load_rejection_spec(args.spec)
        if isinstance(disturbance, Gust):
            spec.check_measured(POSITION_QUANTITIES, "a gust's HOLD flight")
            kdv = 0.5 if args.kdv is None else args.kdv
            run = fly_gust(disturbance, law=args.law, kdv=kdv, altitude_m=args.altitude, w20_mps=args.w20,
                           seed=args.seed, window_s=spec.window_s)
            where = f"HOLD at {args.altitude:g} m"
        else:
            spec.check_measured(AXIS_QUANTITIES, "a fault's hover hold")
            kdv = 0.0 if args.kdv is None else args.kdv
            run = fly_fault(disturbance, law=args.law, kdv=kdv, w20_mps=args.w20, seed=args.seed,
                            window_s=spec.window_s)
            where = "hover hold on the offline rig"
        lines = grade_deviations(run, spec)
        print(f"{disturbance.text}, drag {kdv:g} N/(m/s), {where}, law {args.law}; "
              f"window {spec.window_s:g} s from its start")
        for name, ok, detail, _ in lines:
            print(f"  {'PASS' if ok else 'FAIL'}  {name:<36} {detail}")
        return 0 if all(ok for _, ok, _, _ in lines) else 1

    return cli.run(PROG, body)


if __name__ == "__main__":
    raise SystemExit(main())
