"""The battery monitor and its failsafes, as ArduPlane has them (``AP_BattMonitor``,
``ArduPlane/events.cpp``).

Theory of operation
-------------------
The board reports the voltage and current monitor outputs at its ADC pins
(``hal.contracts.BatterySample``); BATT_MONITOR 3 reads the voltage only, 4 the voltage and
current, 0 switches the monitor off. Volts = pin x BATT_VOLT_MULT; amperes = (pin -
BATT_AMP_OFFSET) x BATT_AMP_PERVLT; consumed mAh integrates the current over the board's clock;
remaining % = 100 (BATT_CAPACITY - used) / BATT_CAPACITY (-1 without a current sense). The
monitor is healthy while samples arrive (within BATT_TIMEOUT_S).

Two failsafe levels, low and critical, each reached by voltage or by capacity: a voltage must
stay below BATT_LOW_VOLT (BATT_CRT_VOLT) for BATT_LOW_TIMER, capacity triggers at once when
the remaining mAh falls to BATT_LOW_MAH (BATT_CRT_MAH); a threshold of 0 is off. They are
checked only while armed, critical first; the level only rises (a recovering voltage does not
clear it) and never fires twice; disarming resets it. The action of each level is
BATT_FS_LOW_ACT / BATT_FS_CRT_ACT: 0 report only, 1 RTL, 2 land, which on this aircraft (no
landing sequence yet) is RTL, as ArduPlane does without one. Without a monitor every field
reads as unknown (voltage UINT16_MAX, current and remaining -1), which is what SYS_STATUS and
BATTERY_STATUS carry.

A critical threshold above its low one (BATT_CRT_VOLT over BATT_LOW_VOLT, BATT_CRT_MAH over
BATT_LOW_MAH, both on) is a refused parameter pair. The arming checks are ArduPilot's
(``AP_BattMonitor_Backend::arming_checks``): a configured monitor without data, a voltage
below BATT_ARM_VOLT or the low or critical voltage, a remaining capacity below BATT_ARM_MAH or
at the low or critical capacity each refuse arming, naming the figures (the thresholds act at
once here, without BATT_LOW_TIMER). A monitor that had data and falls silent for
BATT_TIMEOUT_S is a failure: said once (CRITICAL), shown as unhealthy in SYS_STATUS, and said
again when its data returns; the failsafe levels wait, neither firing nor clearing on no data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from autopilot.params import ParamPair, ParamRegistry, ParamSpec
from hal.contracts import BatterySample

__all__ = ["PARAMS", "PAIRS", "BatteryReading", "NO_BATTERY", "BatteryMonitor", "BatteryEvent", "Level"]

BATT_TIMEOUT_S = 3.0
MONITOR_OFF, MONITOR_VOLTAGE, MONITOR_VOLTAGE_CURRENT = 0, 3, 4
ACTION_NONE, ACTION_RTL, ACTION_LAND = 0, 1, 2
US_PER_HOUR = 3_600_000_000

PARAMS = (
    ParamSpec(
        "BATT_MONITOR",
        MONITOR_OFF,
        0,
        4,
        "",
        "0 off, 3 analog voltage, 4 analog voltage and current",
        integer=True,
        choices=(MONITOR_OFF, MONITOR_VOLTAGE, MONITOR_VOLTAGE_CURRENT),
    ),
    ParamSpec("BATT_CAPACITY", 3300, 0, 100_000, "mAh", "pack capacity", integer=True),
    ParamSpec("BATT_VOLT_MULT", 10.1, 0.0, 100.0, "", "pack volts per volt at the voltage pin"),
    ParamSpec("BATT_AMP_PERVLT", 17.0, 0.0, 1000.0, "A/V", "amperes per volt at the current pin"),
    ParamSpec("BATT_AMP_OFFSET", 0.0, -5.0, 5.0, "V", "current pin voltage at zero current"),
    ParamSpec("BATT_LOW_VOLT", 0.0, 0.0, 100.0, "V", "low-battery voltage (0: off)"),
    ParamSpec("BATT_CRT_VOLT", 0.0, 0.0, 100.0, "V", "critical-battery voltage (0: off)"),
    ParamSpec("BATT_LOW_MAH", 0, 0, 100_000, "mAh", "low-battery remaining capacity (0: off)", integer=True),
    ParamSpec("BATT_CRT_MAH", 0, 0, 100_000, "mAh", "critical-battery remaining capacity (0: off)", integer=True),
    ParamSpec("BATT_LOW_TIMER", 10.0, 0.0, 120.0, "s", "a voltage below its threshold this long triggers"),
    ParamSpec("BATT_FS_LOW_ACT", 0, 0, 2, "", "low battery: 0 report, 1 RTL, 2 land (RTL here)", integer=True),
    ParamSpec("BATT_FS_CRT_ACT", 0, 0, 2, "", "critical battery: 0 report, 1 RTL, 2 land (RTL here)", integer=True),
    ParamSpec("BATT_ARM_VOLT", 0.0, 0.0, 100.0, "V", "arming refused below this voltage (0: off)"),
    ParamSpec(
        "BATT_ARM_MAH", 0, 0, 100_000, "mAh", "arming refused below this remaining capacity (0: off)", integer=True
    ),
)
PAIRS = (
    ParamPair("BATT_CRT_VOLT", "BATT_LOW_VOLT", zero_is_off=True),
    ParamPair("BATT_CRT_MAH", "BATT_LOW_MAH", zero_is_off=True),
)


class Level:
    NONE, LOW, CRITICAL = 0, 1, 2
    NAMES = {0: "none", 1: "low", 2: "critical"}


@dataclass(frozen=True, slots=True)
class BatteryReading:
    voltage_mv: int  # 0xFFFF: unknown
    current_ca: int  # centiamperes; -1: unknown
    consumed_mah: int  # -1: unknown
    remaining_pct: int  # -1: unknown


NO_BATTERY = BatteryReading(0xFFFF, -1, -1, -1)


@dataclass(frozen=True, slots=True)
class BatteryEvent:
    level: int
    action: int
    text: str


class BatteryMonitor:
    def __init__(self) -> None:
        self.voltage_v = math.nan
        self.current_a = math.nan
        self.consumed_mah = 0.0
        self.last_us: int | None = None
        self.level = Level.NONE
        self._low_since_us: int | None = None
        self._crt_since_us: int | None = None
        self.silent = False  # had data, has had none for BATT_TIMEOUT_S (reported)

    def on_sample(self, s: BatterySample, p: ParamRegistry) -> None:
        volts = s.voltage_pin_v * p["BATT_VOLT_MULT"]
        if not math.isfinite(volts) or volts < 0:
            return  # refused at entry; the last good reading stands
        amps = (s.current_pin_v - p["BATT_AMP_OFFSET"]) * p["BATT_AMP_PERVLT"]
        if p["BATT_MONITOR"] == MONITOR_VOLTAGE_CURRENT and math.isfinite(amps):
            if self.last_us is not None and 0 < s.t_us - self.last_us < BATT_TIMEOUT_S * 1e6:
                self.consumed_mah += max(amps, 0.0) * (s.t_us - self.last_us) * 1000.0 / US_PER_HOUR
            self.current_a = amps
        self.voltage_v = volts
        self.last_us = s.t_us

    def healthy(self, now_us: int, p: ParamRegistry) -> bool:
        return bool(p["BATT_MONITOR"]) and self.last_us is not None and now_us - self.last_us < BATT_TIMEOUT_S * 1e6

    def remaining_mah(self, p: ParamRegistry) -> float | None:
        if p["BATT_MONITOR"] != MONITOR_VOLTAGE_CURRENT or not math.isfinite(self.current_a):
            return None
        return p["BATT_CAPACITY"] - self.consumed_mah

    def reading(self, now_us: int, p: ParamRegistry) -> BatteryReading:
        if not self.healthy(now_us, p):
            return NO_BATTERY
        millivolts = min(int(round(self.voltage_v * 1000)), 0xFFFE)
        remaining = self.remaining_mah(p)
        if remaining is None:
            return BatteryReading(millivolts, -1, -1, -1)
        capacity = p["BATT_CAPACITY"]
        percent = int(max(0.0, min(100.0, 100.0 * remaining / capacity))) if capacity > 0 else -1
        return BatteryReading(millivolts, int(round(self.current_a * 100)), int(round(self.consumed_mah)), percent)

    def arming_failures(self, now_us: int, p: ParamRegistry) -> list[str]:
        """Why a configured monitor refuses arming; [] without a monitor or when all is well."""
        if not p["BATT_MONITOR"]:
            return []
        if not self.healthy(now_us, p):
            return ["battery monitor has no data"]
        problems = []
        volts = self.voltage_v
        for name, what in (("BATT_ARM_VOLT", "arming"), ("BATT_LOW_VOLT", "low"), ("BATT_CRT_VOLT", "critical")):
            if p[name] and volts < p[name]:
                problems.append(f"battery {volts:.2f} V below {what} voltage {p[name]:.2f} V ({name})")
        remaining = self.remaining_mah(p)
        if remaining is not None:
            if p["BATT_ARM_MAH"] and remaining < p["BATT_ARM_MAH"]:
                problems.append(f"battery {remaining:.0f} mAh left, below arming capacity {p['BATT_ARM_MAH']:.0f}")
            for name, what in (("BATT_LOW_MAH", "low"), ("BATT_CRT_MAH", "critical")):
                if p[name] and remaining <= p[name]:
                    problems.append(f"battery {remaining:.0f} mAh left, at {what} capacity {p[name]:.0f} ({name})")
        return problems

    def health_change(self, now_us: int, p: ParamRegistry) -> tuple[bool, str] | None:
        """(healthy, what to say) when a monitor that had data falls silent or speaks again."""
        if not p["BATT_MONITOR"] or self.last_us is None:
            self.silent = False
            return None
        healthy = self.healthy(now_us, p)
        if healthy == (not self.silent):
            return None
        self.silent = not healthy
        if healthy:
            return True, "Battery monitor: data again"
        return False, f"Battery monitor failed: no data for {BATT_TIMEOUT_S:g} s"

    def _below(self, volts: float, since: int | None, now_us: int, timer_s: float) -> tuple[bool, int | None]:
        if not volts or not self.voltage_v < volts:
            return False, None
        since = now_us if since is None else since
        return now_us - since >= timer_s * 1e6, since

    def check(self, now_us: int, armed: bool, p: ParamRegistry) -> BatteryEvent | None:
        """The failsafe level reached by this call, once; None when nothing new happened."""
        if not armed:
            self.level, self._low_since_us, self._crt_since_us = Level.NONE, None, None
            return None
        if not self.healthy(now_us, p):
            return None
        timer = p["BATT_LOW_TIMER"]
        crt_volt, self._crt_since_us = self._below(p["BATT_CRT_VOLT"], self._crt_since_us, now_us, timer)
        low_volt, self._low_since_us = self._below(p["BATT_LOW_VOLT"], self._low_since_us, now_us, timer)
        remaining = self.remaining_mah(p)
        crt_mah = bool(p["BATT_CRT_MAH"]) and remaining is not None and remaining <= p["BATT_CRT_MAH"]
        low_mah = bool(p["BATT_LOW_MAH"]) and remaining is not None and remaining <= p["BATT_LOW_MAH"]
        for level, hit, act in (
            (Level.CRITICAL, crt_volt or crt_mah, "BATT_FS_CRT_ACT"),
            (Level.LOW, low_volt or low_mah, "BATT_FS_LOW_ACT"),
        ):
            if hit:
                if level <= self.level:
                    return None
                self.level = level
                used = f", {self.consumed_mah:.0f} mAh used" if remaining is not None else ""
                text = f"Battery {Level.NAMES[level]}: {self.voltage_v:.2f} V{used}"
                return BatteryEvent(level, int(p[act]), text)
        return None
