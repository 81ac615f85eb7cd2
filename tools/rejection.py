"""Disturbance rejection on the nonlinear plant: a gust flown in HOLD, graded against a spec.

Usage::

    python -m tools.rejection [--law pd2-lqr] [--gust-n 5] [--gust-e 0] [--gust-dur 2]
                              [--kdv 0.5] [--altitude 10] [--w20 0] [--seed 0] [--spec FILE]

The firmware (its outer loop: a horizontal gust moves the position, which only the
position loop above the paper's laws corrects; the attitude and altitude laws alone
would let the vehicle drift) flies the nonlinear quadcopter in HOLD at ``--altitude``,
in lockstep without a ground link, through :class:`fcu.emulator.Emulator`. The vehicle
starts hovering, holds for :data:`SETTLE_S`, then a 1-cosine gust (:mod:`plant.wind`,
``SIM_WIND_GST_*``, peak ``--gust-n`` / ``--gust-e`` m/s from north / east, length
``--gust-dur`` s) blows through the drag ``--kdv`` (``AF_KDV``, N/(m/s)). Optional
Dryden turbulence (``--w20``, seeded by ``--seed``).

Graded from the gust's start t0, against the position held at t0, for the spec's window:

* **peak deviation**: the largest horizontal distance ``|p_xy(t) − p_xy(t0)|`` (m) and
  the largest height error ``|z(t) − z(t0)|`` (m), with their times after t0;
* **recovery time**: the time after t0 from which the deviation stays within the
  spec's band until the end of the window (nan if it never does).

The spec is YAML in the style of the step envelope (:func:`load_rejection_spec`)::

    window_s: 15.0
    horizontal: {peak_max_m: 1.0, band_m: 0.1, recovery_max_s: 8.0}
    vertical: {peak_max_m: 0.1, band_m: 0.05, recovery_max_s: 8.0}

Exit code 0 if every line passes, 1 if one fails, 2 on bad input (one line on stderr).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from plant.config import get_float, get_mapping, load_yaml
from plant.errors import ConfigError
from tools import cli

PROG = "python -m tools.rejection"
#: Loop rate of the flight, Hz.
RATE_HZ = 1000.0
#: Seconds of HOLD before the gust starts.
SETTLE_S = 2.0


@dataclass(frozen=True)
class AxisBound:
    """The bounds on one deviation (horizontal or vertical).

    Attributes
    ----------
    peak_max_m : float
        Largest deviation allowed, m.
    band_m : float
        The band the deviation must stay within once recovered, m.
    recovery_max_s : float
        Latest recovery allowed after the gust's start, s.
    """

    peak_max_m: float
    band_m: float
    recovery_max_s: float


@dataclass(frozen=True)
class RejectionSpec:
    """A disturbance-rejection spec: the window graded and a bound per deviation."""

    window_s: float
    horizontal: AxisBound
    vertical: AxisBound

    @classmethod
    def default(cls) -> RejectionSpec:
        """The shipped spec (what the shipped gains meet in the default 5 m/s, 2 s gust)."""
        return cls(15.0, AxisBound(1.0, 0.1, 8.0), AxisBound(0.1, 0.05, 8.0))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], where: str) -> RejectionSpec:
        """From the mapping of the module docstring; unknown keys are refused.

        Raises
        ------
        ConfigError
            A missing, unknown, non-numeric or non-positive value, naming its key path.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(data).__name__}")
        _refuse_unknown(data, {"window_s", "horizontal", "vertical"}, where)
        bounds = []
        for name in ("horizontal", "vertical"):
            sub = get_mapping(data, name, where)
            w = f"{where}.{name}"
            _refuse_unknown(sub, {"peak_max_m", "band_m", "recovery_max_s"}, w)
            bounds.append(AxisBound(*(get_float(sub, k, w, lo=0.0, lo_open=True)
                                      for k in ("peak_max_m", "band_m", "recovery_max_s"))))
        return cls(get_float(data, "window_s", where, lo=0.0, lo_open=True), bounds[0], bounds[1])


