"""MAVLink 2 over UDP between the emulated firmware and ground stations (issue 3, items 5 and 6).

Modules, one job each: :mod:`~mavlink_bridge.transport` (device strings, UDP and
in-memory links), :mod:`~mavlink_bridge.frames` (paper frame ⇄ NED/FRD),
:mod:`~mavlink_bridge.telemetry` (the streamed messages), :mod:`~mavlink_bridge.scheduler`
(stream rates by simulated time), :mod:`~mavlink_bridge.commands` (MAV_CMD handling),
:mod:`~mavlink_bridge.params` (parameter protocol), :mod:`~mavlink_bridge.statustext`,
:mod:`~mavlink_bridge.stats`, :mod:`~mavlink_bridge.bridge` (the bridge) and
:mod:`~mavlink_bridge.describe` (what is sent and accepted, for the docs).
"""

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
