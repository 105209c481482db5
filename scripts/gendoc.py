"""Generated blocks inside hand-written documents (README.md, docs/*.md).

A block sits between two markers; the opening one names the command that writes it::

    <!-- gen:paper-ladder `python scripts/accuracy_paper.py --blocks paper-ladder` -->
    ...generated text...
    <!-- /gen:paper-ladder -->

Generators call :func:`write_block`; ``tests/ut_generated_docs.py`` checks that every block names a
command of ``scripts/``, and regenerates the cheap ones and compares their numbers
(:func:`same_numbers`). The markers are placed by hand once; a generator refuses a file without them.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: An opening marker, its command, the body and the closing marker.
BLOCK = re.compile(
    r"<!-- gen:(?P<name>[a-z0-9][a-z0-9-]*) `(?P<cmd>[^`]+)` -->\n(?P<body>.*?)<!-- /gen:(?P=name) -->",
    re.S,
)
#: Opening markers, well formed or not (to find blocks whose closing marker is missing).
OPENING = re.compile(r"<!-- gen:(?P<name>[a-z0-9][a-z0-9-]*)[ >]")
NUMBER = re.compile(r"[-+−]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def blocks(text: str) -> dict[str, tuple[str, str]]:
    """name → (command, body) of every well-formed block of ``text``."""
    return {m["name"]: (m["cmd"], m["body"]) for m in BLOCK.finditer(text)}


def documents() -> list[Path]:
    """The hand-written documents that may hold blocks."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def write_block(path: Path, name: str, body: str) -> None:
    """Replaces the body of block ``name`` of ``path`` (atomically); the markers must exist."""
    text = path.read_text(encoding="utf-8")
    found = [m for m in BLOCK.finditer(text) if m["name"] == name]
    if len(found) != 1:
        raise SystemExit(f"{path}: {len(found)} blocks named {name!r} (exactly one pair of markers expected)")
    m = found[0]
    body = body if body.endswith("\n") else body + "\n"
    new = text[: m.start("body")] + body + text[m.end("body") :]
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(new)
    os.replace(tmp, path)


def _tokens(text: str) -> list[str]:
    return [t for t in re.split(f"({NUMBER.pattern})", text) if t.strip()]


def same_numbers(a: str, b: str, rel: float) -> bool:
    """True when ``a`` and ``b`` have the same words and their numbers agree within ``rel`` relative
    (or in the last printed digit): a regenerated table may differ by float rounding across machines."""
    ta, tb = _tokens(a), _tokens(b)
    if len(ta) != len(tb):
        return False
    for x, y in zip(ta, tb, strict=True):
        if NUMBER.fullmatch(x) and NUMBER.fullmatch(y):
            fx, fy = float(x.replace("−", "-")), float(y.replace("−", "-"))
            digits = len(x.split("e")[0].split(".")[1]) if "." in x.split("e")[0] else 0
            last = 10.0 ** (-digits) * (10.0 ** int(x.split("e")[1]) if "e" in x else 1.0)
            if abs(fx - fy) > max(rel * max(abs(fx), abs(fy)), 1.01 * last):
                return False
        elif x.strip() != y.strip():
            return False
    return True
