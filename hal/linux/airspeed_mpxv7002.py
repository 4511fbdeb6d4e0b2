"""MPXV7002DP pitot through a Linux IIO ADC (sysfs), zeroed at boot.

Volts = the IIO channel's volts (``hal.linux.iio``) x divider (the 0.5-4.5 V output needs a divider into
the ADC). P[kPa] = 5 (V / Vs) - 2.5 (ratiometric; Vs measured on a second channel when
wired, else the nominal 5.0 V). The zero offset is the mean of the first ``zero_samples``
readings, taken with the aircraft still; airspeed = sqrt(2 |dP| / rho0) (EAS).
Doubt (docs/devices.md, section 5): the Overo MADC channel numbers and ranges are unconfirmed; they are
configuration ([board] adc_device, adc_channel, adc_vs_channel, pitot_divider).
"""

from __future__ import annotations

import math
from pathlib import Path

from hal.atmosphere import RHO0_KGPM3
from hal.contracts import AirspeedSample
from hal.linux.iio import IioChannel
from hal.mailbox import Latest

__all__ = ["Mpxv7002Airspeed"]


class Mpxv7002Airspeed:
    def __init__(
        self,
        device_dir: str | Path,
        channel: int,
        clock,
        divider: float = 1.5,
        vs_channel: int | None = None,
        zero_samples: int = 50,
    ) -> None:
        self.channel = IioChannel(device_dir, channel)
        self.vs = IioChannel(device_dir, vs_channel) if vs_channel is not None else None
        self.divider, self.clock = divider, clock
        self.zero_samples = zero_samples
        self._zero: list[float] = []
        self.zero_pa: float | None = None
        self._sample: Latest[AirspeedSample] = Latest()

    def poll(self) -> None:
        volts = self.channel.volts() * self.divider
        vs = self.vs.volts() * self.divider if self.vs is not None else 5.0
        dp_pa = (5.0 * volts / vs - 2.5) * 1000.0
        if self.zero_pa is None:
            self._zero.append(dp_pa)
            if len(self._zero) >= self.zero_samples:
                self.zero_pa = sum(self._zero) / len(self._zero)
            return
        dp = dp_pa - self.zero_pa
        self._sample.put(AirspeedSample(self.clock.now_us(), math.sqrt(2.0 * abs(dp) / RHO0_KGPM3), dp))

    def read(self) -> AirspeedSample | None:
        return self._sample.read()
