"""An SMBus-shaped I2C transport over a Unix datagram socket: what ``[board] i2c_bus =
"unix:PATH"`` selects, so the BMP085 driver talks to an emulated chip (SITL) with the same
calls it makes on smbus2.SMBus. Requests: ``R addr reg n`` or ``W addr reg value`` (bytes);
the reply is the data read, or one status byte for a write. A device that does not answer
within TIMEOUT_S is an OSError naming the socket, as a missing chip is on a real bus.
"""

from __future__ import annotations

import os
import socket
import tempfile

__all__ = ["SocketSMBus", "TIMEOUT_S"]

TIMEOUT_S = 0.5


class SocketSMBus:
    def __init__(self, path: str) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self._own = os.path.join(tempfile.mkdtemp(prefix="minave-i2c-"), "client")
        self.sock.bind(self._own)
        self.sock.settimeout(TIMEOUT_S)

    def _ask(self, request: bytes) -> bytes:
        try:
            self.sock.sendto(request, self.path)
            reply, _ = self.sock.recvfrom(64)
        except (TimeoutError, OSError) as err:
            raise OSError(f"I2C device behind {self.path} does not answer: {err}") from None
        return reply

    def read_byte_data(self, addr: int, reg: int) -> int:
        return self._ask(bytes([ord("R"), addr, reg, 1]))[0]

    def read_i2c_block_data(self, addr: int, reg: int, n: int) -> list[int]:
        return list(self._ask(bytes([ord("R"), addr, reg, n])))

    def write_byte_data(self, addr: int, reg: int, value: int) -> None:
        self._ask(bytes([ord("W"), addr, reg, value & 0xFF]))

    def close(self) -> None:
        self.sock.close()
        try:
            os.unlink(self._own)
            os.rmdir(os.path.dirname(self._own))
        except OSError:
            pass
