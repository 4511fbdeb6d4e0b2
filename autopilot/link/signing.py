"""MAVLink 2 signing: keys, and a codec's signing state.

With a key every outgoing frame is signed (link id = the channel's number); with signing
required, incoming frames that are unsigned or wrongly signed are dropped by the codec and
counted, except HEARTBEAT and RADIO_STATUS, which may arrive unsigned (a radio's own
frames). SETUP_SIGNING installs a new key on every channel; an all-zero key disables
signing unless it is required. Keys follow MAVProxy's convention: SHA-256 of a passphrase,
or 64 hex digits in a file.
"""

from __future__ import annotations

import hashlib
import os
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["enable_signing", "disable_signing", "key_from_passphrase", "load_key", "UNSIGNED_ALLOWED"]

UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
SIGNING_EPOCH_S = 1420070400  # 1 January 2015, the signing timestamp's origin


def enable_signing(codec: mavlink.MAVLink, key: bytes, link_id: int, required: bool) -> None:
    s = codec.signing
    s.secret_key = key
    s.sign_outgoing = True
    s.link_id = link_id & 0xFF
    s.timestamp = max(s.timestamp, int((time.time() - SIGNING_EPOCH_S) * 100_000))

    def allow_unsigned(mav: Any, msg_id: int) -> bool:
        return not required or msg_id in UNSIGNED_ALLOWED

    s.allow_unsigned_callback = allow_unsigned


def disable_signing(codec: mavlink.MAVLink) -> None:
    codec.signing.secret_key = None
    codec.signing.sign_outgoing = False
    codec.signing.allow_unsigned_callback = None


def key_from_passphrase(passphrase: str) -> bytes:
    """MAVProxy's convention: the signing key is SHA-256 of the passphrase."""
    return hashlib.sha256(passphrase.encode()).digest()


def load_key(path_or_passphrase: str) -> bytes:
    if os.path.exists(path_or_passphrase):
        with open(path_or_passphrase, "rb") as f:
            data = f.read().strip()
        if len(data) == 64:
            return bytes.fromhex(data.decode())
        return key_from_passphrase(data.decode())
    return key_from_passphrase(path_or_passphrase)
