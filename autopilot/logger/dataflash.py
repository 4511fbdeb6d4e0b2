"""ArduPilot's DataFlash (``.bin``) log format, as a pure encoder: record definitions to bytes.

Theory of operation
-------------------
A log is a run of records, each the bytes ``0xA3 0x95``, a one-byte type id and the type's
payload packed little-endian with no padding and no checksum. The length of each type is
declared once by an FMT record (type 128, which describes itself first), so a reader needs
nothing but the file. FMT gives the name (4 chars), the format characters (one per column,
below) and the column names; UNIT and MULT records name the unit and multiplier characters,
and one FMTU per type gives each column's unit and multiplier, which the viewers show.

:class:`Format` precompiles one ``struct.Struct`` per type, so a record costs one
``pack`` call. Scaled characters (``c C e E L``) carry integers: a record's ``pack`` takes
the stored integer (centi-units, 1e-7 degrees), as ArduPilot writes them; ``scaled``
converts an SI float for them. ``n N Z`` take ``bytes`` or ``str`` (truncated, NUL-padded).

Message names and columns are ArduPlane's where the quantity is ArduPlane's (LogStructure.h
and the libraries' logging), so MAVExplorer's graphs and UAVLogViewer's presets work; LYAP is
minave's own (the path-following law's signals: the paper's e_s, e_d, psi~, the particle's
arc length s, its rate and position, the vehicle in the same path frame, the course-rate
demand omega_d, the curvature at the particle, the roll-loop command u and the gains
k_omega, k_s, k_delta).
"""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass, field

__all__ = [
    "HEAD",
    "FMT_ID",
    "Format",
    "FORMATS",
    "BY_NAME",
    "UNITS",
    "MULTS",
    "preamble",
    "scaled",
    "FIRMWARE_TEXT",
]

HEAD = b"\xa3\x95"
FMT_ID = 128
FIRMWARE_TEXT = "ArduPlane V4.5.0-compatible minave"  # readers pick plane mode names from "ArduPlane"

# format character -> struct code (the scaled ones carry integers)
_STRUCT = {
    "a": "32h", "b": "b", "B": "B", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f", "d": "d",
    "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H", "e": "i", "E": "I", "L": "i",
    "M": "B", "q": "q", "Q": "Q",
}  # fmt: skip
_SCALE = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}
_TEXT = {"n", "N", "Z"}

# ArduPilot's unit and multiplier identifiers (AP_Logger/LogStructure.h)
UNITS: dict[str, str] = {
    "-": "", "#": "instance", "%": "%", "A": "A", "a": "Ah", "d": "deg", "E": "rad/s",
    "k": "deg/s", "m": "m", "n": "m/s", "o": "m/s/s", "O": "degC", "P": "Pa", "r": "rad",
    "s": "s", "S": "satellites", "V": "V", "D": "deglatitude", "U": "deglongitude",
    "Y": "us", "J": "Wh", "G": "Gauss", "e": "deg/s/s", "z": "Hz", "w": "Ohm", "q": "rpm",
}  # fmt: skip
MULTS: dict[str, float] = {"-": 0.0, "?": 1.0, "0": 1.0, "1": 10.0, "2": 100.0, "A": 1e-1,
                           "B": 1e-2, "C": 1e-3, "D": 1e-4, "E": 1e-5, "F": 1e-6, "G": 1e-7,
                           "!": 3.6, "/": 3600.0}  # fmt: skip


@dataclass(frozen=True)
class Format:
    """One record type: id, name, format characters, columns, units and multipliers."""

    msg_id: int
    name: str
    fmt: str
    columns: str
    units: str = ""
    mults: str = ""
    _struct: struct.Struct = field(init=False, repr=False, compare=False)
    _head: bytes = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        cols = self.columns.split(",")
        if len(cols) != len(self.fmt) or not 0 < len(self.name) <= 4 or len(self.fmt) > 16:
            raise ValueError(f"{self.name}: {len(self.fmt)} format characters for {len(cols)} columns")
        if (self.units and len(self.units) != len(self.fmt)) or (self.mults and len(self.mults) != len(self.fmt)):
            raise ValueError(f"{self.name}: units/multipliers do not match the columns")
        object.__setattr__(self, "_struct", struct.Struct("<" + "".join(_STRUCT[c] for c in self.fmt)))
        object.__setattr__(self, "_head", HEAD + bytes((self.msg_id,)))

    @property
    def length(self) -> int:
        """The record's length, header included (FMT's Length)."""
        return 3 + self._struct.size

    def pack(self, *values) -> bytes:
        """One record; text columns take bytes (the caller's, or ``text``'s)."""
        return self._head + self._struct.pack(*values)

    def definition(self) -> bytes:
        """This type's FMT record."""
        return FORMATS_FMT.pack(self.msg_id, self.length, _text(self.name), _text(self.fmt), _text(self.columns))

    def units_record(self, time_us: int) -> bytes:
        return FMTU.pack(time_us, self.msg_id, _text(self.units), _text(self.mults))


def _text(value: str | bytes) -> bytes:
    return value.encode("ascii", "replace") if isinstance(value, str) else value


def scaled(char: str, value: float) -> int:
    """An SI float as the stored integer of a scaled format character (clamped to its type)."""
    raw = round(value * _SCALE[char]) if value == value else 0  # NaN logs as 0
    lo, hi = {"c": (-32768, 32767), "C": (0, 65535), "e": (-(2**31), 2**31 - 1), "E": (0, 2**32 - 1)}.get(
        char, (-(2**31), 2**31 - 1)
    )
    return lo if raw < lo else hi if raw > hi else raw


