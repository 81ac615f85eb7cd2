"""describe: what is sent and accepted, from the bridge's own tables (docs/mavlink.md)."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from mavlink_bridge.bridge import ACCEPTED, ONE_SHOT_MESSAGES, MavlinkBridge
from mavlink_bridge.codec import message_class
from mavlink_bridge.commands import COMMANDS
from mavlink_bridge.describe import accepted_commands, accepted_messages, markdown, sent_messages
from mavlink_bridge.telemetry import STREAMS


def test_lists_come_from_the_tables() -> None:
    sent = sent_messages()
    assert [m.name for m in sent] == [s.name for s in STREAMS] + list(ONE_SHOT_MESSAGES.values())
    assert all(m.msg_id == message_class(m.msg_id).id and m.name == message_class(m.msg_id).msgname
               for m in sent)
    rates = {m.name: m.default_rate_hz for m in sent}
    assert rates["HEARTBEAT"] == 1.0 and rates["ATTITUDE"] == 50.0 and rates["AUTOPILOT_VERSION"] is None
    assert all(m.what for m in sent)
    assert [m.name for m in accepted_messages()] == [a.name for a in ACCEPTED]
    assert all(mav.mavlink_map[m.msg_id].msgname == m.name for m in accepted_messages())
    assert {c.msg_id for c in accepted_commands()} == set(COMMANDS) >= {400, 22, 21, 176, 410, 511, 512, 520}
    assert all(a.handle.__qualname__.startswith(MavlinkBridge.__name__) for a in ACCEPTED)


def test_markdown_names_everything() -> None:
    text = markdown()
    for m in sent_messages() + accepted_messages() + accepted_commands():
        assert f"| {m.name} | {m.msg_id} |" in text
    assert text.endswith("\n")
