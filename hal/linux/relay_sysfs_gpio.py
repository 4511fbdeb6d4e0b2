"""Relays through the kernel's sysfs GPIO ABI (/sys/class/gpio).

Per pin: export -> direction "out" (started low) -> value 0/1. Relay n is the n-th pin of
the board config's ``relay_pins``; ``set`` writes the value file at once (a few bytes to
sysfs, no disk).
"""

from __future__ import annotations

from pathlib import Path

from hal.linux.sysfs_export import export

__all__ = ["SysfsGpioRelays", "GpioError"]


class GpioError(RuntimeError):
    """A GPIO pin cannot be set up; the message names the path."""


class SysfsGpioRelays:
    def __init__(self, gpio_dir: str | Path, pins: list[int]) -> None:
        self.root = Path(gpio_dir)
        if not (self.root / "export").exists():
            raise GpioError(f"{self.root}/export not found: no sysfs GPIO there")
        self.count = len(pins)
        self._values = []
        for pin in pins:
            gpio = export(self.root, "gpio", pin, "direction", GpioError)
            (gpio / "direction").write_text("low")  # an output, off
            self._values.append(open(gpio / "value", "w"))

    def set(self, relay: int, on: bool) -> None:
        f = self._values[relay]
        f.seek(0)
        f.write("1" if on else "0")
        f.flush()

    def close(self) -> None:
        for f in self._values:
            f.close()
