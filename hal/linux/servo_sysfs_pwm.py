"""Servos and ESC through the kernel's sysfs PWM ABI (/sys/class/pwm/pwmchipN).

Order: export -> period (20 ms, 50 Hz) -> duty_cycle -> enable, per channel. A pulse of
1000-2000 us is duty_cycle = pulse x 1000 ns. Trim, reverse and limits are applied by the
autopilot's mixer (SERVOn_* parameters); this driver only clamps to 800-2200 us.
"""

from __future__ import annotations

from pathlib import Path

from hal.linux.sysfs_export import export

__all__ = ["SysfsPwmServos", "PwmError"]

PERIOD_NS = 20_000_000


class PwmError(RuntimeError):
    """The PWM chip or a channel cannot be set up; the message names the path."""


class SysfsPwmServos:
    def __init__(self, chip_dir: str | Path, channels: list[int], initial_us: list[float] | None = None) -> None:
        self.chip = Path(chip_dir)
        if not (self.chip / "export").exists():
            raise PwmError(f"{self.chip}/export not found: no PWM chip there")
        self.channels = channels
        initial = initial_us or [1500.0] * len(channels)
        self._duty_files = []
        for ch, pulse in zip(channels, initial, strict=True):
            pwm = export(self.chip, "pwm", ch, "period", PwmError)
            (pwm / "period").write_text(str(PERIOD_NS))
            (pwm / "duty_cycle").write_text(str(int(pulse * 1000)))
            (pwm / "enable").write_text("1")
            self._duty_files.append(open(pwm / "duty_cycle", "w"))

    def write(self, pulses_us: tuple[float, ...]) -> None:
        for f, pulse in zip(self._duty_files, pulses_us, strict=False):
            f.seek(0)
            f.write(str(int(min(max(pulse, 800.0), 2200.0) * 1000)))
            f.flush()

    def close(self) -> None:
        for f in self._duty_files:
            f.close()
