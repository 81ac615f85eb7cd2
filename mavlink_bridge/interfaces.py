"""What the bridge needs of the firmware and of its parameter store (structural types).

:class:`fcu.firmware.Firmware` and :class:`fcu.params.ParamStore` satisfy these; tests
may pass small fakes.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Protocol

from fcu.firmware import Event
from fcu.modes import CommandResult, FlightMode, VehicleState
from fcu.params import ParamSpec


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


class FirmwareLike(Protocol):
    """The firmware's command surface (:class:`fcu.firmware.Firmware`)."""

    events: deque[Event]
    #: The parameter store (a :class:`ParamStoreLike`).
    params: Any
    #: The airframe (:class:`plant.airframe.Airframe`; ``omega_max_radps`` is read).
    airframe: Any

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
