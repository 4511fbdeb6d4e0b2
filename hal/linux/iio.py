"""One Linux IIO ADC channel through sysfs: volts at the pin = (raw + offset) x scale / 1000.

``in_voltageK_raw`` is read at each sample; ``in_voltageK_scale`` (mV per LSB) and the
optional ``in_voltageK_offset`` once, when the channel is opened. A missing or unreadable file
is an AdcError naming the path.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["IioChannel", "AdcError"]


class AdcError(RuntimeError):
    """An ADC file is missing or does not hold a number; the message names the path."""


def _read_number(path: Path, default: float | None) -> float:
    try:
        return float(path.read_text().strip())
    except FileNotFoundError:
        if default is None:
            raise AdcError(f"{path} not found: is the IIO ADC driver loaded?") from None
        return default
    except ValueError:
        raise AdcError(f"{path} does not hold a number") from None


class IioChannel:
    def __init__(self, device_dir: str | Path, channel: int) -> None:
        base = Path(device_dir)
        self.raw_path = base / f"in_voltage{channel}_raw"
        self.scale_mv = _read_number(base / f"in_voltage{channel}_scale", None)
        self.offset = _read_number(base / f"in_voltage{channel}_offset", 0.0)
        _read_number(self.raw_path, None)  # present now, or a clear error at start-up

    def volts(self) -> float:
        return (_read_number(self.raw_path, None) + self.offset) * self.scale_mv / 1000.0
