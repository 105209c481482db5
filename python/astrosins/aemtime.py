"""Absolute time for CCSDS messages: UTC with its leap seconds, TAI, GPS and TT, by astropy.time.

CCSDS 502.0/504.0 time tags are calendar ``YYYY-MM-DDThh:mm:ss[.d…]`` or day-of-year
``YYYY-DDDThh:mm:ss[.d…]`` labels read in the message's ``TIME_SYSTEM``. astrosins time ``t`` counts
elapsed SI seconds from an epoch, so a label is ``epoch + t`` in a continuous scale, relabelled in
the wanted system: across a UTC leap second the labels read ``23:59:59, 23:59:60, 00:00:00``.

Why astropy.time (ERFA underneath) and not hifitime: hifitime 4.3.1 labels the 37 s before a leap
second 1 s early when converting to UTC and cannot write ``23:59:60`` (measured in docs/aem.md,
``python scripts/time_library_check.py``). astropy keeps two doubles per instant (≈ 10 ps over
centuries) and ships its leap-second table in ``astropy-iers-data``; it is imported only when a
message is written or read, so ``import astrosins`` does not pay its ≈ 0.25 s import.

GPS time is not an astropy scale: a GPS label is the TAI label of the same instant less 19 s
(IS-GPS-200, GPS time = TAI − 19 s, constant). TT = TAI + 32.184 s is astropy's ``tt`` scale.
"""

from __future__ import annotations

import calendar
import contextlib
import re
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from astrosins.telemetry import F64

if TYPE_CHECKING:  # astropy is imported lazily (import cost); the annotations only name it
    from astropy.time import Time

TIME_SYSTEMS = ("UTC", "TAI", "GPS", "TT")
EPOCH_FORMS = ("calendar", "doy")
#: GPS time = TAI − 19 s exactly (IS-GPS-200, §3.3.4: GPS time was UTC at 1980-01-06, TAI − UTC = 19 s).
GPS_MINUS_TAI_S = -19.0
#: Decimals of the seconds written: 1 ns, astropy's finest output and 1000× below the 1 µs that
#: attitude users need; an instant is held internally to ≈ 10 ps (two doubles).
SECOND_DECIMALS = 9

_CALENDAR = re.compile(r"(\d{4})-(\d{2})-(\d{2})T(\d{2}):(\d{2}):(\d{2}(?:\.\d*)?)")
_DAY_OF_YEAR = re.compile(r"(\d{4})-(\d{3})T(\d{2}):(\d{2}):(\d{2}(?:\.\d*)?)")
_SUFFIX = re.compile(r"^(.*?)(?:\s+(UTC|TAI|GPS|TT)|Z)$")


class TimeLabelError(ValueError):
    """A time label that is not a CCSDS epoch, or names an instant that does not exist."""


def check_time_system(name: str) -> str:
    """``name`` upper-cased if it is one of :data:`TIME_SYSTEMS`, else a one-line error."""
    ts = name.strip().upper()
    if ts not in TIME_SYSTEMS:
        raise TimeLabelError(f"time system {name!r} is not supported (choose from {', '.join(TIME_SYSTEMS)})")
    return ts


@contextlib.contextmanager
def _astropy_quiet() -> Iterator[None]:
    """No network (the leap-second table shipped with astropy-iers-data is used, never a download)
    and no ERFA "dubious year" noise for dates past the table (UTC there assumes no new leap second)."""
    from astropy.utils import iers

    with iers.conf.set_temp("auto_download", False), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*dubious year.*")
        yield


def _scale(time_system: str) -> str:
    return {"UTC": "utc", "TAI": "tai", "GPS": "tai", "TT": "tt"}[time_system]


def split_system(text: str, default: str) -> tuple[str, str]:
    """``"2026-01-01T00:00:00 TAI"`` → (label, "TAI"); a trailing ``Z`` means UTC; no suffix: ``default``."""
    m = _SUFFIX.match(text.strip())
    if not m:
        return text.strip(), check_time_system(default)
    return m.group(1).strip(), m.group(2) or "UTC"


def _utc_day_length_s(year: int, day_of_year: int) -> float:
    """Length of that UTC day in SI seconds: 86401 on a day that ends with a leap second."""
    import datetime as dt

    from astropy.time import Time

    day = dt.date(year, 1, 1) + dt.timedelta(days=day_of_year - 1)
    start, end = (Time(f"{d.isoformat()}T00:00:00", scale="utc") for d in (day, day + dt.timedelta(days=1)))
    return float(round((end - start).sec))


