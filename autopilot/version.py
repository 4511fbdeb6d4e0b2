"""The firmware's identity as ground stations read it: name, version and git commit.

The version is the installed package's; the commit comes from the wheel (``GIT_COMMIT``,
written by the build) or, in a source checkout, from .git (read as files: no git binary on
the board). Both feed AUTOPILOT_VERSION and the DO_SEND_BANNER STATUSTEXT.
"""

from __future__ import annotations

import functools
from importlib import metadata
from pathlib import Path

__all__ = ["FIRMWARE_NAME", "version_triple", "git_commit", "banner"]

FIRMWARE_NAME = "minave"
_HERE = Path(__file__).resolve().parent


@functools.cache
def version_triple() -> tuple[int, int, int]:
    try:
        text = metadata.version(FIRMWARE_NAME)
    except metadata.PackageNotFoundError:
        text = "0.0.0"
    parts = [int(p) if p.isdigit() else 0 for p in text.split(".")[:3]]
    return (parts + [0, 0, 0])[0], (parts + [0, 0, 0])[1], (parts + [0, 0, 0])[2]


def _commit_from_git(git: Path) -> str | None:
    try:
        head = (git / "HEAD").read_text().strip()
        if not head.startswith("ref: "):
            return head
        ref = head[5:]
        loose = git / ref
        if loose.exists():
            return loose.read_text().strip()
        for line in (git / "packed-refs").read_text().splitlines():
            if line.endswith(" " + ref):
                return line.split()[0]
    except OSError:
        return None
    return None


@functools.cache
def git_commit() -> str:
    """The full commit hash, or "" when neither the wheel nor a checkout says."""
    stamped = _HERE / "GIT_COMMIT"
    if stamped.exists():
        return stamped.read_text().strip()
    return _commit_from_git(_HERE.parent / ".git") or ""


def banner() -> str:
    major, minor, patch = version_triple()
    commit = git_commit()[:8] or "unknown"
    return f"{FIRMWARE_NAME} V{major}.{minor}.{patch} ({commit})"
