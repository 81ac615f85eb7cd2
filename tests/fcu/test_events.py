"""Firmware events: queued with a MAVLink severity, read once through the EventSource interface."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from fcu.events import Event, EventSource, Severity
from fcu.firmware import Firmware
from fcu.gains import load_gain_set
from fcu.modes import CommandResult, FlightMode
from fcu.paramvalues import ParamValues
from plant.airframe import load_airframe


def _firmware() -> Firmware:
    return Firmware(ParamValues.from_gains(load_gain_set("paper"), load_airframe()), "paper")


def test_severity_is_mavlinks_mav_severity() -> None:
    for member in Severity:
        assert member == getattr(mav, f"MAV_SEVERITY_{member.name}")
    assert len(Severity) == len(mav.enums["MAV_SEVERITY"]) - 1  # pymavlink adds an _ENUM_END entry


def test_events_are_drained_once_oldest_first() -> None:
    fw = _firmware()
    source: EventSource = fw
    # Given a fresh firmware, nothing is queued.
    assert not source.has_events and source.drain_events() == ()
    # When it arms and refuses a mode, then both events are queued, in order, with their severity.
    assert fw.arm() == (CommandResult.ACCEPTED, "")
    result, why = fw.set_mode(FlightMode.OFFBOARD)
    assert result is not CommandResult.ACCEPTED
    assert source.has_events
    assert source.drain_events() == (Event(Severity.INFO, "armed"), Event(Severity.WARNING, why))
    # Then the queue is empty until the next event.
    assert not source.has_events and source.drain_events() == ()


def test_unread_events_are_bounded_at_64() -> None:
    fw = _firmware()
    for _ in range(70):
        fw.set_mode(FlightMode.OFFBOARD)  # refused each time: no fresh offboard setpoint
    events = fw.drain_events()
    assert len(events) == 64 and all(e.severity is Severity.WARNING for e in events)
