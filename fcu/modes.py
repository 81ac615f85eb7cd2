"""Flight modes (PX4 encoding), the arming/flight state machine states, and command results.

The bridge announces a PX4 identity (see ``docs/mavlink.md``), so modes carry PX4's
``custom_mode = main << 16 | sub << 24``.
"""

from __future__ import annotations

from enum import Enum, IntEnum


class FlightMode(Enum):
    """Firmware flight modes; ``value`` is ``(px4_main, px4_sub)``."""

    STABILIZED = (7, 0)
    """Hold the current attitude and altitude setpoints (no position control)."""
    ALTCTL = (2, 0)
    """Sticks (MANUAL_CONTROL, needed to enter it on the nonlinear plant): roll/pitch stick →
    tilt (up to ``MPC_MAN_TILT_MAX``), throttle → climb rate, yaw stick → yaw rate; altitude
    held with the throttle centred. The paper plants: hold the setpoints."""
    POSCTL = (3, 0)
    """Sticks (MANUAL_CONTROL, needed to enter it) → horizontal velocity (up to
    ``MPC_VEL_MANUAL``), climb rate and yaw rate; position held with the sticks centred
    (nonlinear plant)."""
    OFFBOARD = (6, 0)
    """Setpoints from SET_ATTITUDE_TARGET (attitude or rates, thrust) and
    SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT (position, velocity, yaw)."""
    AUTO_TAKEOFF = (4, 2)
    """Climb to ``MIS_TAKEOFF_ALT`` above the take-off point, then HOLD."""
    AUTO_LOITER = (4, 3)
    """HOLD: brake and hold position, yaw and altitude."""
    AUTO_MISSION = (4, 4)
    """Fly the uploaded mission (nonlinear plant); hold at its last item."""
    AUTO_RTL = (4, 5)
    """Return to launch: climb to ``RTL_RETURN_ALT``, fly home, land (nonlinear plant)."""
    AUTO_LAND = (4, 6)
    """Descend at ``MPC_LAND_SPEED`` holding position; disarm on touchdown."""

    @property
    def custom_mode(self) -> int:
        """PX4 ``custom_mode`` for HEARTBEAT: ``main << 16 | sub << 24``."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @property
    def label(self) -> str:
        """PX4's name (``AUTO.LOITER``)."""
        return self.name.replace("AUTO_", "AUTO.")

    @classmethod
    def from_px4(cls, main: int, sub: int = 0) -> FlightMode | None:
        """The mode for PX4 ``(main, sub)``; None if the firmware does not have it."""
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        return None

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> FlightMode | None:
        """Decode a PX4 ``custom_mode`` word."""
        return cls.from_px4((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


class VehicleState(Enum):
    """The arming and flight state machine: DISARMED → ARMED → AIRBORNE → LANDING → DISARMED."""

    DISARMED = "disarmed"
    ARMED = "armed"
    """Armed on the ground with the laws running (the nonlinear plant only: its rotors turn
    at about hover speed while the ground holds the vehicle); AIRBORNE once it is up."""
    AIRBORNE = "airborne"
    LANDING = "landing"

    @property
    def armed(self) -> bool:
        """True in every state but DISARMED."""
        return self is not VehicleState.DISARMED


#: Pre-arm: the nonlinear vehicle must be within this tilt (rad) to arm (here, not in
#: :mod:`fcu.firmware`, so that telemetry can report the check without importing the laws).
PREARM_MAX_TILT_RAD = 0.5


class CommandResult(IntEnum):
    """Outcome of a firmware command; values are MAVLink's MAV_RESULT."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
