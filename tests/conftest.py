"""Shared pytest fixtures, and the recorder of docs/faults.md rows (scripts/faults_table.py)."""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

#: When set, the rows recorded by passing tests are written there as JSON lines (scripts/faults_table.py).
FAULTS_ENV = "ASTROSINS_FAULTS_JSON"
FAULT_PARTS = ("readers and files", "Python API", "Monte Carlo", "kill safety", "estimators")
_ROWS = pytest.StashKey[list[dict[str, str]]]()
_PASSED = pytest.StashKey[dict[str, bool]]()


@pytest.fixture
def rng() -> np.random.Generator:
    # A fixed seed keeps failures reproducible; the properties tested hold for every seed.
    return np.random.default_rng(20261212)


FaultRow = Callable[..., None]


@pytest.fixture
def fault_row(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[FaultRow]:
    """``fault_row(part, fault, detection, recovery, cost)`` records one row of docs/faults.md: what
    was injected, how it is detected, what the user gets (a message is shown with the test's
    temporary directory removed) and the measured cost. Kept only if the test passes."""
    rows: list[dict[str, str]] = []

    def record(part: str, fault: str, detection: str, recovery: str, cost: str = "—") -> None:
        if part not in FAULT_PARTS:
            raise ValueError(f"fault part {part!r}: one of {FAULT_PARTS}")
        rows.append(
            {
                "part": part,
                "fault": fault,
                "detection": detection,
                "recovery": _portable(recovery, tmp_path, request.config),
                "cost": cost,
                "test": request.node.nodeid,
            }
        )

    yield record
    request.node.stash[_ROWS] = rows


def _portable(text: str, tmp_path: Path, config: pytest.Config) -> str:
    """A message as the docs show it: no temporary directories, no loopback port numbers."""
    text = re.sub(re.escape(str(tmp_path)) + r"/?", "", text)
    base = str(config._tmp_path_factory.getbasetemp())  # type: ignore[attr-defined]
    text = re.sub(re.escape(base) + r"/[^/\s]+/", "", text)
    return re.sub(r"127\.0\.0\.1:\d+", "127.0.0.1:PORT", text)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[Any]) -> Iterator[None]:
    outcome = yield
    report = outcome.get_result()
    passed = item.stash.setdefault(_PASSED, {})
    passed[report.when] = report.passed
    if report.when == "teardown" and all(passed.values()) and os.environ.get(FAULTS_ENV):
        with open(os.environ[FAULTS_ENV], "a", encoding="utf-8") as fh:
            for row in item.stash.get(_ROWS, []):
                fh.write(json.dumps(row, ensure_ascii=False) + "\n")
