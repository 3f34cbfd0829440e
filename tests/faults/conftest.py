"""Writes the suite's figures (tests/faults/reliability.py) when ``PLAZER_FAULTS_REPORT`` is set."""

from __future__ import annotations

import pytest
from reliability import dump


@pytest.fixture(scope="session", autouse=True)
def _faults_report() -> None:
    yield
    dump()
