"""What the bridge speaks, read from the tables the bridge itself uses (for ``docs/mavlink.md``).

Nothing is listed twice: streams come from :data:`mavlink_bridge.telemetry.STREAMS`,
one-shot replies from :data:`mavlink_bridge.bridge.ONE_SHOT_MESSAGES`, handled
messages from :data:`mavlink_bridge.bridge.ACCEPTED`, commands from
:data:`mavlink_bridge.commands.COMMANDS`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from mavlink_bridge.bridge import ACCEPTED, ONE_SHOT_MESSAGES
from mavlink_bridge.commands import COMMANDS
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


def markdown() -> str:
    """The three lists as Markdown tables (for ``docs/mavlink.md``); ends with a newline."""
    lines = ["## Sent", "", "| message | id | default rate | content |", "|---|---|---|---|"]
    for m in sent_messages():
        rate = "on request" if m.default_rate_hz is None else f"{m.default_rate_hz:g} Hz"
        lines.append(f"| {m.name} | {m.msg_id} | {rate} | {m.what} |")
    lines += ["", "## Accepted messages", "", "| message | id | what the bridge does |", "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in accepted_messages()]
    lines += ["", "## Commands (COMMAND_LONG / COMMAND_INT)", "", "| MAV_CMD | id | what the bridge does |",
              "|---|---|---|"]
    lines += [f"| {m.name} | {m.msg_id} | {m.does} |" for m in accepted_commands()]
    return "\n".join(lines) + "\n"
