"""Path following: paths, the paper's Lyapunov law and three baselines behind one switch.

``PathFollower(law, path, params)`` holds the law's memory and exposes one call per step;
each law itself is a pure function of (state, path, gains, memory, dt).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from autopilot.guidance import l1, lyapunov, npfg, vector_field
from autopilot.guidance.common import GuidanceOutput, GuidanceState, wrap_pi
from autopilot.guidance.paths import Path, PathSpecError, path_from_spec
from autopilot.params import ParamRegistry

__all__ = [
    "LAWS",
    "PARAMS",
    "PathFollower",
    "GuidanceState",
    "GuidanceOutput",
    "Path",
    "PathSpecError",
    "path_from_spec",
    "wrap_pi",
]

LAWS: dict[str, Any] = {
    "lyapunov": (lyapunov, lyapunov.LyapunovGains),
    "l1": (l1, l1.L1Gains),
    "npfg": (npfg, npfg.NpfgGains),
    "vf": (vector_field, vector_field.VectorFieldGains),
}
PARAMS = lyapunov.PARAMS + l1.PARAMS + npfg.PARAMS + vector_field.PARAMS


class PathFollower:
    """One law flying one path. ``step`` is the per-tick call; ``set_gains`` swaps gains
    (online tuning) without losing the law's memory."""

    def __init__(self, law: str, path: Path, gains: Any = None) -> None:
        if law not in LAWS:
            raise ValueError(f"unknown guidance law {law!r}; expected one of {', '.join(LAWS)}")
        self.law = law
        module, gains_type = LAWS[law]
        self._guide: Callable[..., tuple[GuidanceOutput, Any]] = module.guide
        self._start = module.start
        self._gains_type = gains_type
        self.gains = gains if gains is not None else gains_type()
        self.path = path
        self.memory: Any = None

    def set_gains_from(self, params: ParamRegistry) -> None:
        self.gains = self._gains_type.from_params(params)

    def step(self, state: GuidanceState, dt: float) -> GuidanceOutput:
        if self.memory is None:
            self.memory = self._start(state, self.path)
        out, self.memory = self._guide(state, self.path, self.gains, self.memory, dt)
        return out
