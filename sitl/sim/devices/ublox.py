"""The u-blox LEA-6S: acknowledges the driver's CFG steps, then sends each epoch as
NAV-POSLLH, NAV-VELNED, NAV-SOL and NAV-STATUS (built with pyubx2), as u-blox 6 does.

Every CFG message gets ACK-ACK (the receiver supports all the driver asks for); a message
that does not parse is dropped, as the receiver drops it. The fix state follows the reading:
a fix is 3-D with its satellites, a lost fix is reported as no fix (gpsFix 0, gpsfixOK 0),
never as silence, which is what a real receiver does while tracking nothing.
"""

from __future__ import annotations

from pyubx2 import GET, UBXMessage, UBXReader

from hal.codecs.ubx_frames import UbxFrameSplitter

__all__ = ["UbloxEmulator", "EPOCH_MESSAGES"]

EPOCH_MESSAGES = ("NAV-POSLLH", "NAV-VELNED", "NAV-SOL", "NAV-STATUS")


class UbloxEmulator:
    def __init__(self) -> None:
        self._frames = UbxFrameSplitter()
        self.configured: list[str] = []

    def feed(self, data: bytes) -> bytes:
        """The driver's bytes in; ACK-ACKs out."""
        out = b""
        for frame in self._frames.feed(data):
            try:
                msg = UBXReader.parse(frame, msgmode=1)  # SET: what a host sends
            except Exception:  # a frame the receiver cannot parse is dropped
                continue
            if msg.identity.startswith("CFG-"):
                self.configured.append(msg.identity)
                out += UBXMessage("ACK", "ACK-ACK", GET, clsID=frame[2], msgID=frame[3]).serialize()
        return out

    def emit(
        self,
        itow_ms: int,
        lat_deg: float,
        lon_deg: float,
        alt_msl_m: float,
        vel_ned_mps: tuple[float, float, float],
        fix: bool,
        num_sv: int = 9,
        h_acc_m: float = 1.5,
    ) -> bytes:
        vn, ve, vd = (round(v * 100) for v in vel_ned_mps)
        speed = round((vel_ned_mps[0] ** 2 + vel_ned_mps[1] ** 2 + vel_ned_mps[2] ** 2) ** 0.5 * 100)
        gspeed = round((vel_ned_mps[0] ** 2 + vel_ned_mps[1] ** 2) ** 0.5 * 100)
        gps_fix = 3 if fix else 0
        flags = 1 if fix else 0
        messages = (
            UBXMessage(
                "NAV",
                "NAV-POSLLH",
                GET,
                iTOW=itow_ms,
                lon=lon_deg,
                lat=lat_deg,
                height=round(alt_msl_m * 1000),
                hMSL=round(alt_msl_m * 1000),
                hAcc=round(h_acc_m * 1000),
                vAcc=round(h_acc_m * 1500),
            ),
            UBXMessage(
                "NAV",
                "NAV-VELNED",
                GET,
                iTOW=itow_ms,
                velN=vn,
                velE=ve,
                velD=vd,
                speed=speed,
                gSpeed=gspeed,
                sAcc=50,
            ),
            UBXMessage("NAV", "NAV-SOL", GET, iTOW=itow_ms, gpsFix=gps_fix, gpsfixOK=flags, numSV=num_sv if fix else 0),
            UBXMessage("NAV", "NAV-STATUS", GET, iTOW=itow_ms, gpsFix=gps_fix, gpsFixOk=flags),
        )
        return b"".join(m.serialize() for m in messages)
