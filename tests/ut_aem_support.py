"""Test helper (no tests here): CCSDS time labels turned into TAI seconds from published offsets,
independently of astropy and of astrosins.aemtime, and small estimates to export.

Published values used (each test date lies in their range):
- TAI − UTC = 34 s from 2009-01-01, 35 s from 2012-07-01, 36 s from 2015-07-01, 37 s since
  2017-01-01 0h UTC, the last with the leap second 2016-12-31T23:59:60 (IERS Bulletin C 52, 2016-07-06);
- GPS time = TAI − 19 s (IS-GPS-200, §3.3.4);
- TT = TAI + 32.184 s (IAU 1991 Resolution A4; IERS Conventions 2010, §10.1).
"""

from __future__ import annotations

import datetime as dt
import re

import numpy as np

from astrosins import attitude as att
from astrosins.telemetry import EstimateData

TAI_MINUS_UTC_S = (
    (dt.datetime(2009, 1, 1), 34.0),
    (dt.datetime(2012, 7, 1), 35.0),
    (dt.datetime(2015, 7, 1), 36.0),
    (dt.datetime(2017, 1, 1), 37.0),
)
TAI_MINUS_GPS_S = 19.0
TT_MINUS_TAI_S = 32.184
_LABEL = re.compile(r"(\d{4})-(?:(\d{2})-(\d{2})|(\d{3}))T(\d{2}):(\d{2}):(\d{2})(\.\d+)?")


def tai_seconds(label: str, time_system: str) -> float:
    """A CCSDS calendar or day-of-year label → seconds on the TAI scale from 2000-01-01T00:00:00
    (a float: exact to ≈ 0.1 µs at these magnitudes, the grain the tests need is 1 µs).
    Second 60 of a UTC minute counts as the 61st second of that minute."""
    m = _LABEL.fullmatch(label)
    assert m, label
    year, month, day, doy, hh, mm, ss = (int(g) if g else 0 for g in m.groups()[:7])
    date = dt.datetime(year, month, day) if month else dt.datetime(year, 1, 1) + dt.timedelta(days=doy - 1)
    frac = float(m.group(8) or 0.0)
    label_s = (date - dt.datetime(2000, 1, 1)).total_seconds() + 3600 * hh + 60 * mm + ss + frac
    if time_system == "UTC":
        civil = date + dt.timedelta(hours=hh, minutes=mm, seconds=min(ss, 59))
        offset = [off for start, off in TAI_MINUS_UTC_S if civil >= start][-1]
        return label_s + offset
    return label_s + {"TAI": 0.0, "GPS": TAI_MINUS_GPS_S, "TT": -TT_MINUS_TAI_S}[time_system]


def elapsed(labels: list[str], time_system: str) -> np.ndarray:
    """Elapsed SI seconds of each label from the first one."""
    tai = np.array([tai_seconds(x, time_system) for x in labels])
    return tai - tai[0]


def estimate(
    rng: np.random.Generator, n: int = 40, dt_s: float = 0.125, epoch: str = "", method: str = "sins"
) -> EstimateData:
    """Random attitudes and rates on a regular clock, with the sign of q flipped on some rows as the
    SINS output does (q0 ≥ 0 forced)."""
    q = att.normalize(rng.normal(size=(n, 4)))
    q = np.where((q[:, :1] < 0.0), -q, q)
    w = rng.normal(scale=0.05, size=(n, 3))
    return EstimateData(np.arange(n) * dt_s, q, w, np.zeros((n, 3)), method=method, epoch=epoch)


def turn_about_z(n: int = 9, angle_deg: float = 90.0, duration_s: float = 8.0) -> EstimateData:
    """A body turning at constant rate about its z axis from the inertial frame to +``angle_deg``:
    Λ(t) = (cos(θ/2), 0, 0, sin(θ/2)), ω = (0, 0, θ̇) in body axes (DESIGN.md §2)."""
    t = np.linspace(0.0, duration_s, n)
    rate = np.deg2rad(angle_deg) / duration_s
    half = 0.5 * rate * t
    q = np.column_stack([np.cos(half), np.zeros(n), np.zeros(n), np.sin(half)])
    w = np.tile([0.0, 0.0, rate], (n, 1))
    return EstimateData(t, q, w, np.zeros((n, 3)), method="sins", epoch="2026-03-20T10:00:00Z")


def ccsds_attitude_matrix(q1: float, q2: float, q3: float, qc: float) -> np.ndarray:
    """A(q) of the rotation from REF_FRAME_A into REF_FRAME_B: v_B = A v_A (504.0-B-2 quaternion annex,
    Shuster's attitude matrix with the vector part first)."""
    v = np.array([q1, q2, q3])
    cross = np.array([[0.0, -q3, q2], [q3, 0.0, -q1], [-q2, q1, 0.0]])
    return (qc**2 - v @ v) * np.eye(3) + 2.0 * np.outer(v, v) - 2.0 * qc * cross
