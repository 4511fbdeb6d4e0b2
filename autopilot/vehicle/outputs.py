"""Outputs of their own: servo channels past the four flight channels, and relays.

ArduPilot's AP_ServoRelayEvents: DO_SET_SERVO holds a channel at a pulse, DO_REPEAT_SERVO
toggles it between that pulse and its rest (1500 us, ArduPilot's SERVOn_TRIM default) a
number of times, each state for half the period; DO_SET_RELAY switches a relay (2: toggle),
DO_REPEAT_RELAY toggles it a number of times the same way. A new command on an output ends
the repetition running on it. Channels are numbered as a ground station numbers them (1..N,
``Board.servo_count``); 1..4 fly the aircraft and are refused. Relays are numbered from 0.
``pulses`` gives the channels 5..N each control cycle, after the mixer's four; ``update``
steps the repetitions on the board clock. The camera drives its trigger through here too.
"""

from __future__ import annotations

from dataclasses import dataclass

from hal.contracts import RelayOutput

__all__ = ["AuxOutputs", "FLIGHT_CHANNELS", "REST_US"]

FLIGHT_CHANNELS = 4  # aileron, elevator, throttle, rudder
REST_US = 1500.0
PULSE_RANGE_US = (500.0, 2500.0)


@dataclass
class _Repeat:
    """An output toggling: ``left`` changes to go, each ``half_us`` after the last."""

    left: int
    half_us: int
    next_us: int
    pulse_us: float = 0.0  # a servo's pulse (its other state is REST_US)


class AuxOutputs:
    def __init__(self, servo_count: int, relays: RelayOutput | None) -> None:
        self.servo_count = max(servo_count, FLIGHT_CHANNELS)
        self._pulses = [REST_US] * (self.servo_count - FLIGHT_CHANNELS)
        self.relays = relays
        self.relay_states = [False] * (relays.count if relays is not None else 0)
        self._servo_repeats: dict[int, _Repeat] = {}
        self._relay_repeats: dict[int, _Repeat] = {}

    @property
    def pulses(self) -> tuple[float, ...]:
        return tuple(self._pulses)

    def servo_problem(self, channel: int, pulse_us: float) -> str | None:
        if channel <= FLIGHT_CHANNELS:
            return f"servo {channel} flies the aircraft"
        if channel > self.servo_count:
            return f"no servo output {channel} (the board drives {self.servo_count})"
        lo, hi = PULSE_RANGE_US
        if not lo <= pulse_us <= hi:
            return f"pulse {pulse_us:g} us outside {lo:g}..{hi:g}"
        return None

    def relay_problem(self, relay: int) -> str | None:
        if not 0 <= relay < len(self.relay_states):
            return f"no relay {relay} (the board has {len(self.relay_states)})"
        return None

    def set_servo(self, channel: int, pulse_us: float) -> str | None:
        why = self.servo_problem(channel, pulse_us)
        if why is None:
            self._servo_repeats.pop(channel, None)
            self._pulses[channel - FLIGHT_CHANNELS - 1] = pulse_us
        return why

    def repeat_servo(self, channel: int, pulse_us: float, count: int, period_s: float, now_us: int) -> str | None:
        why = self.set_servo(channel, pulse_us)
        if why is None and count > 0 and period_s > 0:
            half = max(int(period_s * 5e5), 1)
            self._servo_repeats[channel] = _Repeat(2 * count - 1, half, now_us + half, pulse_us)
        return why

    def set_relay(self, relay: int, state: int) -> str | None:
        """State 0 off, 1 on, 2 toggle."""
        why = self.relay_problem(relay)
        if why is None:
            self._relay_repeats.pop(relay, None)
            self._drive(relay, not self.relay_states[relay] if state == 2 else bool(state))
        return why

    def repeat_relay(self, relay: int, count: int, period_s: float, now_us: int) -> str | None:
        why = self.set_relay(relay, 2)
        if why is None and count > 0 and period_s > 0:
            half = max(int(period_s * 5e5), 1)
            self._relay_repeats[relay] = _Repeat(2 * count - 1, half, now_us + half)
        return why

    def _drive(self, relay: int, on: bool) -> None:
        self.relay_states[relay] = on
        if self.relays is not None:
            self.relays.set(relay, on)

    def update(self, now_us: int) -> None:
        for channel, r in list(self._servo_repeats.items()):
            if now_us >= r.next_us:
                k = channel - FLIGHT_CHANNELS - 1
                self._pulses[k] = REST_US if self._pulses[k] == r.pulse_us else r.pulse_us
                r.left -= 1
                r.next_us += r.half_us
                if r.left <= 0:
                    del self._servo_repeats[channel]
        for relay, r in list(self._relay_repeats.items()):
            if now_us >= r.next_us:
                self._drive(relay, not self.relay_states[relay])
                r.left -= 1
                r.next_us += r.half_us
                if r.left <= 0:
                    del self._relay_repeats[relay]
