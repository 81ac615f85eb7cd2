"""What the firmware tells the ground station: events with a severity, and how they are read.

The firmware queues an :class:`Event` when something happens that an operator should
see (armed, a refused command, a failsafe). It does not know who listens: a consumer
(the MAVLink bridge, which sends each as STATUSTEXT, or a test) asks through
:class:`EventSource`, the interface :class:`fcu.firmware.Firmware` publishes.

Pure vocabulary: standard library only, so the bridge (and the process that sends its
frames) can import it without the firmware's numerical stack.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Protocol


class Severity(IntEnum):
    """How serious an event is, with MAVLink's ``MAV_SEVERITY`` values (lower is worse)."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


@dataclass(frozen=True, slots=True)
class Event:
    """One message for the ground station (sent as STATUSTEXT).

    Attributes
    ----------
    severity : Severity
        How serious it is.
    text : str
        What happened, one line for humans (``"armed"``, ``"GCS link lost: LAND"``).
    """

    severity: Severity
    text: str


class EventSource(Protocol):
    """Something that queues events for whoever reads them (the firmware).

    ``has_events`` is a plain attribute on the firmware, not a property: the loop reads
    it every tick to skip the bridge's publish when nothing is new, and an attribute
    read costs a fifth of a property call.
    """

    @property
    def has_events(self) -> bool:
        """True while :meth:`drain_events` has something to return."""
        ...

    def drain_events(self) -> tuple[Event, ...]:
        """Every event queued since the last drain, oldest first; the queue is then empty."""
        ...
