"""Parameter registry: every tunable is data, declared beside the module that owns it.

Theory of operation
-------------------
A module declares a tuple of :class:`ParamSpec` (name <= 16 characters, default, range,
SI unit, description; every parameter acts live, no restart needed). A
module may also declare :class:`ParamPair` limits that must stay ordered (THR_MIN below
THR_MAX, ARSPD_MIN below TRIM_ARSPD...): a set that would cross a pair is refused with a
message naming both parameters and the old value is kept. The daemon gathers every module's
specs into one :class:`ParamRegistry`, which validates values, notifies listeners when a
value changes (the running loop rebuilds its gain dataclasses from them, so every other
parameter acts live), persists the set atomically (``autopilot.atomic_file``), and reads and
writes MAVProxy ``.param`` files. The MAVLink adapter serves the registry as PARAM_*; it
never keeps a copy of its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from autopilot.atomic_file import write_atomic

__all__ = ["ParamSpec", "ParamPair", "ParamRegistry", "ParamError"]


class ParamError(ValueError):
    """A parameter name or value was refused; the message says why."""


@dataclass(frozen=True, slots=True)
class ParamSpec:
    name: str
    default: float
    min: float
    max: float
    unit: str
    description: str
    integer: bool = False
    choices: tuple[float, ...] = ()  # when given, the only values allowed (an enumeration)

    def __post_init__(self) -> None:
        if not 0 < len(self.name) <= 16 or not self.name.isascii():
            raise ParamError(f"parameter name {self.name!r} must be 1-16 ASCII characters")
        if not self.min <= self.default <= self.max:
            raise ParamError(f"{self.name}: default {self.default} outside [{self.min}, {self.max}]")
        if self.choices and self.default not in self.choices:
            raise ParamError(f"{self.name}: default {self.default} is not one of its choices")

    def check(self, value: float) -> float:
        """Return ``value`` as this parameter's type, or raise ParamError naming the problem."""
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ParamError(f"{self.name}: value {value!r} is not a number")
        value = float(value)
        if not math.isfinite(value):
            raise ParamError(f"{self.name}: value {value} is not finite")
        if not self.min <= value <= self.max:
            raise ParamError(f"{self.name}: {value:g} {self.unit} outside range [{self.min:g}, {self.max:g}]")
        if self.integer:
            if value != int(value):
                raise ParamError(f"{self.name}: {value:g} is not an integer")
            value = float(int(value))
        if self.choices and value not in self.choices:
            allowed = ", ".join(f"{c:g}" for c in self.choices)
            raise ParamError(f"{self.name}: {value:g} is not one of {allowed}")
        return value


@dataclass(frozen=True, slots=True)
class ParamPair:
    """Two parameters that must stay ordered: ``lower + margin <= upper``. With ``zero_is_off``
    a value of 0 switches its parameter off and the pair holds whatever the other is
    (BATT_CRT_VOLT below BATT_LOW_VOLT only while both thresholds are on)."""

    lower: str
    upper: str
    margin: float = 0.0
    zero_is_off: bool = False

    def problem(self, values: dict[str, float]) -> str | None:
        lo, hi = values[self.lower], values[self.upper]
        if lo + self.margin <= hi or (self.zero_is_off and 0.0 in (lo, hi)):
            return None
        gap = f" by at least {self.margin:g}" if self.margin else ""
        return f"{self.lower} {lo:g} must stay below {self.upper} {hi:g}{gap}"


Listener = Callable[[str, float], None]


