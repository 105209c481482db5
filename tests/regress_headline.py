"""Regression guard of the headline figures (README, docs/accuracy-paper.md): every estimator's
errors on fixed seeds of the paper's and the agile scenario, the calibration errors and the paper
scheme's noise-free drift, against the values pinned in tests/regress_values.json by its generator
(``python scripts/regress_values.py``; regenerate when a figure moves on purpose). A figure that
moves by more than the file's relative tolerance (5 %) fails."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PINNED: dict[str, Any] = json.loads((ROOT / "tests" / "regress_values.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def measured() -> dict[str, Any]:
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import regress_values  # type: ignore[import-not-found]
    finally:
        sys.path.pop(0)
    return regress_values.figures()  # type: ignore[no-any-return]


def test_the_pinned_file_names_its_generator() -> None:
    assert PINNED["generator"] == "python scripts/regress_values.py"
    assert (ROOT / "scripts" / "regress_values.py").exists()


@pytest.mark.parametrize("case", sorted(PINNED["cases"]))
def test_headline_figures_are_where_they_were(case: str, measured: dict[str, Any]) -> None:
    tol = float(PINNED["tolerance_rel"])
    moved = []
    for method, figures in PINNED["cases"][case].items():
        for key, old in figures.items():
            new = measured[case][method][key]
            if math.isinf(old) or math.isinf(new):
                ok = old == new
            else:
                ok = abs(new - old) <= tol * abs(old)
            if not ok:
                moved.append(f"{method}.{key}: {old:.6g} → {new:.6g}")
    assert not moved, f"{case}: moved by more than {tol:.0%} (regenerate with {PINNED['generator']}):\n" + "\n".join(
        moved
    )
