"""What a protocol room may ask of the link: the contract the rooms depend on and the core implements.

The rooms (``streams``, ``commands``, ``param_protocol``, ``mission_protocol``,
``log_protocol``) are written against :class:`LinkContext`, never against ``LinkCore``: the
core imports the rooms and hands itself to them as their context, so the imports run one
way (core -> rooms -> context). A room that needs more (the IO worker, a directory) gets it
in its own constructor.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from autopilot.link.channel import Channel
    from autopilot.vehicle import Vehicle

__all__ = ["LinkContext"]


class LinkContext(Protocol):
    vehicle: Vehicle  # reached through its public methods only
    system_id: int
    channels: list[Channel]  # every open channel, the tlog's included
    handler_errors: int  # messages that broke their handler (SYS_STATUS reports them)
    load_report: Callable[[], dict]  # the loop's load and timing, as the daemon measures it

    def statustext(self, severity: int, text: str, only: Channel | None = None) -> None:
        """``text`` to every channel (or ``only`` one), in MAVLink 2 chunks when long."""

    def params_changed(self) -> None:
        """A parameter took a new value: the daemon stores the set."""