class ParamRegistry:
    """All parameters of one vehicle, in declaration order."""

    def __init__(self, specs: Iterable[ParamSpec] = (), pairs: Iterable[ParamPair] = ()) -> None:
        self._specs: dict[str, ParamSpec] = {}
        self._values: dict[str, float] = {}
        self._listeners: list[Listener] = []
        self._pairs: list[ParamPair] = []
        self.declare(specs)
        self.declare_pairs(pairs)

    def declare_pairs(self, pairs: Iterable[ParamPair]) -> None:
        for pair in pairs:
            for name in (pair.lower, pair.upper):
                self.spec(name)
            problem = pair.problem(self._values)
            if problem:
                raise ParamError(f"defaults break a limit pair: {problem}")
            self._pairs.append(pair)

    def _pair_problem(self, proposed: dict[str, float]) -> str | None:
        values = self._values | proposed
        for pair in self._pairs:
            if pair.lower in proposed or pair.upper in proposed:
                problem = pair.problem(values)
                if problem:
                    return problem
        return None

    def pairs(self) -> tuple[ParamPair, ...]:
        """The limit pairs that must stay ordered."""
        return tuple(self._pairs)

    def declare(self, specs: Iterable[ParamSpec]) -> None:
        for spec in specs:
            if spec.name in self._specs:
                raise ParamError(f"parameter {spec.name} declared twice")
            self._specs[spec.name] = spec
            self._values[spec.name] = spec.default

    def __contains__(self, name: str) -> bool:
        return name in self._specs

    def __getitem__(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def __len__(self) -> int:
        return len(self._specs)

    def names(self) -> list[str]:
        return list(self._specs)

    def spec(self, name: str) -> ParamSpec:
        try:
            return self._specs[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def index(self, name: str) -> int:
        return self.names().index(name)

    def values(self) -> dict[str, float]:
        return dict(self._values)

    def subscribe(self, listener: Listener) -> None:
        self._listeners.append(listener)

    def set(self, name: str, value: float) -> float:
        """Validate and store a value; listeners hear of it. Raises ParamError and keeps
        the old value when the value is refused."""
        checked = self.spec(name).check(value)
        problem = self._pair_problem({name: checked})
        if problem:
            raise ParamError(problem)
        if self._values[name] != checked:
            self._values[name] = checked
            for listener in self._listeners:
                listener(name, checked)
        return checked

    def update(self, values: dict[str, float]) -> None:
        """Set many values; all are checked first, so a bad one changes nothing."""
        checked = {name: self.spec(name).check(v) for name, v in values.items()}
        problem = self._pair_problem(checked)
        if problem:
            raise ParamError(problem)
        changed = [name for name, v in checked.items() if self._values[name] != v]
        self._values.update(checked)
        for name in changed:
            for listener in self._listeners:
                listener(name, checked[name])

    # --- persistence -------------------------------------------------------------------

    def to_param_text(self, values: dict[str, float] | None = None) -> str:
        """MAVProxy/Mission Planner ``.param`` text: ``NAME VALUE`` per line, of the live set
        or of a snapshot of it (``values()``, taken where the set changes)."""
        values = self._values if values is None else values
        return "".join(f"{n} {values[n]:.9g}\n" for n in self._specs)

    @staticmethod
    def parse_param_text(text: str, source: str = "<text>") -> dict[str, float]:
        values: dict[str, float] = {}
        for lineno, raw in enumerate(text.splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 2:
                raise ParamError(f"{source}:{lineno}: expected 'NAME VALUE', got {raw!r}")
            try:
                values[parts[0]] = float(parts[1])
            except ValueError:
                raise ParamError(f"{source}:{lineno}: value {parts[1]!r} is not a number") from None
        return values

    def load_file(self, path: Path, strict: bool = True) -> list[str]:
        """Apply a ``.param`` file. Unknown names raise when strict, else are returned."""
        values = self.parse_param_text(path.read_text(), str(path))
        unknown = [n for n in values if n not in self._specs]
        if unknown and strict:
            raise ParamError(f"{path}: unknown parameter(s) {', '.join(unknown)}")
        self.update({n: v for n, v in values.items() if n in self._specs})
        return unknown

    def save_file(self, path: Path, values: dict[str, float] | None = None) -> None:
        """Write the whole set (or a snapshot of it) atomically: readers see the old file or
        the new, never half."""
        write_atomic(path, self.to_param_text(values))
