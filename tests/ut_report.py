"""HTML report and figures: self-contained output, escaped text, numbers formatted, atomic files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from astrosins import attitude as att
from astrosins import plots, report
from astrosins.telemetry import EstimateData, GyroData, Segment, StarData, Telemetry, TelemetryMeta, TruthData
from astrosins.units import RAD_PER_ARCSEC


def _tel(rng: np.random.Generator) -> tuple[Telemetry, EstimateData]:
    t = np.arange(0, 20, 0.25)
    w = np.column_stack([np.sin(t / 3), np.cos(t / 5), 0.1 * t]) * 1e-3
    q = att.from_rotvec(np.cumsum(w, axis=0) * 0.25)
    err = att.from_rotvec(rng.normal(scale=1e-6, size=(len(t), 3)))
    b = np.array([1.0, -0.8, 0.3]) * RAD_PER_ARCSEC
    tel = Telemetry(
        GyroData(t, w * 0.25),
        StarData.from_arrays(t, q),
        TruthData(t, q, w),
        segments=[Segment("M1", "route", 0, 10), Segment("RM1", "maneuver", 10, 20)],
        meta=TelemetryMeta(bias_rad_s=(b[0], b[1], b[2])),
    )
    est = EstimateData(t, att.multiply(q, err), w + 1e-7, np.tile(b, (len(t), 1)), method="sins")
    return tel, est


def test_report_embeds_figures_and_escapes(tmp_path: Path, rng: np.random.Generator) -> None:
    tel, est = _tel(rng)
    figs = plots.write_review_figures([est], tel, tmp_path)
    assert all(p.exists() and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figs.values())
    rows = [{"method": "<sins>", "att_rms": 0.123456789, "n": 3, "none": math.nan}]
    out = report.write_report(
        tmp_path / "r.html", "T", [report.Section("S", ["p"], [("cap", rows)], list(figs.values()))]
    )
    text = out.read_text()
    assert text.count("data:image/png;base64,") == 4
    assert "&lt;sins&gt;" in text and "0.1235" in text and "—" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*[p.name for p in figs.values()], "r.html"])


def test_number_format() -> None:
    assert report.fmt(1.23456e-7) == "1.23e-07"
    assert report.fmt(12345.6) == "1.23e+04"
    assert report.fmt(0.5) == "0.5"
    assert report.fmt(math.inf) == "∞"
