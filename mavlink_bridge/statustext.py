"""STATUSTEXT chunking (MAVLink 2: ``id`` and ``chunk_seq`` for texts over 50 bytes).

A text of at most :data:`CHUNK_BYTES` UTF-8 bytes is one message with ``id`` 0. A
longer text is split into chunks of at most 50 bytes, never inside a UTF-8 character,
all with the same non-zero ``id`` and ``chunk_seq`` 0, 1, ...; a receiver knows the
last chunk by its NUL padding, so when the last chunk is exactly 50 bytes an empty
chunk follows. At most :data:`MAX_CHUNKS` chunks are sent; longer texts are cut.
"""

from __future__ import annotations

from mavlink_bridge.codec import mav

#: STATUSTEXT.text length, bytes.
CHUNK_BYTES = 50
#: Longest text sent, in chunks.
MAX_CHUNKS = 8


def split_text(text: str) -> list[bytes]:
    """``text`` as UTF-8 chunks of at most :data:`CHUNK_BYTES` bytes (see the module docstring).

    Examples
    --------
    >>> [len(c) for c in split_text("x" * 120)]
    [50, 50, 20]
    >>> [len(c) for c in split_text("x" * 100)]
    [50, 50, 0]
    """
    data = text.encode("utf-8")
    if len(data) <= CHUNK_BYTES:
        return [data]
    chunks: list[bytes] = []
    start = 0
    while start < len(data) and len(chunks) < MAX_CHUNKS:
        end = min(start + CHUNK_BYTES, len(data))
        while end < len(data) and end > start and (data[end] & 0xC0) == 0x80:
            end -= 1  # do not split a multi-byte character
        chunks.append(data[start:end])
        start = end
    if len(chunks[-1]) == CHUNK_BYTES and len(chunks) < MAX_CHUNKS:
        chunks.append(b"")
    return chunks


def statustext_messages(severity: int, text: str, text_id: int) -> list[mav.MAVLink_statustext_message]:
    """The STATUSTEXT message(s) for one text; ``text_id`` (1..65535) is used if it needs chunks."""
    chunks = split_text(text)
    sev = max(0, min(7, int(severity)))
    if len(chunks) == 1:
        return [mav.MAVLink_statustext_message(sev, chunks[0], 0, 0)]
    return [mav.MAVLink_statustext_message(sev, c, text_id, seq) for seq, c in enumerate(chunks)]
