"""STATUSTEXT chunking."""

from __future__ import annotations

from mavlink_bridge.statustext import CHUNK_BYTES, MAX_CHUNKS, split_text, statustext_messages


def test_short_text_is_one_message_with_id_zero() -> None:
    (msg,) = statustext_messages(6, "armed", 7)
    assert (msg.severity, msg.text, msg.id, msg.chunk_seq) == (6, "armed", 0, 0)
    assert split_text("x" * CHUNK_BYTES) == [b"x" * CHUNK_BYTES]


def test_long_text_is_chunked_with_an_id_and_a_terminator() -> None:
    msgs = statustext_messages(4, "y" * 120, 9)
    assert [(m.id, m.chunk_seq, len(m.text)) for m in msgs] == [(9, 0, 50), (9, 1, 50), (9, 2, 20)]
    assert [len(c) for c in split_text("z" * 100)] == [50, 50, 0]  # an empty last chunk ends it


def test_chunks_never_split_a_utf8_character() -> None:
    text = "a" + "é" * 60  # 2-byte characters straddle the 50-byte boundary
    chunks = split_text(text)
    assert all(len(c) <= CHUNK_BYTES for c in chunks)
    assert b"".join(chunks).decode("utf-8") == text
    for c in chunks:
        c.decode("utf-8")


def test_very_long_text_is_cut_and_severity_clamped() -> None:
    assert len(split_text("w" * 10_000)) == MAX_CHUNKS
    assert statustext_messages(99, "x", 1)[0].severity == 7
