"""Measures the two candidate time libraries for CCSDS epochs (docs/aem.md, "Why astropy.time"):
import cost, leap-second labels, parsing of the CCSDS forms, precision and labelling speed.

Run: ``.venv/bin/python scripts/time_library_check.py`` (hifitime is not a dependency of astrosins:
``pip install hifitime`` first to measure it too). The expected labels across the 2016-12-31 leap
second come from IERS Bulletin C 52 (23:59:59, 23:59:60, 00:00:00), computed here by hand.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

import numpy as np

EPOCH = "2016-12-31T23:58:00"
STEPS_S = np.arange(0.0, 240.0 + 1e-9, 0.25)  # 240 s at 4 Hz, the paper scenario's estimate rate


def expected_label(t_s: float) -> str:
    """UTC label of EPOCH + t elapsed SI seconds, with the leap second at 120 s (Bulletin C 52)."""
    if 120.0 <= t_s < 121.0:
        return f"2016-12-31T23:59:{60.0 + t_s - 120.0:012.9f}"
    s = t_s if t_s < 120.0 else t_s - 1.0  # after the leap second the labels are 1 s behind
    day_s = 23 * 3600 + 58 * 60 + s
    day = "2016-12-31" if day_s < 86400 else "2017-01-01"
    day_s %= 86400
    return f"{day}T{int(day_s // 3600):02d}:{int(day_s % 3600 // 60):02d}:{day_s % 60:012.9f}"


def import_cost(module: str, runs: int = 7) -> tuple[float, float]:
    """(median wall time of ``python -c 'import module'`` minus a bare interpreter [s], the
    cumulative ``-X importtime`` of the module [s])."""

    def wall(code: str) -> float:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        return time.perf_counter() - t0

    bare = statistics.median(wall("pass") for _ in range(runs))
    full = statistics.median(wall(f"import {module}") for _ in range(runs))
    err = subprocess.run([sys.executable, "-X", "importtime", "-c", f"import {module}"], capture_output=True, text=True)
    line = [x for x in err.stderr.splitlines() if x.rstrip().endswith(f"| {module}")][-1]
    return full - bare, int(line.split("|")[1]) * 1e-6


def astropy_case() -> dict[str, object]:
    from astropy.time import Time, TimeDelta

    t0 = Time(EPOCH, scale="utc", precision=9)
    labels = list((t0 + TimeDelta(STEPS_S, format="sec")).utc.isot)
    out: dict[str, object] = {"wrong labels": sum(a != expected_label(t) for a, t in zip(labels, STEPS_S, strict=True))}
    out["parses 23:59:60.5"] = Time("2016-12-31T23:59:60.5", scale="utc").tai.isot == "2017-01-01T00:00:36.500"
    try:
        Time("2016:001:00:00:00", format="yday", scale="utc")
        out["parses day of year"] = True
    except ValueError:
        out["parses day of year"] = False
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            Time("2016-06-30T23:59:60", scale="utc")
            out["refuses a false 23:59:60"] = False
        except Warning:
            out["refuses a false 23:59:60"] = "warns (ErfaWarning)"
    rng = np.random.default_rng(1)
    dt = rng.uniform(0.0, 86400.0, 100_000)
    base = Time("2026-01-01T00:00:00.123456789", scale="utc", precision=9)
    t1 = time.perf_counter()
    text = (base + TimeDelta(dt, format="sec")).isot
    out["label 1e5 instants [ms]"] = 1e3 * (time.perf_counter() - t1)
    back = (Time(text, scale="utc") - base).sec
    out["round trip max error [ns]"] = 1e9 * float(np.max(np.abs(back - dt)))
    return out


def hifitime_case() -> dict[str, object]:
    import hifitime as h

    t0 = h.Epoch(f"{EPOCH} UTC").to_time_scale(h.TimeScale.TAI)
    labels = []
    for t in STEPS_S:
        y, mo, d, hh, mm, ss, ns = (t0 + h.Duration(f"{t} s")).to_time_scale(h.TimeScale.UTC).to_gregorian()
        labels.append(f"{y:04d}-{mo:02d}-{d:02d}T{hh:02d}:{mm:02d}:{ss + ns * 1e-9:012.9f}")
    out: dict[str, object] = {"wrong labels": sum(a != expected_label(t) for a, t in zip(labels, STEPS_S, strict=True))}
    leap = h.Epoch("2016-12-31T23:59:60.5 UTC").to_time_scale(h.TimeScale.TAI)
    out["parses 23:59:60.5"] = str(leap).startswith("2017-01-01T00:00:36.5")
    try:
        h.Epoch("2016-001T00:00:00 UTC")
        out["parses day of year"] = True
    except Exception:
        out["parses day of year"] = False
    try:
        h.Epoch("2016-06-30T23:59:60 UTC")
        out["refuses a false 23:59:60"] = False
    except Exception:
        out["refuses a false 23:59:60"] = True
    rng = np.random.default_rng(1)
    dt = rng.uniform(0.0, 86400.0, 100_000)
    base = h.Epoch("2026-01-01T00:00:00.123456789 UTC")
    t1 = time.perf_counter()
    text = [str(base + h.Duration(f"{x} s")) for x in dt]
    out["label 1e5 instants [ms]"] = 1e3 * (time.perf_counter() - t1)
    back = np.array([(h.Epoch(x) - base).to_seconds() for x in text])
    out["round trip max error [ns]"] = 1e9 * float(np.max(np.abs(back - dt)))
    return out


def main() -> int:
    rows: dict[str, dict[str, object]] = {}
    for name, module, case in (("astropy.time", "astropy.time", astropy_case), ("hifitime", "hifitime", hifitime_case)):
        try:
            __import__(module)
        except ImportError:
            print(f"{name}: not installed (pip install {module.split('.')[0]})")
            continue
        wall, cumulative = import_cost(module)
        rows[name] = {"import wall [ms]": 1e3 * wall, "-X importtime [ms]": 1e3 * cumulative, **case()}
    keys = list(next(iter(rows.values())))
    print(f"{'':28s}" + "".join(f"{n:>20s}" for n in rows))
    for k in keys:
        cells = [rows[n][k] for n in rows]
        print(f"{k:28s}" + "".join(f"{c:20.1f}" if isinstance(c, float) else f"{c!s:>20s}" for c in cells))
    print(f"(wrong labels: of {len(STEPS_S)} instants {EPOCH} UTC + 0…240 s against Bulletin C 52)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
