"""The MINAVE I's battery sense: pack voltage and current on two IIO ADC channels.

The driver reports the pin voltages; the vehicle's battery monitor turns them into volts and
amperes with ArduPilot's calibration parameters (BATT_VOLT_MULT, BATT_AMP_PERVLT,
BATT_AMP_OFFSET), as ArduPilot's analog backend does. Doubt (docs/devices.md, section 5): the Overo MADC
channel numbers and the divider on the power module are unconfirmed; they are configuration
([board] battery_voltage_channel, battery_current_channel) and parameters.
"""

from __future__ import annotations

from hal.contracts import BatterySample, Clock
from hal.linux.iio import IioChannel
from hal.mailbox import Latest

__all__ = ["AdcBattery"]


SAMPLE_PERIOD_US = 100_000  # 10 Hz: the board's poll loop runs far faster than a battery changes


class AdcBattery:
    def __init__(self, device_dir: str, voltage_channel: int, current_channel: int | None, clock: Clock) -> None:
        self.voltage = IioChannel(device_dir, voltage_channel)
        self.current = IioChannel(device_dir, current_channel) if current_channel is not None else None
        self.clock = clock
        self._sample: Latest[BatterySample] = Latest()
        self._last_us: int | None = None

    def poll(self) -> None:
        now = self.clock.now_us()
        if self._last_us is not None and now - self._last_us < SAMPLE_PERIOD_US:
            return
        self._last_us = now
        current = self.current.volts() if self.current is not None else float("nan")
        self._sample.put(BatterySample(now, self.voltage.volts(), current))

    def read(self) -> BatterySample | None:
        return self._sample.read()
