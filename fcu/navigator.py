"""The AUTO modes' plans: what AUTO.RTL and AUTO.MISSION ask of the outer loop, step by step.

Pure logic on the vehicle's kinematics and simulated time (no I/O, no laws): each
:meth:`step` returns a :class:`NavStep`, a :class:`fcu.setpoints.Target` to fly or the
hand-over to landing. The firmware (:class:`fcu.firmware.Firmware`) flies the targets
through :class:`fcu.guidance.Guidance` and lands with its own AUTO.LAND logic. Paper
frame (:mod:`fcu.setpoints`); home is the origin.

AUTO.RTL (:class:`ReturnPlan`, PX4's phases): climb at the current position to
``RTL_RETURN_ALT`` (a vehicle already higher keeps its height), fly home at
``MPC_XY_CRUISE``, descend to ``RTL_DESCEND_ALT`` (if lower than the return height),
then land at home.

AUTO.MISSION (:class:`MissionRunner`): the items of :mod:`fcu.mission` in order. A
position is reached within the item's acceptance radius (``NAV_ACC_RAD`` if 0)
horizontally and ``NAV_MC_ALT_RAD`` vertically; then its hold time runs. A mission
started on the ground without a take-off item first climbs to its first position's
height (at least ``MIS_TAKEOFF_ALT``), as PX4 does. After the last item the vehicle
holds (:attr:`NavAction.DONE`); NAV_LAND and NAV_RETURN_TO_LAUNCH end it landing. Every
item is reached in turn (:attr:`MissionRunner.reached`), one a step, so a ground station
told of each change hears of every item: DO_CHANGE_SPEED as soon as it is flown,
NAV_RETURN_TO_LAUNCH when the return takes over.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import Enum

from fcu.mission import MissionItem, NavCommand
from fcu.setpoints import Target
from plant.state import QuadState


class NavAction(Enum):
    """What a plan asks for this step."""

    FLY = "fly"
    """Fly :attr:`NavStep.target`."""
    LAND = "land"
    """Land at the target's x, y (AUTO.LAND's descent)."""
    RETURN = "return"
    """Return to launch (a mission's NAV_RETURN_TO_LAUNCH)."""
    DONE = "done"
    """The plan is over: hold at the target."""


@dataclass(frozen=True, slots=True)
class NavStep:
    """One step of a plan: the action and its target (paper frame)."""

    action: NavAction
    target: Target
    cruise_mps: float | None = None


@dataclass(frozen=True)
class NavSettings:
    """The plans' parameters (PX4's names; m, m/s).

    Attributes
    ----------
    acc_rad_m : float
        ``NAV_ACC_RAD``: default horizontal acceptance radius.
    alt_rad_m : float
        ``NAV_MC_ALT_RAD``: vertical acceptance radius.
    cruise_mps : float
        ``MPC_XY_CRUISE``: horizontal speed.
    takeoff_alt_m : float
        ``MIS_TAKEOFF_ALT``: the least height of a mission's implicit take-off.
    rtl_return_alt_m, rtl_descend_alt_m : float
        ``RTL_RETURN_ALT``, ``RTL_DESCEND_ALT``.
    """

    acc_rad_m: float = 2.0
    alt_rad_m: float = 0.8
    cruise_mps: float = 5.0
    takeoff_alt_m: float = 2.5
    rtl_return_alt_m: float = 60.0
    rtl_descend_alt_m: float = 30.0

    @classmethod
    def from_params(cls, get: Callable[[str], float | int]) -> NavSettings:
        """The settings from the parameter values (``get(name)``)."""
        return cls(acc_rad_m=float(get("NAV_ACC_RAD")), alt_rad_m=float(get("NAV_MC_ALT_RAD")),
                   cruise_mps=min(float(get("MPC_XY_CRUISE")), float(get("MPC_XY_VEL_MAX"))),
                   takeoff_alt_m=float(get("MIS_TAKEOFF_ALT")), rtl_return_alt_m=float(get("RTL_RETURN_ALT")),
                   rtl_descend_alt_m=float(get("RTL_DESCEND_ALT")))


#: A position counts as stopped at (for the RTL return leg) below this speed, m/s.
STOPPED_MPS = 0.5


def horizontal_distance(kin: QuadState, x_m: float, y_m: float) -> float:
    """Horizontal distance (m) from the vehicle to ``(x_m, y_m)``."""
    return math.hypot(x_m - kin.x_m, y_m - kin.y_m)


class ReturnPlan:
    """AUTO.RTL's phases (module docstring), from the vehicle's state when it starts.

    Parameters
    ----------
    kin : QuadState
        The vehicle when the return starts.
    settings : NavSettings
        Heights, speed and acceptance.
    home_z_m : float
        The ground height at home, m up.
    """

    def __init__(self, kin: QuadState, settings: NavSettings, home_z_m: float = 0.0) -> None:
        self.settings = settings
        self._home_z = home_z_m
        self._alt = max(kin.z_m, home_z_m + settings.rtl_return_alt_m)
        self._start = (kin.x_m, kin.y_m)
        self.phase = "climb"

    def step(self, kin: QuadState) -> NavStep:
        """The target of the current phase, moving to the next once it is reached."""
        s = self.settings
        if self.phase == "climb":
            if abs(kin.z_m - self._alt) <= s.alt_rad_m:
                self.phase = "return"
            else:
                return NavStep(NavAction.FLY, Target(x_m=self._start[0], y_m=self._start[1], z_m=self._alt))
        if self.phase == "return":
            if horizontal_distance(kin, 0.0, 0.0) <= min(s.acc_rad_m, 1.0) \
                    and math.hypot(kin.vx_mps, kin.vy_mps) < STOPPED_MPS:
                self.phase = "descend"
            else:
                return NavStep(NavAction.FLY, Target(x_m=0.0, y_m=0.0, z_m=self._alt), s.cruise_mps)
        if self.phase == "descend":
            low = min(self._alt, self._home_z + s.rtl_descend_alt_m)
            if kin.z_m - low <= s.alt_rad_m:
                self.phase = "land"
            else:
                return NavStep(NavAction.FLY, Target(x_m=0.0, y_m=0.0, z_m=low))
        return NavStep(NavAction.LAND, Target(x_m=0.0, y_m=0.0))


class MissionRunner:
    """AUTO.MISSION over a list of items (module docstring).

    Parameters
    ----------
    items : sequence of MissionItem
        The mission, in seq order.
    settings : NavSettings
        Acceptance radii, speed, take-off height.
    start : int
        The item to start at (its seq).

    Attributes
    ----------
    current : int
        The seq of the item being flown.
    reached : int
        The seq of the last item reached (-1 none).
    """

    def __init__(self, items: Sequence[MissionItem], settings: NavSettings, start: int = 0) -> None:
        self.items = tuple(items)
        self.settings = settings
        self.current = min(max(start, 0), max(len(self.items) - 1, 0))
        self.reached = -1
        self._cruise: float | None = None
        self._hold_until: float | None = None
        self._takeoff_z: float | None = None
        self._anchor: tuple[float, float, float] | None = None  # where an item without a position started

    def begin(self, kin: QuadState, on_ground: bool, ground_z_m: float) -> None:
        """Start (or restart) at :attr:`current`: from the ground an implicit take-off
        first, unless the item is a take-off."""
        self._hold_until = None
        self._anchor = None
        self._takeoff_z = None
        item = self.items[self.current] if self.items else None
        if on_ground and item is not None and item.command is not NavCommand.TAKEOFF:
            z = next((i.z_m for i in self.items[self.current:] if i.z_m is not None), None)
            climb = 0.0 if z is None else z - ground_z_m
            self._takeoff_z = ground_z_m + max(self.settings.takeoff_alt_m, climb)
            self._anchor = (kin.x_m, kin.y_m, kin.z_m)

    def set_current(self, seq: int) -> None:
        """Fly item ``seq`` next (MISSION_SET_CURRENT)."""
        self.current = seq
        self._hold_until = None
        self._anchor = None

    def step(self, kin: QuadState, t_s: float) -> NavStep:
        """The target for this step; advances through the items as they are reached."""
        s = self.settings
        if self._takeoff_z is not None:
            assert self._anchor is not None
            x, y, _ = self._anchor
            if abs(kin.z_m - self._takeoff_z) <= s.alt_rad_m:
                self._takeoff_z = None
                self._anchor = None
            else:
                return NavStep(NavAction.FLY, Target(x_m=x, y_m=y, z_m=self._takeoff_z))
        while self.current < len(self.items):
            item = self.items[self.current]
            if self._anchor is None:
                self._anchor = (kin.x_m, kin.y_m, kin.z_m)
            ax, ay, az = self._anchor
            x = ax if item.x_m is None else item.x_m
            y = ay if item.y_m is None else item.y_m
            z = az if item.z_m is None else item.z_m
            target = Target(x_m=x, y_m=y, z_m=z, yaw_rad=item.yaw_rad)
            cmd = item.command
            if cmd is NavCommand.DO_CHANGE_SPEED:  # done, hence reached, as soon as it is flown
                self._cruise = item.speed_mps if item.speed_mps is not None else self._cruise
                self.reached = item.seq
                last = self.current == len(self.items) - 1
                self._advance()
                if last:
                    break
                return NavStep(NavAction.FLY, Target(x_m=ax, y_m=ay, z_m=az), self._speed())
            if cmd is NavCommand.LAND:
                return NavStep(NavAction.LAND, Target(x_m=x, y_m=y), self._speed())
            if cmd is NavCommand.RETURN_TO_LAUNCH:  # reached once the return takes over
                self.reached = item.seq
                return NavStep(NavAction.RETURN, Target())
            radius = item.acceptance_radius_m or s.acc_rad_m
            if cmd is NavCommand.TAKEOFF:
                target = Target(x_m=ax, y_m=ay, z_m=z, yaw_rad=item.yaw_rad)
                at = abs(kin.z_m - z) <= s.alt_rad_m
            else:
                at = horizontal_distance(kin, x, y) <= radius and abs(kin.z_m - z) <= s.alt_rad_m
            if not at and self._hold_until is None:
                return NavStep(NavAction.FLY, target, self._speed())
            if self._hold_until is None:  # reached: one item a step, so each is seen reached
                self.reached = item.seq
                self._hold_until = t_s + (item.hold_s if cmd in (NavCommand.WAYPOINT, NavCommand.LOITER_TIME)
                                          else 0.0)
                return NavStep(NavAction.FLY, target, self._speed())
            if t_s < self._hold_until:
                return NavStep(NavAction.FLY, target, self._speed())
            if self.current == len(self.items) - 1:
                return NavStep(NavAction.DONE, target, self._speed())
            self._advance()
        if self._anchor is None:  # the mission ended on an item without a position: hold here
            self._anchor = (kin.x_m, kin.y_m, kin.z_m)
        x, y, z = self._anchor
        return NavStep(NavAction.DONE, Target(x_m=x, y_m=y, z_m=z))

    def _advance(self) -> None:
        if self.current < len(self.items) - 1:
            self.current += 1
        else:
            self.current = len(self.items)
        self._hold_until = None
        self._anchor = None

    def _speed(self) -> float:
        return self.settings.cruise_mps if self._cruise is None else self._cruise
