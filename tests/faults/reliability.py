"""Figures of the fault-injection suite: what was tried, what was injected, what recovered, what was lost.

Tests call :func:`record` with counters; when ``PLAZER_FAULTS_REPORT`` names a file, the totals of the run
are written there as JSON at the end of the session (``tests/faults/conftest.py``) and
``python tests/faults/report.py`` turns them into docs/reliability.md.
"""

from __future__ import annotations

import json
import os
from collections import defaultdict
from pathlib import Path

__all__ = ["record", "totals", "dump", "scale", "seed"]

_TOTALS: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))


def scale() -> int:
    """How much longer than the default run to go (the ``faults`` nox session sets it; 1 in ``tests``)."""
    return max(1, int(os.environ.get("PLAZER_FAULTS_SCALE", "1")))


def seed() -> int | None:
    """Seed of the random faults (None: a fresh one each run, as in the default test run)."""
    s = os.environ.get("PLAZER_FAULTS_SEED")
    return int(s) if s else None


def record(part: str, **counts: int) -> None:
    """Add ``counts`` to the figures of ``part`` (a suite: state_machine, uart, sigint)."""
    for k, v in counts.items():
        _TOTALS[part][k] += int(v)


def totals() -> dict[str, dict[str, int]]:
    return {p: dict(c) for p, c in _TOTALS.items()}


def dump() -> Path | None:
    """Merge this run's totals into the file ``PLAZER_FAULTS_REPORT`` names (if any)."""
    name = os.environ.get("PLAZER_FAULTS_REPORT")
    if not name:
        return None
    path = Path(name)
    old = json.loads(path.read_text()) if path.exists() else {}
    for part, counts in totals().items():
        merged = old.setdefault(part, {})
        for k, v in counts.items():
            merged[k] = merged.get(k, 0) + v
    path.write_text(json.dumps(old, indent=1, sort_keys=True) + "\n")
    return path
