"""What the bridge speaks, read from the tables the bridge itself uses (for ``docs/mavlink.md``).

Nothing is listed twice: streams come from :data:`mavlink_bridge.telemetry.STREAMS`,
one-shot replies from :data:`mavlink_bridge.bridge.ONE_SHOT_MESSAGES`, handled
messages from :data:`mavlink_bridge.bridge.ACCEPTED`, commands from
:data:`mavlink_bridge.commands.COMMANDS`, setpoint type masks and frames from
:mod:`mavlink_bridge.setpoints`, flight modes from :class:`fcu.modes.FlightMode`, mission
items, frames and plan types from :data:`mavlink_bridge.mission.ITEMS`,
:data:`~mavlink_bridge.mission.FRAMES` and :data:`~mavlink_bridge.mission.PLANS`.
"""

from __future__ import annotations

import ast
import inspect
import re
from dataclasses import dataclass

from fcu.modes import FlightMode
from mavlink_bridge.bridge import ACCEPTED, ONE_SHOT_MESSAGES
from mavlink_bridge.codec import mav
from mavlink_bridge.commands import COMMANDS
from mavlink_bridge.mission import FRAMES, ITEMS, PLANS, frame_name
from mavlink_bridge.setpoints import (
    ATTITUDE_GROUPS,
    ATTITUDE_MESSAGE,
    GLOBAL_FRAMES,
    GLOBAL_MESSAGE,
    LOCAL_FRAMES,
    LOCAL_MESSAGE,
    POSITION_GROUPS,
    MaskGroup,
    Position,
)
from mavlink_bridge.telemetry import STREAMS


@dataclass(frozen=True)
class SentMessage:
    """A message the bridge sends.

    Attributes
    ----------
    name : str
    msg_id : int
    default_rate_hz : float or None
        Default stream rate, Hz; None for a message sent only on request.
    what : str
        One line about its content.
    """

    name: str
    msg_id: int
    default_rate_hz: float | None
    what: str


@dataclass(frozen=True)
class AcceptedMessage:
    """A message (or, for commands, a MAV_CMD) the bridge acts on.

    Attributes
    ----------
    name : str
    msg_id : int
        Message id, or the MAV_CMD id in :func:`accepted_commands`.
    does : str
        What the bridge does with it.
    """

    name: str
    msg_id: int
    does: str


def _plain(text: str) -> str:
    """Docstring markup as Markdown: ``x`` and :func:`x` become `x`."""
    text = re.sub(r":\w+:`~?([^`]+)`", r"`\1`", text)
    return text.replace("``", "`")


def sent_messages() -> list[SentMessage]:
    """Every stream (with its default rate) followed by the on-request-only messages."""
    out = [SentMessage(s.name, s.msg_id, s.default_rate_hz, _plain(s.description)) for s in STREAMS]
    out += [SentMessage(name, msg_id, None, "on request (REQUEST_MESSAGE and its commands)")
            for msg_id, name in ONE_SHOT_MESSAGES.items()]
    return out


def accepted_messages() -> list[AcceptedMessage]:
    """Every message the bridge handles; others are counted as ignored."""
    return [AcceptedMessage(a.name, a.msg_id, a.does) for a in ACCEPTED]


def accepted_commands() -> list[AcceptedMessage]:
    """Every supported MAV_CMD (COMMAND_LONG or COMMAND_INT); others get MAV_RESULT_UNSUPPORTED."""
    specs = sorted(COMMANDS.values(), key=lambda c: c.command)
    return [AcceptedMessage(c.name, c.command, c.does) for c in specs]


