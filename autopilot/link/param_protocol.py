"""The parameter protocol, as an ArduPilot-dialect autopilot serves it.

Values are C-cast (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST): an integer parameter
travels as the integer converted to float, with the narrowest integer type that holds its
range (INT8, INT16, INT32, as ArduPilot's AP_Int8/16/32); PARAM_SET is read back the same
way. PARAM_REQUEST_LIST queues every index and the core sends a bounded number per poll;
param_count never changes while the daemon runs. A PARAM_SET is echoed on every channel
with the same name and type: the new value, or the kept one with a STATUSTEXT that says
why it was refused. ``param_pck`` builds the @PARAM/param.pck file that MAVLink FTP serves
(ArduPilot's packed format: sorted names sharing prefixes, optional defaults).
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.link.channel import Channel
from autopilot.params import ParamError, ParamRegistry, ParamSpec

if TYPE_CHECKING:
    from autopilot.link.context import LinkContext

__all__ = ["ParamProtocol", "param_type", "param_pck", "PCK_MAGIC", "PCK_MAGIC_DEFAULTS"]

M = mavlink
PARAMS_PER_POLL = 40
PCK_MAGIC = 0x671B
PCK_MAGIC_DEFAULTS = 0x671C
_PCK_TYPES = {M.MAV_PARAM_TYPE_INT8: (1, "<b"), M.MAV_PARAM_TYPE_INT16: (2, "<h"), M.MAV_PARAM_TYPE_INT32: (3, "<i")}


def param_type(spec: ParamSpec) -> int:
    if not spec.integer:
        return int(M.MAV_PARAM_TYPE_REAL32)
    if -128 <= spec.min and spec.max <= 127:
        return int(M.MAV_PARAM_TYPE_INT8)
    if -32768 <= spec.min and spec.max <= 32767:
        return int(M.MAV_PARAM_TYPE_INT16)
    return int(M.MAV_PARAM_TYPE_INT32)


def _pack_value(ptype: int, value: float) -> tuple[int, bytes]:
    if ptype in _PCK_TYPES:
        code, fmt = _PCK_TYPES[ptype]
        return code, struct.pack(fmt, int(value))
    return 4, struct.pack("<f", value)


def param_pck(reg: ParamRegistry, with_defaults: bool = False) -> bytes:
    """The packed parameter file: u16 magic, u16 count, u16 count; then per entry a type
    byte (high nibble bit 0: a default follows), a byte (name length - 1 << 4 | characters
    shared with the previous name), the rest of the name, the value, the default."""
    names = sorted(reg.names())
    out = bytearray(struct.pack("<HHH", PCK_MAGIC_DEFAULTS if with_defaults else PCK_MAGIC, len(names), len(names)))
    previous = ""
    for name in names:
        spec = reg.spec(name)
        ptype = param_type(spec)
        value = reg[name]
        code, packed = _pack_value(ptype, value)
        shared = 0
        while shared < min(len(previous), len(name) - 1, 15) and previous[shared] == name[shared]:
            shared += 1
        suffix = name[shared:].encode()
        flags = 0
        default = b""
        if with_defaults and spec.default != value:
            flags = 1
            default = _pack_value(ptype, spec.default)[1]
        out += bytes([code | flags << 4, (len(suffix) - 1) << 4 | shared]) + suffix + packed + default
        previous = name
    return bytes(out)


def _name(field: Any) -> str:
    return field.rstrip("\x00") if isinstance(field, str) else bytes(field).rstrip(b"\x00").decode("ascii", "replace")


class ParamProtocol:
    def __init__(self, core: LinkContext) -> None:
        self.core = core

    @property
    def reg(self) -> ParamRegistry:
        return self.core.vehicle.params

    def value_message(self, name: str) -> Any:
        reg = self.reg
        return M.MAVLink_param_value_message(
            name.encode(), reg[name], param_type(reg.spec(name)), len(reg), reg.index(name)
        )

    def on_request_list(self, ch: Channel, msg: Any, now_us: int) -> None:
        ch.param_queue.clear()
        ch.param_queue.extend(range(len(self.reg)))

    def poll(self, ch: Channel) -> None:
        names = self.reg.names()
        for _ in range(min(PARAMS_PER_POLL, len(ch.param_queue))):
            ch.send(self.value_message(names[ch.param_queue.popleft()]))

    def on_request_read(self, ch: Channel, msg: Any, now_us: int) -> None:
        reg = self.reg
        name = _name(msg.param_id)
        if msg.param_index >= 0:
            names = reg.names()
            if msg.param_index >= len(names):
                self.core.statustext(M.MAV_SEVERITY_WARNING, f"No parameter index {msg.param_index}")
                return
            name = names[msg.param_index]
        if name not in reg:
            self.core.statustext(M.MAV_SEVERITY_WARNING, f"Unknown parameter {name}")
            return
        ch.send(self.value_message(name))

    def on_set(self, ch: Channel, msg: Any, now_us: int) -> None:
        reg = self.reg
        name = _name(msg.param_id)
        if name not in reg:
            self.core.statustext(M.MAV_SEVERITY_WARNING, f"Unknown parameter {name}")
            return
        try:
            reg.set(name, float(msg.param_value))  # C-cast: an integer arrives as its float value
        except ParamError as err:
            self.core.statustext(M.MAV_SEVERITY_WARNING, f"Refused: {err}")
        else:
            self.core.params_changed()
        for each in self.core.channels:
            each.send(self.value_message(name))
