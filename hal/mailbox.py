"""The one-slot mailbox behind every reader's ``read()``: the newest sample, returned once."""

from __future__ import annotations

from typing import Generic, TypeVar

__all__ = ["Latest"]

T = TypeVar("T")


class Latest(Generic[T]):
    def __init__(self) -> None:
        self._value: T | None = None

    def put(self, value: T) -> None:
        self._value = value

    def read(self) -> T | None:
        value, self._value = self._value, None
        return value
