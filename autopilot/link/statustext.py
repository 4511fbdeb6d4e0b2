"""STATUSTEXT longer than its 50-byte field, as MAVLink 2 carries it and ArduPilot sends it.

A text of up to 50 bytes is one message with id 0. A longer one is cut into 50-byte chunks
that share one non-zero ``id`` and count ``chunk_seq`` from 0; a chunk shorter than 50 bytes
(a NUL in the field) ends the text, so a text of an exact multiple of 50 bytes ends with an
empty chunk. A ground station that knows the scheme (QGroundControl, MAVProxy) joins them; an
older one shows each chunk as a line. A text is bounded at MAX_CHUNKS chunks (the rest is
cut, marked with "..."), so one message cannot flood a link.
"""

from __future__ import annotations

__all__ = ["FIELD_BYTES", "MAX_CHUNKS", "MAX_BYTES", "StatusTextIds", "chunks"]

FIELD_BYTES = 50
MAX_CHUNKS = 20
MAX_BYTES = FIELD_BYTES * MAX_CHUNKS - 1  # the last chunk keeps its NUL
ELLIPSIS = b"..."


class StatusTextIds:
    """The ids of long texts: 1..65535 in turn (0 means a single chunk)."""

    def __init__(self) -> None:
        self.last = 0

    def next(self) -> int:
        self.last = self.last % 0xFFFF + 1
        return self.last


def chunks(text: str, ids: StatusTextIds) -> list[tuple[bytes, int, int]]:
    """(text bytes, id, chunk_seq) of each STATUSTEXT that carries ``text``."""
    data = text.encode()
    if len(data) <= FIELD_BYTES:
        return [(data, 0, 0)]
    if len(data) > MAX_BYTES:
        data = data[: MAX_BYTES - len(ELLIPSIS)] + ELLIPSIS
    text_id = ids.next()
    parts = [data[i : i + FIELD_BYTES] for i in range(0, len(data), FIELD_BYTES)]
    if len(parts[-1]) == FIELD_BYTES:
        parts.append(b"")
    return [(part, text_id, seq) for seq, part in enumerate(parts)]
