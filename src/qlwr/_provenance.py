"""Provenance: what produced a result (versions, git commit) and when (UTC timestamps)."""

from __future__ import annotations

import functools
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np


@functools.lru_cache(maxsize=1)
def _software_versions() -> dict[str, Any]:
    from qlwr._version import __version__

    info: dict[str, Any] = {"qlwr": __version__}
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        info["git_commit"] = commit
        info["git_dirty"] = bool(dirty)
    except (OSError, subprocess.SubprocessError):
        pass
    import numba

    info.update(numpy=np.__version__, numba=numba.__version__, python=sys.version.split()[0])
    return info


def software_versions() -> dict[str, Any]:
    """The versions of what produced a run, for its ``run.json`` and checkpoints.

    Returns
    -------
    dict
        ``qlwr`` (the package version), in a git checkout ``git_commit`` and
        ``git_dirty`` (uncommitted changes to tracked files), and the ``numpy``,
        ``numba`` and ``python`` versions. A fresh copy on every call (the git
        look-up runs once per process).
    """
    return dict(_software_versions())


def now_utc(timespec: str = "seconds") -> str:
    """The current time in UTC, ISO 8601 (``2026-01-31T12:00:00+00:00``); ``timespec``
    as for :meth:`datetime.datetime.isoformat` (the results store keeps milliseconds)."""
    return datetime.now(timezone.utc).isoformat(timespec=timespec)


__all__ = ["now_utc", "software_versions"]
