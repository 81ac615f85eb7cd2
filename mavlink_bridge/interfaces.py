"""What the bridge needs of the firmware, its parameters and its airframe (structural types).

:class:`fcu.firmware.Firmware`, :class:`fcu.paramvalues.ParamValues`,
:class:`fcu.paramtable.ParamTable`, :class:`plant.airframe.Airframe` and
:class:`fcu.recorder.LoopRecorder` (the logs, :class:`LogSource`) satisfy these;
tests may pass small fakes. Only vocabulary types appear here (:mod:`fcu.modes`,
:mod:`fcu.events`, :mod:`fcu.paramspec`, :mod:`fcu.setpoints`, :mod:`fcu.mission`), so
importing the bridge does not import the firmware or its numerical stack (the parameter
values' typed views need it).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

from fcu.events import EventSource
from fcu.mission import MissionItem
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.paramspec import ParamSpec
from fcu.setpoints import Sticks, Target


class ParamResultLike(Protocol):
    """The outcome of a parameter set (:class:`fcu.firmware.ParamResult`)."""

    @property
    def accepted(self) -> bool: ...
    @property
    def name(self) -> str: ...
    @property
    def reason(self) -> str: ...


class ParamTableLike(Protocol):
    """The parameter declarations in ``param_index`` order (:class:`fcu.paramtable.ParamTable`)."""

    def __len__(self) -> int:
        """Number of parameters (``param_count``)."""
        ...

    def names(self) -> list[str]:
        """Every name, in ``param_index`` order."""
        ...

    def index(self, name: str) -> int:
        """The ``param_index`` of ``name``."""
        ...

    def spec(self, name: str) -> ParamSpec:
        """The declaration of ``name``."""
        ...


class ParamValuesLike(Protocol):
    """Immutable parameter values (:class:`fcu.paramvalues.ParamValues`)."""

    @property
    def table(self) -> ParamTableLike:
        """Their declarations (one table for the whole run)."""
        ...

    def get(self, name: str) -> float | int:
        """The value of ``name``."""
        ...


class ParamOwnerLike(Protocol):
    """Who holds the parameter values in force and changes them (:class:`fcu.firmware.Firmware`)."""

    @property
    def params(self) -> ParamValuesLike:
        """The values in force (replaced, never mutated, by a change)."""
        ...

    def set_param(self, name: str, value: float) -> ParamResultLike:
        """Apply one value; the result says whether it is in force and why not."""
        ...


class AirframeLike(Protocol):
    """What telemetry reads of the airframe in force (:class:`plant.airframe.Airframe`)."""

    @property
    def omega_max_radps(self) -> float:
        """Highest rotor speed, rad/s: full scale of SERVO_OUTPUT_RAW."""
        ...


class LogEntryLike(Protocol):
    """One log a :class:`LogSource` offers (:class:`fcu.recorder.LogEntry`)."""

    @property
    def id(self) -> int:
        """Log id (the recorder numbers from 0)."""
        ...

    @property
    def size(self) -> int:
        """Bytes."""
        ...

    @property
    def time_utc(self) -> int:
        """When it was made, s since 1970 (UTC); 0 if unknown."""
        ...


class LogData(Protocol):
    """A log's content, read by contiguous slices (``bytes``, :class:`fcu.recorder.FrozenLog`)."""

    def __len__(self) -> int:
        """Bytes."""
        ...

    def __getitem__(self, index: slice, /) -> bytes:
        """The bytes ``index`` selects (a step of 1)."""
        ...


class LogSource(Protocol):
    """The vehicle's logs as bytes, for the log protocol (:class:`fcu.recorder.LoopRecorder`:
    its loop-rate record as a ULog file)."""

    def list_logs(self) -> Sequence[LogEntryLike]:
        """The logs offered now; a source of live data freezes a copy here (once per call)."""
        ...

    def log_bytes(self, log_id: int) -> LogData | None:
        """The content of log ``log_id`` as last listed; None if there is no such log."""
        ...

    def erase_logs(self) -> None:
        """Erase every log."""
        ...


class FirmwareLike(EventSource, ParamOwnerLike, Protocol):
    """The firmware's command surface (:class:`fcu.firmware.Firmware`).

    Its events reach the bridge through :class:`fcu.events.EventSource`
    (``has_events``, ``drain_events``); the bridge sends each as STATUSTEXT. Its
    parameters are read and set through :class:`ParamOwnerLike`.
    """

    @property
    def airframe(self) -> AirframeLike:
        """The airframe in force."""
        ...

    @property
    def mode(self) -> FlightMode: ...
    @property
    def state(self) -> VehicleState: ...
    def arm(self, force: bool = False) -> tuple[CommandResult, str]: ...
    def disarm(self, force: bool = False) -> tuple[CommandResult, str]: ...
    def takeoff(self, altitude_m: float | None = None) -> tuple[CommandResult, str]: ...
    def land(self) -> tuple[CommandResult, str]: ...
    def set_mode(self, mode: FlightMode) -> tuple[CommandResult, str]: ...
    def set_attitude_target(self, roll_rad: float | None, pitch_rad: float | None, yaw_rad: float | None, *,
                            thrust: float | None = None,
                            rates_radps: tuple[float, float, float] | None = None) -> bool:
        """OFFBOARD attitude (rad, paper frame; roll/pitch None with ``rates_radps``: rates only),
        collective thrust 0..1 (None: the z law holds altitude); False if refused."""
        ...

    def set_z_target(self, z_m: float) -> bool:
        """OFFBOARD altitude target, m up (the paper's z law); False if refused."""
        ...

    def set_position_target(self, target: Target) -> bool:
        """OFFBOARD position / velocity / yaw target for the outer loop (paper frame); False if refused."""
        ...

    def reposition(self, target: Target) -> tuple[CommandResult, str]:
        """DO_REPOSITION: HOLD at ``target`` (x/y, z, yaw; None = keep)."""
        ...

    def return_to_launch(self) -> tuple[CommandResult, str]:
        """AUTO.RTL."""
        ...

    def manual_control(self, sticks: Sticks) -> bool:
        """One MANUAL_CONTROL sample (POSCTL / ALTCTL sticks; resets the RC-loss timer); False if refused."""
        ...

    def set_mission(self, items: Sequence[MissionItem]) -> tuple[CommandResult, str]:
        """Replace the whole mission (paper frame); empty clears it."""
        ...

    def set_mission_current(self, seq: int) -> tuple[CommandResult, str]:
        """Make ``seq`` the item flown next."""
        ...

    def inject_failure(self, unit: int, failure_type: int, instance: int = 0) -> tuple[CommandResult, str]:
        """MAV_CMD_INJECT_FAILURE (MAVLink's FAILURE_UNIT, FAILURE_TYPE, 1-based instance, 0 all)."""
        ...

    def start_mission(self) -> tuple[CommandResult, str]:
        """AUTO.MISSION (MAV_CMD_MISSION_START)."""
        ...

    @property
    def mission_current(self) -> int:
        """Seq of the item being flown (0 if none)."""
        ...

    @property
    def mission_reached(self) -> int:
        """Seq of the last item reached (-1: none)."""
        ...

    @property
    def mission_count(self) -> int:
        """Items in the mission."""
        ...

    def gcs_heartbeat(self) -> None: ...
