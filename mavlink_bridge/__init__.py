"""MAVLink 2 over UDP between the emulated firmware and ground stations (issue 3, items 5 and 6).

Modules, one job each: :mod:`~mavlink_bridge.transport` (device strings, UDP and
in-memory links), :mod:`~mavlink_bridge.frames` (paper frame ⇄ NED/FRD),
:mod:`~mavlink_bridge.telemetry` (the streamed messages), :mod:`~mavlink_bridge.scheduler`
(stream rates by simulated time), :mod:`~mavlink_bridge.commands` (MAV_CMD handling),
:mod:`~mavlink_bridge.params` (parameter protocol), :mod:`~mavlink_bridge.statustext`,
:mod:`~mavlink_bridge.stats`, :mod:`~mavlink_bridge.codec` (MAVLink: parsing, framing),
:mod:`~mavlink_bridge.outbound` and :mod:`~mavlink_bridge.offload` (sending, in this
process or a child), :mod:`~mavlink_bridge.bridge` (the bridge) and
:mod:`~mavlink_bridge.describe` (what is sent and accepted, for the docs).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names for type checkers; at run time __getattr__ imports them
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

#: Public name → defining module. Imported on first use (PEP 562): the bridge pulls in the
#: firmware (scipy, python-control), which the send process of
#: :mod:`mavlink_bridge.offload` must not pay for at start-up.
_EXPORTS = {
    "DEFAULT_HOME": "mavlink_bridge.bridge",
    "MavlinkBridge": "mavlink_bridge.bridge",
    "Sender": "mavlink_bridge.bridge",
    "BridgeStats": "mavlink_bridge.stats",
    **dict.fromkeys(("Device", "Link", "LinkStats", "MemoryLink", "TransportError", "UdpLink",
                     "open_link", "parse_device"), "mavlink_bridge.transport"),
}


def __getattr__(name: str) -> Any:
    try:
        module = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'mavlink_bridge' has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), name)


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