def _refuse_unknown(data: Mapping[str, Any], known: set[str], where: str) -> None:
    unknown = sorted(set(map(str, data)) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)}; "
                          f"expected {', '.join(sorted(known))}")


def load_rejection_spec(path: str | Path) -> RejectionSpec:
    """The spec of a YAML file (module docstring), or :class:`ConfigError` naming the file."""
    return RejectionSpec.from_mapping(load_yaml(path), str(path))


@dataclass(frozen=True)
class Rejection:
    """How one deviation rejected the gust (times in s after the gust's start, deviations in m)."""

    peak_m: float
    peak_t_s: float
    recovery_s: float


def rejection_metrics(t_s: Sequence[float] | np.ndarray, deviation_m: Sequence[float] | np.ndarray,
                      band_m: float) -> Rejection:
    """Peak and recovery of a deviation sampled at ``t_s`` (s from the gust's start, from 0).

    The recovery time is the first sample time after which every sample is within
    ``band_m``; nan if the last sample is outside it.

    Examples
    --------
    >>> r = rejection_metrics([0.0, 1.0, 2.0, 3.0, 4.0], [0.0, 0.5, 0.2, 0.05, 0.01], 0.1)
    >>> r.peak_m, r.peak_t_s, r.recovery_s
    (0.5, 1.0, 3.0)
    """
    t = np.asarray(t_s, dtype=float)
    d = np.asarray(deviation_m, dtype=float)
    if t.size == 0 or t.size != d.size:
        raise ConfigError(f"need as many times as deviations (at least one), got {t.size} and {d.size}")
    k = int(np.argmax(d))
    outside = np.flatnonzero(d > band_m)
    if outside.size == 0:
        recovery = float(t[0])
    elif outside[-1] == d.size - 1:
        recovery = math.nan
    else:
        recovery = float(t[outside[-1] + 1])
    return Rejection(float(d[k]), float(t[k]), recovery)


@dataclass(frozen=True)
class GustFlight:
    """A graded gust: times from the gust's start and the two deviations, with their grades."""

    t_s: np.ndarray
    horizontal_m: np.ndarray
    vertical_m: np.ndarray
    horizontal: Rejection
    vertical: Rejection


