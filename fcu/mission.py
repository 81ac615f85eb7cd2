"""The mission the vehicle flies in AUTO.MISSION: its items, in the paper's local frame.

Pure Python vocabulary (the MAVLink bridge converts the wire's MISSION_ITEM_INT into
these, and back for a download it keeps its own copy). Positions are the paper frame's
(:mod:`fcu.setpoints`): x north, y west, z up above the origin (home), m.

The items flown (MAVLink MAV_CMD numbers, :class:`NavCommand`):

==========================  ==========================================================
NAV_WAYPOINT (16)           fly to (x, y, z); reached within ``acceptance_radius_m``
                            (0: ``NAV_ACC_RAD``), then hold ``hold_s``; yaw if given
NAV_LOITER_TIME (19)        fly to (x, y, z), hold there ``hold_s``
NAV_RETURN_TO_LAUNCH (20)   AUTO.RTL's return, then land at home (the mission ends)
NAV_LAND (21)               land at (x, y) (the current position if not given)
NAV_TAKEOFF (22)            climb to z above the origin (from the ground: take off)
DO_CHANGE_SPEED (178)       horizontal speed ``speed_mps`` for the following legs
==========================  ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class NavCommand(IntEnum):
    """The mission commands the vehicle flies (values: MAVLink MAV_CMD)."""

    WAYPOINT = 16
    LOITER_TIME = 19
    RETURN_TO_LAUNCH = 20
    LAND = 21
    TAKEOFF = 22
    DO_CHANGE_SPEED = 178

    @property
    def label(self) -> str:
        """MAVLink's name (``NAV_WAYPOINT``)."""
        return ("DO_" if self is NavCommand.DO_CHANGE_SPEED else "NAV_") + self.name.removeprefix("DO_")


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One mission item as the firmware flies it (paper frame, m, s, rad).

    Attributes
    ----------
    seq : int
        Its index in the mission (0-based).
    command : NavCommand
        What it does.
    x_m, y_m : float or None
        Horizontal position, m (None: where the vehicle is when the item starts).
    z_m : float or None
        Height above the origin, m up (None: the current height).
    hold_s : float
        Time to hold at the position once reached, s (WAYPOINT, LOITER_TIME).
    acceptance_radius_m : float
        Reached within this horizontal distance, m; 0 = ``NAV_ACC_RAD``.
    yaw_rad : float or None
        Heading to fly with, rad (None: keep the current heading).
    speed_mps : float or None
        DO_CHANGE_SPEED's horizontal speed, m/s (None: unchanged; other items: unused).
    """

    seq: int
    command: NavCommand
    x_m: float | None = None
    y_m: float | None = None
    z_m: float | None = None
    hold_s: float = 0.0
    acceptance_radius_m: float = 0.0
    yaw_rad: float | None = None
    speed_mps: float | None = None

    def valid(self) -> bool:
        """Finite values where given, x and y together, non-negative times and radius."""
        values = [v for v in (self.x_m, self.y_m, self.z_m, self.yaw_rad, self.speed_mps) if v is not None]
        return (all(math.isfinite(v) for v in values) and (self.x_m is None) == (self.y_m is None)
                and math.isfinite(self.hold_s) and self.hold_s >= 0.0
                and math.isfinite(self.acceptance_radius_m) and self.acceptance_radius_m >= 0.0
                and (self.speed_mps is None or self.speed_mps > 0.0))
