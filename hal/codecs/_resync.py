"""Shared by the stream parsers: drop bytes until a frame header starts the buffer."""

from __future__ import annotations

__all__ = ["align_to_header"]


def align_to_header(buf: bytearray, header: bytes) -> tuple[bool, int]:
    """Discard everything before the first ``header`` in ``buf`` (in place).

    Returns (found, bytes discarded). When no header is present the buffer keeps only a
    trailing prefix of the header, which the next chunk may complete."""
    start = buf.find(header)
    if start >= 0:
        del buf[:start]
        return True, start
    keep = next((k for k in range(len(header) - 1, 0, -1) if buf.endswith(header[:k])), 0)
    dropped = len(buf) - keep
    del buf[:dropped]
    return False, dropped
