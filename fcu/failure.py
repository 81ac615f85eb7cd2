"""The failure detector: attitude or body rates beyond their limits for a set time (PX4-like).

PX4's failure detector flags an *attitude failure* when roll or pitch stays beyond
``FD_FAIL_R`` / ``FD_FAIL_P`` (degrees; PX4's default 60, ours 90, above the overshoot
of the 1 rad tuning step) for ``FD_FAIL_R_TTRI`` / ``FD_FAIL_P_TTRI`` seconds; in the
air that terminates the flight, on the ground it disarms (PX4's lockdown).
:class:`FailureDetector` does the same, and adds a body-rate check PX4 does not have:
any of the roll, pitch or yaw rates beyond ``FD_FAIL_RATE`` (deg/s) for
``FD_FAIL_RATE_T`` seconds (a vehicle tumbling in HOLD while its angles wrap keeps
inside the attitude limits half of the time; its rates do not). A limit of 0 disables
its check, as in PX4.

Pure logic, explicit ``dt``: :meth:`FailureDetector.update` takes the measured angles
and rates and the time ``dt`` since its last call, and returns the :class:`Failure`
that fires, if any. The firmware calls it every ``fcu.firmware.FD_CHECK_PERIOD_S``
(10 ms) of simulated time, so trigger times are met to within that; when everything is
within limits a call is a handful of float comparisons. A timer advances only while
its limit is exceeded and restarts when the value is back inside.

What the firmware does about a failure (:mod:`fcu.firmware`) is chosen by
``FD_FAIL_ACT`` (:class:`FailureAction`, PX4's failsafe-action encoding): on the ground
it always disarms; in the air 5 terminates the flight (motors off), 3 switches to LAND,
0 only reports. A failure that is not a limit — a non-finite or divergent law output
(checked every tick, :data:`U_MAX`) or measured yaw or altitude (:data:`Y_MAX`), or the
vehicle's physics failing — always terminates: there is nothing left to fly with. Each
failure is an event (STATUSTEXT, CRITICAL) and a count (:class:`FailureCounts`,
:attr:`fcu.firmware.Firmware.failures`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum, IntEnum

#: A law output beyond this magnitude (any unit of u) counts as divergent; no stable,
#: in-range loop comes near it (the largest shipped commands are ~1e3).
U_MAX = 1e15
#: A measured output (rad or m) beyond this magnitude counts as divergent.
Y_MAX = 1e9
#: Squares, so that one comparison of a sum of squares checks four values (and is False
#: for NaN and infinity).
U_MAX_SQ = U_MAX * U_MAX
Y_MAX_SQ = Y_MAX * Y_MAX


class FailureKind(Enum):
    """What failed (the keys of :class:`FailureCounts`)."""

    ATTITUDE = "attitude"
    """Roll or pitch beyond ``FD_FAIL_R`` / ``FD_FAIL_P`` for its trigger time."""
    RATE = "rate"
    """A body rate beyond ``FD_FAIL_RATE`` for ``FD_FAIL_RATE_T``."""
    NUMERIC = "numeric"
    """A law output or measurement non-finite or beyond :data:`U_MAX` / :data:`Y_MAX`."""
    VEHICLE = "vehicle"
    """The vehicle's physics raised (a diverged plant); the emulator reports it."""


class FailureAction(IntEnum):
    """``FD_FAIL_ACT``: what an attitude or rate failure does in the air (PX4's encoding of
    failsafe actions, as ``NAV_DLL_ACT``); on the ground a failure always disarms."""

    WARN = 0
    """Report only."""
    LAND = 3
    """Switch to AUTO.LAND (a second failure while landing terminates)."""
    TERMINATE = 5
    """Flight termination: motors off, disarmed."""


@dataclass(frozen=True)
class Failure:
    """One failure that fired.

    Attributes
    ----------
    kind : FailureKind
        What failed.
    text : str
        One line for the operator (``"roll 75 deg beyond FD_FAIL_R 60 deg for 0.3 s"``).
    """

    kind: FailureKind
    text: str


@dataclass(frozen=True)
class FailureCounts:
    """How many failures of each kind fired since start (replaced on each failure)."""

    attitude: int = 0
    rate: int = 0
    numeric: int = 0
    vehicle: int = 0

    @property
    def total(self) -> int:
        """All kinds together."""
        return self.attitude + self.rate + self.numeric + self.vehicle

    def add(self, kind: FailureKind) -> FailureCounts:
        """These counts with one more of ``kind``."""
        name = kind.value
        return dataclasses.replace(self, **{name: getattr(self, name) + 1})


