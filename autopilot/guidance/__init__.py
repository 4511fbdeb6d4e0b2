"""Path following: paths, the paper's Lyapunov law and three baselines behind one switch.

``LAWS`` is the one list of laws: name, NAV_LAW code, module (``guide``, ``start``, ``PARAMS``)
and gains type; the CLI, the benches, the scenario parser and the daemon all read it, so a new
law is its module, its test and one row here. ``PathFollower(law, path)`` holds the law's
memory and exposes one call per step; each law itself is a pure function of (state, path,
gains, memory, dt). Gains come from the parameter specs (``Law.default_gains``), never from
defaults written twice.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from autopilot.guidance import l1, lyapunov, npfg, vector_field
from autopilot.guidance.common import COMMON_PARAMS, GuidanceOutput, GuidanceState, wrap_pi
from autopilot.guidance.paths import Path, PathSpecError, path_from_spec
from autopilot.params import ParamRegistry, ParamSpec

__all__ = [
    "LAWS",
    "LAW_BY_CODE",
    "Law",
    "PARAMS",
    "PathFollower",
    "GuidanceState",
    "GuidanceOutput",
    "Path",
    "PathSpecError",
    "path_from_spec",
    "wrap_pi",
]


@dataclass(frozen=True)
class Law:
    name: str
    code: int  # the NAV_LAW value
    module: ModuleType  # guide(state, path, gains, memory, dt), start(state, path, gains), PARAMS
    gains: Any  # its gains dataclass, with from_params(registry)

    def default_gains(self) -> Any:
        return self.gains.from_params(ParamRegistry(COMMON_PARAMS + self.module.PARAMS))


LAWS: dict[str, Law] = {
    law.name: law
    for law in (
        Law("lyapunov", 0, lyapunov, lyapunov.LyapunovGains),
        Law("l1", 1, l1, l1.L1Gains),
        Law("npfg", 2, npfg, npfg.NpfgGains),
        Law("vf", 3, vector_field, vector_field.VectorFieldGains),
    )
}
LAW_BY_CODE = {law.code: law for law in LAWS.values()}
PARAMS = (
    ParamSpec(
        "NAV_LAW",
        0,
        0,
        max(LAW_BY_CODE),
        "",
        "path law: " + ", ".join(f"{c} {w.name}" for c, w in LAW_BY_CODE.items()),
        integer=True,
    ),
    *COMMON_PARAMS,
    *(spec for law in LAWS.values() for spec in law.module.PARAMS),
)


class PathFollower:
    """One law flying one path. ``step`` is the per-tick call; ``set_gains`` swaps gains
    (online tuning) without losing the law's memory."""

    def __init__(self, law: str, path: Path, gains: Any = None) -> None:
        if law not in LAWS:
            raise ValueError(f"unknown guidance law {law!r}; expected one of {', '.join(LAWS)}")
        self.law = law
        entry = LAWS[law]
        self._guide: Callable[..., tuple[GuidanceOutput, Any]] = entry.module.guide
        self._start = entry.module.start
        self._gains_type = entry.gains
        self.gains = gains if gains is not None else entry.default_gains()
        self.path = path
        self.memory: Any = None

    def set_gains_from(self, params: ParamRegistry) -> None:
        self.gains = self._gains_type.from_params(params)

    def step(self, state: GuidanceState, dt: float) -> GuidanceOutput:
        if self.memory is None:
            self.memory = self._start(state, self.path, self.gains)
        out, self.memory = self._guide(state, self.path, self.gains, self.memory, dt)
        return out
