"""What the bridge needs of the firmware, its parameter store and its airframe (structural types).

:class:`fcu.firmware.Firmware`, :class:`fcu.params.ParamStore` and
:class:`plant.airframe.Airframe` satisfy these; tests may pass small fakes. Only
vocabulary types appear here (:mod:`fcu.modes`, :mod:`fcu.events`,
:mod:`fcu.paramspec`), so importing the bridge does not import the firmware or its
numerical stack.
"""

from __future__ import annotations

from typing import Protocol

from fcu.events import EventSource
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.paramspec import ParamSpec


class ParamResultLike(Protocol):
    """The outcome of a parameter set (:class:`fcu.firmware.ParamResult`)."""

    @property
    def accepted(self) -> bool: ...
    @property
    def name(self) -> str: ...
    @property
    def reason(self) -> str: ...


class ParamStoreLike(Protocol):
    """The parameter table and its values (:class:`fcu.params.ParamStore`)."""

    def names(self) -> list[str]:
        """Every name, in ``param_index`` order."""
        ...

    def index(self, name: str) -> int:
        """The ``param_index`` of ``name``."""
        ...

    def spec(self, name: str) -> ParamSpec:
        """The declaration of ``name``."""
        ...

    def get(self, name: str) -> float | int:
        """The value in force."""
        ...


class AirframeLike(Protocol):
    """What telemetry reads of the airframe in force (:class:`plant.airframe.Airframe`)."""

    @property
    def omega_max_radps(self) -> float:
        """Highest rotor speed, rad/s: full scale of SERVO_OUTPUT_RAW."""
        ...


class FirmwareLike(EventSource, Protocol):
    """The firmware's command surface (:class:`fcu.firmware.Firmware`).

    Its events reach the bridge through :class:`fcu.events.EventSource`
    (``has_events``, ``drain_events``); the bridge sends each as STATUSTEXT.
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
    def set_attitude_target(self, roll_rad: float, pitch_rad: float, yaw_rad: float | None) -> bool: ...
    def set_z_target(self, z_m: float) -> bool: ...
    def gcs_heartbeat(self) -> None: ...
    def set_param(self, name: str, value: float) -> ParamResultLike: ...