@dataclass(frozen=True)
class DetectorSettings:
    """The detector's limits, in SI units (``math.inf``: that check is off).

    Attributes
    ----------
    roll_max_rad, pitch_max_rad : float
        Attitude limits (``FD_FAIL_R``, ``FD_FAIL_P``), rad.
    roll_time_s, pitch_time_s : float
        How long beyond them before a failure (``FD_FAIL_R_TTRI``, ``FD_FAIL_P_TTRI``), s.
    rate_max_radps : float
        Body-rate limit on roll, pitch and yaw (``FD_FAIL_RATE``), rad/s.
    rate_time_s : float
        How long beyond it before a failure (``FD_FAIL_RATE_T``), s.
    action : FailureAction
        What a limit failure does in the air (``FD_FAIL_ACT``).
    """

    roll_max_rad: float = math.radians(90.0)
    pitch_max_rad: float = math.radians(90.0)
    roll_time_s: float = 0.3
    pitch_time_s: float = 0.3
    rate_max_radps: float = math.radians(1500.0)
    rate_time_s: float = 0.3
    action: FailureAction = FailureAction.TERMINATE

    @classmethod
    def from_params(cls, get: Callable[[str], float]) -> DetectorSettings:
        """The settings of the ``FD_*`` parameters (degrees at the edge, 0 = off)."""

        def limit(name: str) -> float:
            deg = float(get(name))
            return math.inf if deg <= 0.0 else math.radians(deg)

        return cls(limit("FD_FAIL_R"), limit("FD_FAIL_P"), float(get("FD_FAIL_R_TTRI")),
                   float(get("FD_FAIL_P_TTRI")), limit("FD_FAIL_RATE"), float(get("FD_FAIL_RATE_T")),
                   FailureAction(int(get("FD_FAIL_ACT"))))


class FailureDetector:
    """Attitude and rate limits held for a trigger time (see the module docstring).

    Parameters
    ----------
    settings : DetectorSettings
        The limits; :meth:`configure` replaces them (the timers keep running).

    Examples
    --------
    >>> det = FailureDetector(DetectorSettings(roll_time_s=0.02))
    >>> [det.update(1.7, 0.0, 0.0, 0.0, 0.0, 0.01) for _ in range(2)][-1].text
    'roll 97 deg beyond FD_FAIL_R 90 deg for 0.02 s'
    """

    __slots__ = ("_pitch_max", "_pitch_s", "_rate_max", "_rate_s", "_roll_max", "_roll_s", "_timing",
                 "settings")

    def __init__(self, settings: DetectorSettings) -> None:
        self.configure(settings)
        self.reset()

    def configure(self, settings: DetectorSettings) -> None:
        """Use ``settings`` from the next :meth:`update` on."""
        self.settings = settings
        self._roll_max = settings.roll_max_rad
        self._pitch_max = settings.pitch_max_rad
        self._rate_max = settings.rate_max_radps

    def reset(self) -> None:
        """Restart every timer (on arming, and after a failure fired)."""
        self._roll_s = self._pitch_s = self._rate_s = 0.0
        self._timing = False

    def update(self, roll_rad: float, pitch_rad: float, roll_rate_radps: float, pitch_rate_radps: float,
               yaw_rate_radps: float, dt: float) -> Failure | None:
        """One check: the measured angles (rad) and body rates (rad/s), ``dt`` s after the last.

        Returns
        -------
        Failure or None
            The failure whose limit has now been exceeded for its whole trigger time
            (the timers then restart), or None. NaN counts as beyond every limit.
        """
        lr, lp, lw = self._roll_max, self._pitch_max, self._rate_max
        if (-lr <= roll_rad <= lr and -lp <= pitch_rad <= lp and -lw <= roll_rate_radps <= lw
                and -lw <= pitch_rate_radps <= lw and -lw <= yaw_rate_radps <= lw):
            if self._timing:  # back inside every limit: restart the timers
                self.reset()
            return None
        return self._beyond(roll_rad, pitch_rad, roll_rate_radps, pitch_rate_radps, yaw_rate_radps, dt)

    def _beyond(self, roll: float, pitch: float, p: float, q: float, r: float, dt: float) -> Failure | None:
        """Some limit is exceeded: advance its timer (restart the others) and fire when due."""
        s = self.settings
        self._timing = True
        self._roll_s = self._roll_s + dt if not -self._roll_max <= roll <= self._roll_max else 0.0
        self._pitch_s = self._pitch_s + dt if not -self._pitch_max <= pitch <= self._pitch_max else 0.0
        lw = self._rate_max
        rate_out = not (-lw <= p <= lw and -lw <= q <= lw and -lw <= r <= lw)
        self._rate_s = self._rate_s + dt if rate_out else 0.0
        # A timer of k·dt is compared with a small allowance: the trigger time is a whole
        # number of ticks, and k additions of dt may fall short of it by rounding.
        eps = 1e-9
        failure: Failure | None = None
        if self._roll_s > 0.0 and self._roll_s >= s.roll_time_s - eps:
            failure = Failure(FailureKind.ATTITUDE, f"roll {math.degrees(roll):.0f} deg beyond FD_FAIL_R "
                              f"{math.degrees(s.roll_max_rad):.0f} deg for {s.roll_time_s:g} s")
        elif self._pitch_s > 0.0 and self._pitch_s >= s.pitch_time_s - eps:
            failure = Failure(FailureKind.ATTITUDE, f"pitch {math.degrees(pitch):.0f} deg beyond FD_FAIL_P "
                              f"{math.degrees(s.pitch_max_rad):.0f} deg for {s.pitch_time_s:g} s")
        elif self._rate_s > 0.0 and self._rate_s >= s.rate_time_s - eps:
            worst = max((p, q, r), key=lambda v: abs(v) if not math.isnan(v) else math.inf)
            failure = Failure(FailureKind.RATE, f"body rate {math.degrees(worst):.0f} deg/s beyond "
                              f"FD_FAIL_RATE "
                              f"{math.degrees(s.rate_max_radps):.0f} deg/s for {s.rate_time_s:g} s")
        if failure is not None:
            self.reset()
        return failure