def fly_gust(*, law: str = "pd2-lqr", gust_n_mps: float = 5.0, gust_e_mps: float = 0.0,
             gust_s: float = 2.0, kdv: float = 0.5, altitude_m: float = 10.0, w20_mps: float = 0.0,
             seed: int = 0, spec: RejectionSpec | None = None) -> GustFlight:
    """Fly the gust in HOLD (module docstring) and grade it against ``spec`` (default the shipped).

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

    spec = RejectionSpec.default() if spec is None else spec
    if not (math.isfinite(altitude_m) and altitude_m > 0.0):
        raise ConfigError(f"--altitude must be a positive height in m, got {altitude_m!r}")
    values = ParamValues.from_gains(default_gain_set("nonlinear"), load_airframe()).with_values({
        "FCU_LAW": int(Law.parse(law)), "AF_KDV": kdv, "SIM_WIND_W20": w20_mps,
        "SIM_WIND_GST_N": gust_n_mps, "SIM_WIND_GST_E": gust_e_mps, "SIM_WIND_GST_T0": SETTLE_S,
        "SIM_WIND_GST_DUR": gust_s})
    fw = Firmware(values, "nonlinear")
    dt = 1.0 / RATE_HZ
    vehicle = NonlinearVehicle(fw.airframe, dt, hover_state(fw.airframe, z_m=altitude_m), seed=seed)
    script = (ScriptedCommand(0.0, lambda f: f.arm()),
              ScriptedCommand(0.0, lambda f: f.set_mode(FlightMode.AUTO_LOITER)))
    emu = Emulator(fw, LoopConfig(rate_hz=RATE_HZ, speedup=None), script=script, vehicle=vehicle, seed=seed)
    k0 = round(SETTLE_S * RATE_HZ)
    n = round(spec.window_s * RATE_HZ) + 1
    for _ in range(k0):
        emu.tick()
    s0 = vehicle.kinematics()
    xyz = np.empty((n, 3))
    for k in range(n):
        s = vehicle.kinematics()
        xyz[k] = (s.x_m, s.y_m, s.z_m)
        emu.tick()
    if fw.mode is not FlightMode.AUTO_LOITER:
        raise ConfigError(f"the vehicle left HOLD during the gust ({fw.mode.name})")
    t = np.arange(n) * dt
    horizontal = np.hypot(xyz[:, 0] - s0.x_m, xyz[:, 1] - s0.y_m)
    vertical = np.abs(xyz[:, 2] - s0.z_m)
    return GustFlight(t, horizontal, vertical, rejection_metrics(t, horizontal, spec.horizontal.band_m),
                      rejection_metrics(t, vertical, spec.vertical.band_m))


def grade(flight: GustFlight, spec: RejectionSpec) -> list[tuple[str, bool, str]]:
    """One ``(name, passed, detail)`` per bound of ``spec``."""
    lines = []
    for name, r, b in (("horizontal", flight.horizontal, spec.horizontal),
                       ("vertical", flight.vertical, spec.vertical)):
        lines.append((f"{name} peak < {b.peak_max_m:g} m", r.peak_m < b.peak_max_m,
                      f"{r.peak_m:.3f} m at {r.peak_t_s:.2f} s"))
        ok = math.isfinite(r.recovery_s) and r.recovery_s <= b.recovery_max_s
        shown = "never within the window" if math.isnan(r.recovery_s) else f"{r.recovery_s:.2f} s"
        lines.append((f"{name} within ±{b.band_m:g} m by {b.recovery_max_s:g} s", ok, shown))
    return lines


def main(argv: list[str] | None = None) -> int:
    """Entry point: fly, print the grades, exit 0 (pass), 1 (fail) or 2 (bad input)."""
    p = cli.Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--law", default="pd2-lqr", help="control law (pid, pd, lqr, p-lqr, pd-lqr, pd2-lqr)")
    p.add_argument("--gust-n", type=float, default=5.0, metavar="M_S", help="gust peak from north, m/s (5)")
    p.add_argument("--gust-e", type=float, default=0.0, metavar="M_S", help="gust peak from east, m/s (0)")
    p.add_argument("--gust-dur", type=float, default=2.0, metavar="S", help="gust length, s (2)")
    p.add_argument("--kdv", type=float, default=0.5, metavar="K", help="drag AF_KDV, N/(m/s) (0.5)")
    p.add_argument("--altitude", type=float, default=10.0, metavar="M", help="hold height, m (10)")
    p.add_argument("--w20", type=float, default=0.0, metavar="M_S",
                   help="Dryden turbulence SIM_WIND_W20, m/s (0: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the turbulence (0)")
    p.add_argument("--spec", type=Path, metavar="FILE", help="rejection spec YAML (default: the shipped)")

    def body() -> int:
        args = p.parse_args(argv)
        if args.seed < 0:
            raise cli.UsageError(f"--seed must be a non-negative integer, got {args.seed}")
        if not (math.isfinite(args.gust_dur) and args.gust_dur > 0.0):
            raise cli.UsageError(f"--gust-dur must be a positive number of seconds, got {args.gust_dur}")
        spec = RejectionSpec.default() if args.spec is None else load_rejection_spec(args.spec)
        flight = fly_gust(law=args.law, gust_n_mps=args.gust_n, gust_e_mps=args.gust_e, gust_s=args.gust_dur,
                          kdv=args.kdv, altitude_m=args.altitude, w20_mps=args.w20, seed=args.seed, spec=spec)
        lines = grade(flight, spec)
        print(f"gust {args.gust_n:g} m/s from north, {args.gust_e:g} from east, {args.gust_dur:g} s, "
              f"drag {args.kdv:g} N/(m/s), HOLD at {args.altitude:g} m, law {args.law}; "
              f"window {spec.window_s:g} s from the gust's start")
        for name, ok, detail in lines:
            print(f"  {'PASS' if ok else 'FAIL'}  {name:<34} {detail}")
        return 0 if all(ok for _, ok, _ in lines) else 1

    return cli.run(PROG, body)


if __name__ == "__main__":
    raise SystemExit(main())