FORMATS_FMT = Format(FMT_ID, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", "-b---", "-----")
UNIT = Format(177, "UNIT", "QbZ", "TimeUS,Id,Label", "s--", "F--")
FMTU = Format(176, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---")
MULT = Format(172, "MULT", "Qbd", "TimeUS,Id,Mult", "s--", "F--")

# ArduPlane's records (ids as LogStructure.h where it fixes one; the rest ours, below 128 or
# in the free range); columns as ArduPlane logs them, SI units at their multipliers.
_RECORDS = (
    FORMATS_FMT,
    UNIT,
    FMTU,
    MULT,
    Format(32, "PARM", "QNff", "TimeUS,Name,Value,Default", "s---", "F---"),
    Format(33, "MSG", "QZ", "TimeUS,Message", "s-", "F-"),
    Format(34, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn", "s---", "F---"),
    Format(35, "EV", "QB", "TimeUS,Id", "s-", "F-"),
    Format(36, "ERR", "QBB", "TimeUS,Subsys,ECode", "s--", "F--"),
    Format(37, "ATT", "QccccCCffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF",
           "sddddhhdh-", "FBBBBBB---"),
    Format(38, "GPS", "QBBIHBcLLeffffB", "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
           "s#---SmDUmnhnh-", "F----0BGGB000--"),
    Format(39, "IMU", "QBffffffIIfBBHH", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
           "s#EEEooo--O--zz", "F-000000-----00"),
    Format(40, "BARO", "QBffcfIffB", "TimeUS,I,Alt,Press,Temp,CRt,SMS,Offset,GndTemp,Health",
           "s#mPOnsmO-", "F-00B0C?0-"),
    Format(41, "ARSP", "QBffcffBBfB", "TimeUS,I,Airspeed,DiffPress,Temp,RawPress,Offset,U,H,Hp,Pri",
           "s#nPOPP----", "F-00B00----"),
    Format(42, "CTUN", "QccccfffffBfi", "TimeUS,NavRoll,Roll,NavPitch,Pitch,ThO,RdO,ThD,As,AsT,SAs,E2T,GU",
           "sdddd---nn---", "FBBBB---00---"),
    Format(43, "NTUN", "QfCCcfffLLfff", "TimeUS,Dist,TBrg,NavBrg,AltE,XT,XTi,AsE,TLat,TLng,TAW,TAT,TAsp",
           "smddmmmnDUmmn", "F0BBB0000GG00"),
    Format(44, "TECS", "Qfffffffffffffb",
           "TimeUS,h,dh,hdem,dhdem,spdem,sp,dsp,th,ph,pmin,pmax,dspdem,f,g",
           "smnmnnnn----o--", "F0000000----0--"),
    Format(45, "RCIN", "QHHHHHHHHHHHHHH", "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14",
           "sYYYYYYYYYYYYYY", "F??????????????"),
    Format(46, "RCOU", "QHHHHHHHHHHHHHH", "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14",
           "sYYYYYYYYYYYYYY", "F??????????????"),
    Format(47, "BAT", "QBfffffcfB", "TimeUS,I,Volt,VoltR,Curr,CurrTot,EnrgTot,Temp,Res,RemPct",
           "s#VVAaJOw%", "F-000!/?00"),
    Format(48, "POS", "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt", "sDUmmm", "FGG000"),
    Format(49, "ORGN", "QBLLe", "TimeUS,Type,Lat,Lng,Alt", "s#DUm", "F-GGB"),
    Format(50, "CMD", "QHHHffffLLfB", "TimeUS,CTot,CNum,CId,Prm1,Prm2,Prm3,Prm4,Lat,Lng,Alt,Frame",
           "s-------DUm-", "F-------GG0-"),
    Format(51, "PM", "QHHIIHHI", "TimeUS,NLon,NLoop,MaxT,Mem,Load,ErrL,LogDrop",
           "s---b%--", "F---0A--"),
    Format(52, "LYAP", "Qfffffffffffffff", "TimeUS,Es,Ed,PsiE,S,SDot,PN,PE,VN,VE,Wd,Kap,U,Kw,Ks,Kd",
           "smmrmnmmmmE-----", "F0000000000-----"),
    Format(55, "AETR", "Qhhhhhhf", "TimeUS,Ail,Elev,Thr,Rudd,Flap,Steer,SS", "s-------", "F-------"),
    Format(53, "FNCE", "QHHLLf", "TimeUS,Tot,Seq,Lat,Lng,Rad", "s--DUm", "F--GG0"),
    Format(54, "RALY", "QHHLLf", "TimeUS,Tot,Seq,Lat,Lng,Alt", "s--DUm", "F--GG0"),
    Format(56, "CAM", "QBHLLfffccC", "TimeUS,I,Img,Lat,Lng,Alt,RelAlt,GPSAlt,R,P,Y", "s#-DUmmmddh",
           "F--GG000BBB"),
)  # fmt: skip

FORMATS: tuple[Format, ...] = _RECORDS
BY_NAME: dict[str, Format] = {f.name: f for f in FORMATS}


def preamble(time_us: int) -> bytes:
    """FMT of every type (FMT's own first), the UNIT and MULT names and each type's FMTU."""
    parts = [f.definition() for f in FORMATS]
    parts += [UNIT.pack(time_us, ord(k), _text(v)) for k, v in UNITS.items()]
    parts += [MULT.pack(time_us, ord(k), v) for k, v in MULTS.items()]
    parts += [f.units_record(time_us) for f in FORMATS if f.units]
    return b"".join(parts)


def text(value: str, width: int = 64) -> bytes:
    """A text column's bytes (ASCII, truncated to ``width``)."""
    return value.encode("ascii", "replace")[:width]


def records(fmt: Format, rows: Iterable[tuple]) -> bytes:
    return b"".join(fmt.pack(*row) for row in rows)
