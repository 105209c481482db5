"""Runs pytest and fails unless it passed, at least MIN tests ran (no silent empty run) and nothing was
skipped that is not listed, with its reason, in the allowlist (tests/allowed_skips.txt).

Usage: python scripts/pytest-counted.py MIN [pytest args...]

A skip is a test skipped at setup or in its body (``pytest.skip``, ``skipif``), an expected failure
(``xfail``), or a whole module skipped at collection (a module-level ``pytest.importorskip`` that
drops every test of the file). The allowlist has one entry per line, ``node id | reason`` (the node
id may end in ``*`` to cover parametrizations or a whole file); ``#`` starts a comment. An entry
without a reason is itself an error. ``PYTEST_COUNTED_ALLOWLIST`` names another allowlist file.
"""

from __future__ import annotations

import fnmatch
import os
import sys
from pathlib import Path

import pytest

ALLOWLIST = Path(
    os.environ.get("PYTEST_COUNTED_ALLOWLIST", Path(__file__).resolve().parents[1] / "tests" / "allowed_skips.txt")
)


class _Counter:
    def __init__(self) -> None:
        self.passed = 0
        self.skipped: list[tuple[str, str]] = []  # (node id, reason)

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        if report.when == "call" and report.passed:
            self.passed += 1
        if report.skipped:
            self.skipped.append((report.nodeid, _reason(report)))

    def pytest_collectreport(self, report: pytest.CollectReport) -> None:
        if report.skipped:  # a module (or class) skipped at collection: its tests never appear
            self.skipped.append((report.nodeid, _reason(report)))


def _reason(report: pytest.TestReport | pytest.CollectReport) -> str:
    if getattr(report, "wasxfail", None) is not None:
        return f"xfail: {report.wasxfail}"  # type: ignore[union-attr]
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2])
    return str(longrepr)


def read_allowlist(path: Path) -> list[tuple[str, str]]:
    """(pattern, reason) per entry; raises ValueError naming the line of an entry without a reason."""
    if not path.exists():
        return []
    entries = []
    for lineno, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        pattern, _, reason = (s.strip() for s in line.partition("|"))
        if not pattern or not reason:
            raise ValueError(f"{path}:{lineno}: expected 'node id | reason', got {raw.strip()!r}")
        entries.append((pattern, reason))
    return entries


def unlisted(skipped: list[tuple[str, str]], allowed: list[tuple[str, str]]) -> list[tuple[str, str]]:
    return [(node, why) for node, why in skipped if not any(fnmatch.fnmatchcase(node, p) for p, _ in allowed)]


def main() -> int:
    minimum = int(sys.argv[1])
    try:
        allowed = read_allowlist(ALLOWLIST)
    except ValueError as exc:
        print(f"pytest-counted: {exc}", file=sys.stderr)
        return 1
    counter = _Counter()
    code = pytest.main(sys.argv[2:], plugins=[counter])
    print(
        f"pytest: {counter.passed} tests passed (at least {minimum} required), "
        f"{len(counter.skipped)} skipped ({len(allowed)} allowed by {ALLOWLIST.name})"
    )
    bad = unlisted(counter.skipped, allowed)
    for node, why in bad:
        print(f"skipped and not in {ALLOWLIST}: {node} ({why})", file=sys.stderr)
    if code != 0:
        return int(code)
    if bad:
        return 1
    if counter.passed < minimum:
        print(f"pytest ran {counter.passed} tests, fewer than the {minimum} required", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