def mode_docs() -> dict[FlightMode, str]:
    """Each flight mode's docstring (the string literal under its member in :mod:`fcu.modes`)."""
    body = ast.parse(inspect.getsource(FlightMode)).body[0]
    assert isinstance(body, ast.ClassDef)
    out: dict[FlightMode, str] = {}
    for stmt, after in zip(body.body, body.body[1:], strict=False):
        if (isinstance(stmt, ast.Assign) and isinstance(stmt.targets[0], ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            out[FlightMode[stmt.targets[0].id]] = _plain(" ".join(after.value.value.split()))
    return out


def _groups_table(groups: tuple[MaskGroup, ...]) -> list[str]:
    lines = ["| fields | bits | read as | given (bits clear) | ignored (bits set) |", "|---|---|---|---|---|"]
    lines += [f"| {g.fields} | 0x{g.bits:03x} | {g.rule.value} | {g.given} | {g.ignored} |" for g in groups]
    return lines


def setpoint_tables() -> list[str]:
    """The type-mask groups and frames of :mod:`mavlink_bridge.setpoints` as Markdown lines."""
    lines = ["## Setpoints (type_mask and frame)", "",
             "Every combination not accepted below is refused with a STATUSTEXT naming it (at most one per "
             "reason a second) and counted in `refused`; none is dropped silently. Paper frame: x = north, "
             "y = −east, z = −down, ψ = −yaw. `all or none`: some bits of the group set and some clear is "
             "refused; `each`: an ignored component is 0.", "",
             f"### {ATTITUDE_MESSAGE}", "", *_groups_table(ATTITUDE_GROUPS), "",
             f"### {LOCAL_MESSAGE} and {GLOBAL_MESSAGE}", "",
             "A message that gives no position and no velocity (yaw alone included) is refused (nothing to "
             "fly).", "", *_groups_table(POSITION_GROUPS), "",
             "### Frames (any other `coordinate_frame` is refused)", "",
             "| frame | id | message | position | velocity |", "|---|---|---|---|---|"]
    for message, rules in ((LOCAL_MESSAGE, LOCAL_FRAMES), (GLOBAL_MESSAGE, GLOBAL_FRAMES)):
        for r in rules:
            position = ("refused (velocities only, as PX4)" if r.position is Position.REFUSED
                        else r.position.value)
            lines.append(f"| {r.name} | {r.frame} | {message} | {position} | {r.velocity.value} |")
    return lines


def mode_table() -> list[str]:
    """Every flight mode with its PX4 encoding, as Markdown lines."""
    docs = mode_docs()
    lines = ["## Flight modes (HEARTBEAT custom_mode; SET_MODE, DO_SET_MODE)", "",
             "| mode | PX4 main.sub | custom_mode | what it does |", "|---|---|---|---|"]
    for mode in FlightMode:
        main, sub = mode.value
        lines.append(f"| {mode.label} | {main}.{sub} | 0x{mode.custom_mode:08x} | {docs.get(mode, '')} |")
    return lines


def mission_items() -> list[AcceptedMessage]:
    """Every mission item (MAV_CMD) an upload may hold; others get MAV_MISSION_UNSUPPORTED."""
    specs = sorted(ITEMS.values(), key=lambda s: s.command)
    return [AcceptedMessage(s.command.label, int(s.command), s.does) for s in specs]


def mission_frames() -> list[AcceptedMessage]:
    """Every MAV_FRAME, accepted (how it is read) or refused (MAV_MISSION_UNSUPPORTED_FRAME)."""
    frames = sorted(f for f in mav.enums["MAV_FRAME"]
                    if "RESERVED" not in frame_name(f) and not frame_name(f).endswith("ENUM_END"))
    refused = "refused: MISSION_ACK UNSUPPORTED_FRAME"
    return [AcceptedMessage(frame_name(f), f, FRAMES[f].does if f in FRAMES else refused) for f in frames]


def mission_plans() -> list[AcceptedMessage]:
    """Every MAV_MISSION_TYPE and what an upload, download and clear of it do."""
    return [AcceptedMessage(t.name, int(t), does) for t, does in PLANS.items()]


def mission_tables() -> list[str]:
    """The mission items, frames and plan types as Markdown tables (lines)."""
    lines = ["## Mission items (MISSION_ITEM_INT / MISSION_ITEM)", "", "| MAV_CMD | id | flown as |",
             "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in mission_items()]
    lines += ["| any other | | refused: MISSION_ACK UNSUPPORTED |"]
    lines += ["", "## Mission frames", "", "| MAV_FRAME | id | x, y, z |", "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in mission_frames()]
    lines += ["", "## Mission plan types (mission_type)", "", "| MAV_MISSION_TYPE | id | upload, download, "
              "clear |", "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in mission_plans()]
    return lines


def markdown() -> str:
    """The lists as Markdown tables (for ``docs/mavlink.md``); ends with a newline."""
    lines = ["## Sent", "", "| message | id | default rate | content |", "|---|---|---|---|"]
    for m in sent_messages():
        rate = "on request" if m.default_rate_hz is None else f"{m.default_rate_hz:g} Hz"
        lines.append(f"| {m.name} | {m.msg_id} | {rate} | {m.what} |")
    lines += ["", "## Accepted messages", "", "| message | id | what the bridge does |", "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in accepted_messages()]
    lines += ["", "## Commands (COMMAND_LONG / COMMAND_INT)", "", "| MAV_CMD | id | what the bridge does |",
              "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in accepted_commands()]
    lines += ["", *mode_table(), "", *setpoint_tables(), "", *mission_tables()]
    return "\n".join(lines) + "\n"