def _day_of_year(label: str) -> tuple[int, int, int, int, str]:
    """(year, day of year, hour, minute, seconds text) of a calendar or day-of-year label."""
    m_cal, m_doy = _CALENDAR.fullmatch(label), _DAY_OF_YEAR.fullmatch(label)
    if m_cal:
        year, month, day, hh, mm = (int(g) for g in m_cal.groups()[:5])
        if not (1 <= month <= 12 and 1 <= day <= calendar.monthrange(year, month)[1]):
            raise TimeLabelError(f"epoch {label!r}: no such date")
        doy = sum(calendar.monthrange(year, k)[1] for k in range(1, month)) + day
        return year, doy, hh, mm, m_cal.group(6)
    if m_doy:
        year, doy, hh, mm = (int(g) for g in m_doy.groups()[:4])
        if not 1 <= doy <= (366 if calendar.isleap(year) else 365):
            raise TimeLabelError(f"epoch {label!r}: day of year {doy} does not exist in {year}")
        return year, doy, hh, mm, m_doy.group(5)
    raise TimeLabelError(
        f"epoch {label!r} is not a CCSDS time (YYYY-MM-DDThh:mm:ss[.s] or day of year YYYY-DDDThh:mm:ss[.s])"
    )


def _yday(label: str, time_system: str) -> str:
    """A CCSDS label as astropy's ``YYYY:DDD:hh:mm:ss.s``, after checking that the time exists:
    second 60 only in the last minute of a UTC day that ends with a leap second (the IERS
    Bulletin C table that astropy ships)."""
    year, doy, hh, mm, sec_text = _day_of_year(label.strip())
    sec = float(sec_text)
    if hh > 23 or mm > 59 or sec >= 61.0:
        raise TimeLabelError(f"epoch {label!r}: no such time of day")
    last_minute = time_system == "UTC" and hh == 23 and mm == 59
    if sec >= 60.0 and not (last_minute and _utc_day_length_s(year, doy) == 86401.0):
        why = "UTC has no leap second at the end of that day" if time_system == "UTC" else f"{time_system} has none"
        raise TimeLabelError(f"epoch {label!r}: second 60 does not exist ({why})")
    return f"{year:04d}:{doy:03d}:{hh:02d}:{mm:02d}:{sec_text}"


def parse_labels(labels: list[str], time_system: str) -> Time:
    """CCSDS calendar or day-of-year labels in ``time_system`` → one astropy Time array."""
    from astropy.time import Time, TimeDelta

    ts = check_time_system(time_system)
    with _astropy_quiet():
        t = Time([_yday(label, ts) for label in labels], format="yday", scale=_scale(ts))
        # A GPS label is the TAI label of the same instant less 19 s: the instant is 19 s later.
        return t - TimeDelta(GPS_MINUS_TAI_S, format="sec") if ts == "GPS" else t


def parse_label(label: str, time_system: str) -> Time:
    """One label: :func:`parse_labels` of one."""
    return parse_labels([label], time_system)[0]


def parse_epoch(text: str, default_system: str = "UTC") -> tuple[Time, str]:
    """An epoch given by a user: a label with an optional ``Z`` / `` UTC`` / `` TAI`` / `` GPS`` /
    `` TT`` suffix (``default_system`` without one) → (instant, its time system)."""
    label, ts = split_system(text, default_system)
    return parse_label(label, ts), ts


def instants(epoch: Time, t_s: F64) -> Time:
    """``epoch + t`` for elapsed SI seconds ``t`` (astropy adds in TAI, so leap seconds are counted)."""
    from astropy.time import TimeDelta

    with _astropy_quiet():
        return epoch + TimeDelta(np.asarray(t_s, dtype=np.float64), format="sec")


def format_labels(times: Time, time_system: str, form: str = "calendar") -> list[str]:
    """CCSDS labels of ``times`` in ``time_system``, calendar or day-of-year, to 1 ns."""
    from astropy.time import Time, TimeDelta

    ts = check_time_system(time_system)
    if form not in EPOCH_FORMS:
        raise ValueError(f"epoch form {form!r} is not one of {', '.join(EPOCH_FORMS)}")
    with _astropy_quiet():
        shown = times.tai + TimeDelta(GPS_MINUS_TAI_S, format="sec") if ts == "GPS" else getattr(times, _scale(ts))
        shown = Time(shown, precision=SECOND_DECIMALS)
        values = np.atleast_1d(shown.isot if form == "calendar" else shown.yday)
    if form == "doy":  # astropy's yday is YYYY:DDD:hh:mm:ss; CCSDS writes YYYY-DDDThh:mm:ss
        return [f"{v[:4]}-{v[5:8]}T{v[9:]}" for v in values]
    return [str(v) for v in values]


def elapsed_s(times: Time, epoch: Time) -> F64:
    """Elapsed SI seconds from ``epoch`` to each of ``times``."""
    with _astropy_quiet():
        return np.atleast_1d(np.asarray((times - epoch).sec, dtype=np.float64))


def describe(epoch: Time, time_system: str) -> str:
    """``"2026-01-01T00:00:00.000000000 UTC"``: an epoch as one line, in its time system."""
    return f"{format_labels(epoch, time_system)[0]} {time_system}"
