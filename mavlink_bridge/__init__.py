"""MAVLink 2 over UDP between the emulated firmware and ground stations.

Modules, one job each: :mod:`~mavlink_bridge.transport` (device strings, UDP and
in-memory links), :mod:`~mavlink_bridge.frames` (paper frame ⇄ NED/FRD),
:mod:`~mavlink_bridge.telemetry` (the streamed messages), :mod:`~mavlink_bridge.scheduler`
(stream rates by simulated time), :mod:`~mavlink_bridge.commands` (MAV_CMD handling),
:mod:`~mavlink_bridge.setpoints` (setpoint type masks and frames),
:mod:`~mavlink_bridge.params` (parameter protocol), :mod:`~mavlink_bridge.mission`
(mission protocol), :mod:`~mavlink_bridge.statustext`,
:mod:`~mavlink_bridge.stats`, :mod:`~mavlink_bridge.codec` (MAVLink: parsing, framing),
:mod:`~mavlink_bridge.signing` (MAVLink 2 signing: keys, signatures, per-link checks),
:mod:`~mavlink_bridge.outbound` and :mod:`~mavlink_bridge.offload` (sending, in this
process or a child), :mod:`~mavlink_bridge.dataclass_struct` (the send process's
binary record of the telemetry input), :mod:`~mavlink_bridge.interfaces` (what the
bridge needs of the firmware), :mod:`~mavlink_bridge.bridge` (the bridge) and
:mod:`~mavlink_bridge.describe` (what is sent and accepted, for the docs).

Of the firmware's packages the bridge imports only vocabulary (:mod:`fcu.modes`,
:mod:`fcu.events`, :mod:`fcu.paramspec`, :mod:`fcu.setpoints`, :mod:`fcu.mission`,
:mod:`fcu.telemetry`, :mod:`plant.axes`, :mod:`plant.errors`), never numpy, SciPy or
python-control, so the names below are imported plainly: the send process of
:mod:`~mavlink_bridge.offload` starts light all the same.
"""

from __future__ import annotations

from mavlink_bridge.bridge import DEFAULT_HOME, MavlinkBridge, Sender
from mavlink_bridge.stats import BridgeStats
from mavlink_bridge.transport import (
    Device,
    Link,
    LinkStats,
    MemoryLink,
    TransportError,
    UdpLink,
    open_link,
    parse_device,
)

__all__ = [
    "DEFAULT_HOME",
    "BridgeStats",
    "Device",
    "Link",
    "LinkStats",
    "MavlinkBridge",
    "MemoryLink",
    "Sender",
    "TransportError",
    "UdpLink",
    "open_link",
    "parse_device",
]
