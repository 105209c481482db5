"""Regenerates the tables of docs/faults.md from the tests that inject the faults.

Each such test records its row through the ``fault_row`` fixture of tests/conftest.py (part, fault,
detection, what the user gets, measured cost); a row is kept only when its test passes. This script
runs every test file that uses the fixture with ``ASTROSINS_FAULTS_JSON`` set, groups the rows by
part and writes each part's table between its markers in docs/faults.md::

    <!-- faults:readers-and-files -->  ...generated...  <!-- /faults:readers-and-files -->

A new part (e.g. the estimators) needs its name in ``FAULT_PARTS`` (tests/conftest.py), a pair of
markers in docs/faults.md, and tests that call ``fault_row("<part>", ...)``.

    python scripts/faults_table.py            # run the tests, rewrite docs/faults.md
    python scripts/faults_table.py --check    # fail if a documented fault has no passing test, or
                                              # a tested one is not documented (costs may differ)
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "faults.md"
COLUMNS = ("fault", "detection", "what the user gets", "measured cost", "test")


def slug(part: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", part.lower()).strip("-")


def fault_test_files() -> list[Path]:
    return [
        p for p in sorted((ROOT / "tests").glob("*.py")) if p.name != "conftest.py" and "fault_row" in p.read_text()
    ]


def collect(files: list[Path]) -> list[dict[str, str]]:
    """Runs the tests and returns the rows of those that passed (pytest's exit code is reported)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "faults.jsonl"
        env = {**os.environ, "ASTROSINS_FAULTS_JSON": str(out)}
        cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *map(str, files)]
        r = subprocess.run(cmd, cwd=ROOT, env=env)
        if r.returncode != 0:
            print(f"faults_table: pytest exited {r.returncode}; rows of failing tests are left out", file=sys.stderr)
        lines = out.read_text(encoding="utf-8").splitlines() if out.exists() else []
    rows, seen = [], set()
    for line in lines:
        row = json.loads(line)
        key = (row["part"], row["fault"])
        if key not in seen:
            seen.add(key)
            rows.append(row)
    return rows


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def render(rows: list[dict[str, str]]) -> str:
    head = "| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS) + "\n"
    body = ""
    for r in rows:
        test = r["test"].split("/")[-1].split("[")[0]
        cells = (r["fault"], r["detection"], r["recovery"], r["cost"], f"`{test}`")
        body += "| " + " | ".join(_cell(c) for c in cells) + " |\n"
    return head + body


def _span(part: str) -> re.Pattern[str]:
    s = slug(part)
    return re.compile(rf"(<!-- faults:{s} -->\n)(.*?)(<!-- /faults:{s} -->)", re.S)


def update(text: str, rows: list[dict[str, str]]) -> str:
    parts = list(dict.fromkeys(r["part"] for r in rows))
    for part in parts:
        span = _span(part)
        if not span.search(text):
            raise SystemExit(f"faults_table: docs/faults.md has no <!-- faults:{slug(part)} --> markers for {part!r}")
        table = render([r for r in rows if r["part"] == part])
        text = span.sub(lambda m, t=table: m.group(1) + t + m.group(3), text)
    return text


def documented(text: str) -> set[tuple[str, str]]:
    """(part slug, fault) of every row between the markers."""
    out = set()
    for m in re.finditer(r"<!-- faults:([a-z0-9-]+) -->\n(.*?)<!-- /faults:\1 -->", text, re.S):
        for line in m.group(2).splitlines()[2:]:
            if line.startswith("| "):
                out.add((m.group(1), line[2:].split(" | ")[0]))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare the faults with the doc instead of writing it")
    ap.add_argument("--rows", type=Path, help="use these recorded rows (JSON lines) instead of running the tests")
    args = ap.parse_args()
    if args.rows:
        rows = [json.loads(ln) for ln in args.rows.read_text(encoding="utf-8").splitlines() if ln.strip()]
    else:
        rows = collect(fault_test_files())
    text = DOC.read_text(encoding="utf-8")
    if args.check:
        tested = {(slug(r["part"]), _cell(r["fault"])) for r in rows}
        missing, extra = tested - documented(text), documented(text) - tested
        for part, fault in sorted(missing):
            print(f"tested but not in docs/faults.md ({part}): {fault}")
        for part, fault in sorted(extra):
            print(f"in docs/faults.md without a passing test ({part}): {fault}")
        return 1 if missing or extra else 0
    DOC.write_text(update(text, rows), encoding="utf-8")
    print(f"docs/faults.md: {len(rows)} faults in {len({r['part'] for r in rows})} parts")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
