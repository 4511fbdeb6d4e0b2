"""UBX framing, sans-IO: bytes in, whole frames out (sync 0xB5 0x62, class, id, u16 length,
payload, two checksum bytes). Decoding a frame is pyubx2's job; this only finds frames in a
stream, skipping noise before a sync, and drops a header whose length exceeds MAX_PAYLOAD
(counted in ``oversized``) so a corrupted length can never make the buffer wait forever."""

from __future__ import annotations

__all__ = ["UbxFrameSplitter", "MAX_PAYLOAD", "SYNC"]

SYNC = b"\xb5\x62"
MAX_PAYLOAD = 1024
HEADER_AND_CHECKSUM = 8


class UbxFrameSplitter:
    def __init__(self) -> None:
        self._buffer = bytearray()
        self.oversized = 0

    def feed(self, data: bytes) -> list[bytes]:
        self._buffer += data
        frames: list[bytes] = []
        while True:
            start = self._buffer.find(SYNC)
            if start < 0:
                self._buffer.clear()
                return frames
            del self._buffer[:start]
            if len(self._buffer) < HEADER_AND_CHECKSUM:
                return frames
            length = int.from_bytes(self._buffer[4:6], "little")
            if length > MAX_PAYLOAD:
                del self._buffer[: len(SYNC)]
                self.oversized += 1
                continue
            if len(self._buffer) < HEADER_AND_CHECKSUM + length:
                return frames
            frames.append(bytes(self._buffer[: HEADER_AND_CHECKSUM + length]))
            del self._buffer[: HEADER_AND_CHECKSUM + length]
