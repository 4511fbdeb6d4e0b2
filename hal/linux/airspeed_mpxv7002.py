"""MPXV7002DP pitot through a Linux IIO ADC (sysfs), zeroed at boot.

Volts = (raw + offset) x scale / 1000 x divider (the 0.5-4.5 V output needs a divider into
the ADC). P[kPa] = 5 (V / Vs) - 2.5 (ratiometric; Vs measured on a second channel when
wired, else the nominal 5.0 V). The zero offset is the mean of the first ``zero_samples``
readings, taken with the aircraft still; airspeed = sqrt(2 |dP| / rho0) (EAS).
Doubt (devices.md 5): the Overo MADC channel numbers and ranges are unconfirmed; they are
configuration ([board] adc_device, adc_channel, adc_vs_channel, pitot_divider).
"""

from __future__ import annotations

import math
from pathlib import Path

from hal.atmosphere import RHO0_KGPM3
from hal.contracts import AirspeedSample
from hal.mailbox import Latest

__all__ = ["Mpxv7002Airspeed", "PitotError"]


class PitotError(RuntimeError):
    """The ADC files are missing or unreadable; the message names the path."""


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
        self.dir = Path(device_dir)
        self.raw_path = self.dir / f"in_voltage{channel}_raw"
        self.scale = self._read_float(self.dir / f"in_voltage{channel}_scale", default=None)
        offset_path = self.dir / f"in_voltage{channel}_offset"
        self.offset = self._read_float(offset_path, default=0.0)
        self.vs_path = self.dir / f"in_voltage{vs_channel}_raw" if vs_channel is not None else None
        self.divider, self.clock = divider, clock
        self.zero_samples = zero_samples
        self._zero: list[float] = []
        self.zero_pa: float | None = None
        self._sample: Latest[AirspeedSample] = Latest()

    def _read_float(self, path: Path, default):
        try:
            return float(path.read_text().strip())
        except FileNotFoundError:
            if default is None:
                raise PitotError(f"{path} not found: is the IIO ADC driver loaded?") from None
            return default
        except ValueError:
            raise PitotError(f"{path} does not hold a number") from None

    def _volts(self, path: Path) -> float:
        return (self._read_float(path, None) + self.offset) * self.scale / 1000.0 * self.divider

    def poll(self) -> None:
        volts = self._volts(self.raw_path)
        vs = self._volts(self.vs_path) if self.vs_path else 5.0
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
