"""Byte transports for the link: UDP (udpin/udpout), the XBee serial pipe, a sink, memory.

A transport moves bytes and nothing else: ``read()`` returns what has arrived (never
blocking, at most MAX_BYTES_PER_READ), ``write(data)`` sends one datagram or chunk (a full
buffer drops it, never blocks the loop). ``parse_link_url`` is the one parser of the link
URLs a configuration names.
"""

from __future__ import annotations

import socket
from collections import deque
from typing import Protocol

__all__ = [
    "Transport",
    "UdpTransport",
    "SerialTransport",
    "SinkTransport",
    "MemoryTransport",
    "parse_link_url",
    "MAX_BYTES_PER_READ",
]

MAX_BYTES_PER_READ = 64 * 1024


class Transport(Protocol):
    name: str

    def read(self) -> bytes: ...

    def write(self, data: bytes) -> None: ...

    def close(self) -> None: ...


class UdpTransport:
    """udpout: send to a fixed address (and take replies); udpin: bind, answer the sender."""

    def __init__(self, mode: str, host: str, port: int) -> None:
        self.mode = mode
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.peer: tuple[str, int] | None
        if mode == "udpin":
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((host, port))
            self.peer = None
        else:
            self.sock.bind(("127.0.0.1" if host.startswith("127.") else "0.0.0.0", 0))
            self.peer = (host, port)
        self.name = f"{mode}:{host}:{port}"

    def read(self) -> bytes:
        chunks, total = [], 0
        while total < MAX_BYTES_PER_READ:
            try:
                data, addr = self.sock.recvfrom(65535)
            except OSError:  # nothing waiting (BlockingIOError) or a transient socket error
                break
            if self.mode == "udpin":
                self.peer = addr
            chunks.append(data)
            total += len(data)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        if self.peer is None:
            return
        try:
            self.sock.sendto(data, self.peer)
        except OSError:
            pass

    def close(self) -> None:
        self.sock.close()


class SerialTransport:
    """The XBee telemetry radio: a transparent serial pipe (pyserial)."""

    def __init__(self, port: str, baud: int) -> None:
        import serial

        self.port = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=0)
        self.name = f"serial:{port}:{baud}"

    def read(self) -> bytes:
        return bytes(self.port.read(MAX_BYTES_PER_READ))

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except Exception:  # a full radio buffer drops telemetry, never blocks the loop
            pass

    def close(self) -> None:
        self.port.close()


class SinkTransport:
    """A link that sends nowhere and never receives: the tlog's own telemetry channel."""

    name = "tlog"

    def read(self) -> bytes:
        return b""

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        pass


class MemoryTransport:
    """One end of an in-process byte pipe (bounded: a peer that stops reading loses the
    oldest chunks, as a radio would). ``pair()`` gives the two ends."""

    def __init__(self, name: str, inbox: deque[bytes], outbox: deque[bytes]) -> None:
        self.name = name
        self._inbox, self._outbox = inbox, outbox

    @classmethod
    def pair(cls, name: str = "memory", depth: int = 4096) -> tuple[MemoryTransport, MemoryTransport]:
        a: deque[bytes] = deque(maxlen=depth)
        b: deque[bytes] = deque(maxlen=depth)
        return cls(name, a, b), cls(name + "-peer", b, a)

    def read(self) -> bytes:
        chunks, total = [], 0
        while self._inbox and total < MAX_BYTES_PER_READ:
            chunk = self._inbox.popleft()
            chunks.append(chunk)
            total += len(chunk)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        self._outbox.append(data)

    def close(self) -> None:
        self._inbox.clear()


LINK_KINDS = ("udpin", "udpout", "serial")


def split_link_url(url: str) -> tuple[str, str, int]:
    """(kind, host or device, port or baud) of udpout:HOST:PORT, udpin:HOST:PORT or
    serial:DEVICE:BAUD; ValueError saying what is wrong."""
    try:
        kind, rest = url.split(":", 1)
        host, port = rest.rsplit(":", 1)
        number = int(port)
    except ValueError:
        raise ValueError(f"link {url!r} is not KIND:HOST:PORT ({', '.join(LINK_KINDS)})") from None
    if kind not in LINK_KINDS:
        raise ValueError(f"link {url!r}: kind {kind!r} unknown; expected {', '.join(LINK_KINDS)}")
    if not (0 <= number <= 65535 if kind != "serial" else number > 0):
        raise ValueError(f"link {url!r}: {number} is not a {'baud rate' if kind == 'serial' else 'port'}")
    return kind, host, number


def parse_link_url(url: str) -> Transport:
    """udpout:HOST:PORT, udpin:HOST:PORT or serial:DEVICE:BAUD -> a transport."""
    kind, host, number = split_link_url(url)
    if kind == "serial":
        return SerialTransport(host, number)
    return UdpTransport(kind, host, number)
