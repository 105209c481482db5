"""The guards of `make test` can fail: scripts/pytest-counted.py refuses a run with a skip that is not
allowlisted (a test skipped in its body, an xfail, a module dropped by a module-level importorskip)
and a run with fewer tests than required; scripts/cargo-test-counted.sh refuses ignored Rust tests."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COUNTED = ROOT / "scripts" / "pytest-counted.py"
CARGO_COUNTED = ROOT / "scripts" / "cargo-test-counted.sh"

SKIPPING_TESTS = {
    "ut_gone.py": 'import pytest\npytest.importorskip("no_such_module_xyz")\n\ndef test_a():\n    pass\n',
    "ut_skips.py": (
        "import pytest\n\ndef test_skip():\n    pytest.skip('not today')\n\n"
        "@pytest.mark.xfail(reason='known')\ndef test_xfail():\n    assert False\n\ndef test_ok():\n    pass\n"
    ),
}


def _counted(tmp_path: Path, minimum: int, allowlist: str) -> subprocess.CompletedProcess[str]:
    for name, text in SKIPPING_TESTS.items():
        (tmp_path / name).write_text(text)
    allow = tmp_path / "allowed.txt"
    allow.write_text(allowlist)
    env = {**os.environ, "PYTEST_COUNTED_ALLOWLIST": str(allow)}
    cmd = [sys.executable, str(COUNTED), str(minimum), str(tmp_path), "-q", "-p", "no:cacheprovider"]
    cmd += ["-o", "python_files=ut_*.py", "--rootdir", str(tmp_path)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, check=False)


def test_unlisted_skips_fail_the_run(tmp_path: Path) -> None:
    r = _counted(tmp_path, 1, "")
    assert r.returncode == 1, r.stdout + r.stderr
    for node in ("ut_gone.py", "ut_skips.py::test_skip", "ut_skips.py::test_xfail"):
        assert f"skipped and not in {tmp_path / 'allowed.txt'}: {node} " in r.stderr, r.stderr


def test_listed_skips_pass_and_the_minimum_still_counts(tmp_path: Path) -> None:
    allow = "ut_gone.py | optional module\nut_skips.py::test_* | demonstration\n"
    assert _counted(tmp_path, 1, allow).returncode == 0
    r = _counted(tmp_path, 2, allow)  # one test passes, two required
    assert r.returncode == 1 and "fewer than the 2 required" in r.stderr


def test_an_allowlist_entry_needs_a_reason(tmp_path: Path) -> None:
    r = _counted(tmp_path, 1, "ut_gone.py\n")
    assert r.returncode == 1 and "expected 'node id | reason'" in r.stderr


IGNORED_ONE = "test slow_case ... ignored\ntest result: ok. 7 passed; 0 failed; 1 ignored; 0 measured; 0 filtered out\n"


@pytest.mark.parametrize(
    ("log", "allowed", "code", "needle"),
    [
        ("test result: ok. 7 passed; 0 failed; 0 ignored; 0 measured; 0 filtered out\n", "", 0, "7 tests passed"),
        (IGNORED_ONE, "", 1, "ignored and not in"),
        (IGNORED_ONE, "rust:slow_case | takes an hour\n", 0, "1 ignored"),
        (IGNORED_ONE, "rust:slow_case\n", 1, "ignored and not in"),  # no reason: not allowed
        ("test result: ok. 7 passed; 0 failed; 2 ignored; 0 measured; 0 filtered out\n", "", 1, "without their names"),
        ("test result: ok. 3 passed; 0 failed; 0 ignored; 0 measured; 0 filtered out\n", "", 1, "fewer than the 5"),
    ],
)
def test_cargo_counter_refuses_ignored_and_too_few(
    tmp_path: Path, log: str, allowed: str, code: int, needle: str
) -> None:
    # A stand-in `cargo` that prints a test summary: the script's counting, not cargo, is under test.
    (tmp_path / "cargo.log").write_text(log)
    fake = tmp_path / "cargo"
    fake.write_text(f"#!/usr/bin/env bash\ncat {tmp_path / 'cargo.log'}\n")
    fake.chmod(0o755)
    allow = tmp_path / "allowed.txt"
    allow.write_text(allowed)
    env = {**os.environ, "PATH": f"{tmp_path}:{os.environ['PATH']}", "MIN_TESTS": "5"}
    env["PYTEST_COUNTED_ALLOWLIST"] = str(allow)
    r = subprocess.run(["bash", str(CARGO_COUNTED)], capture_output=True, text=True, env=env, check=False)
    assert r.returncode == code, r.stdout + r.stderr
    assert needle in r.stdout + r.stderr
