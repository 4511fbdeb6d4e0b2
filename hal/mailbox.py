"""The one-slot mailbox behind every reader's ``read()``: the newest sample, returned once;
and one mailbox per sensor reader of a Board, for the backends that fill them all."""

from __future__ import annotations

from typing import Generic, TypeVar

from hal.contracts import AirspeedSample, BaroSample, BatterySample, GnssSample, ImuSample, RcSample, TruthSample

__all__ = ["Latest", "SensorMailboxes"]

T = TypeVar("T")


class Latest(Generic[T]):
    def __init__(self) -> None:
        self._value: T | None = None

    def put(self, value: T) -> None:
        self._value = value

    def read(self) -> T | None:
        value, self._value = self._value, None
        return value


class SensorMailboxes:
    """A mailbox for each of a Board's sensor readers (the MNAV backend, the null board)."""

    def __init__(self) -> None:
        self.imu: Latest[ImuSample] = Latest()
        self.gnss: Latest[GnssSample] = Latest()
        self.baro: Latest[BaroSample] = Latest()
        self.airspeed: Latest[AirspeedSample] = Latest()
        self.rc: Latest[RcSample] = Latest()
        self.truth: Latest[TruthSample] = Latest()
        self.battery: Latest[BatterySample] = Latest()
