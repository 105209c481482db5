"""Star time tags against the gyro clock: a constant offset and a jitter, learned from the telemetry
(the Rust ``astrosins-calib::star_offset`` and ``star_time``; docs/telemetry.md). A tag wrong by δ
gives the attitude of t + δ, off by ω·δ along the body rate: a constant offset is added to the tags by
every estimator and by the calibration, a jitter σ_t goes into the star noise (R + σ_t² ω̂ω̂ᵀ). Both
are warned: they are faults of the tracker's time stamping.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from astrosins import _native
from astrosins.telemetry import Calibration, GyroData, StarData


class TagFindings(Protocol):
    """What a head's characterization says of its tags (``characterize.HeadCharacterization``)."""

    @property
    def head(self) -> int: ...
    @property
    def time_sigma_s(self) -> float: ...
    @property
    def time_sigma_significant(self) -> bool: ...
    @property
    def time_offset_s(self) -> float: ...
    @property
    def time_offset_sigma_s(self) -> float: ...
    @property
    def time_offset_significant(self) -> bool: ...


def offset_of(
    gyro: GyroData, t: np.ndarray, q: np.ndarray, calibration: Calibration, star_sigma_rad: float
) -> dict[str, Any] | None:
    """The constant offset of one stream's valid samples ``t``, ``q`` (time order): ``offset_s`` (add it
    to the tags), ``offset_sigma_s``, ``significant`` — or None when the data cannot tell (too few
    pairs, no rate change). ``star_sigma_rad``: the per-axis star σ of the relevance test (0: any
    significant offset matters)."""
    out = _native.star_time_offset(
        np.ascontiguousarray(gyro.t, dtype=np.float64),
        np.ascontiguousarray(gyro.dtheta, dtype=np.float64),
        np.ascontiguousarray(t, dtype=np.float64),
        np.ascontiguousarray(q, dtype=np.float64),
        scale_error=calibration.scale_error,
        misalignment_rad=[float(x) for x in calibration.misalignment_rad],
        tq_s=float(gyro.tq_s),
        star_sigma_rad=star_sigma_rad,
    )
    return None if out is None else dict(out)


def star_time_offset(gyro: GyroData, star: StarData) -> dict[str, Any] | None:
    """:func:`offset_of` for a whole star stream (valid rows, uncalibrated gyro: the fit leaves the
    calibration error free), every significant offset counted as mattering (the calibration's use:
    an offset reads as misalignment there)."""
    valid = np.asarray(star.valid, dtype=bool) & np.isfinite(star.t)
    t = np.asarray(star.t, dtype=np.float64)[valid]
    if len(t) < 3 or len(gyro) < 2:
        return None
    order = np.argsort(t, kind="stable")
    return offset_of(gyro, t[order], np.asarray(star.q, dtype=np.float64)[valid][order], Calibration(), 0.0)


def findings(heads: Sequence[TagFindings]) -> tuple[float, float, list[str]]:
    """(σ_t [s], offset [s], warnings) of the heads: the offset weighted by 1/σ² over the heads that
    report one, the jitter their mean; 0 where none does."""
    warnings, tag, offset = [], 0.0, 0.0
    shifted = [h for h in heads if h.time_offset_significant]
    if shifted:
        w = np.array([1.0 / h.time_offset_sigma_s**2 for h in shifted])
        offset = float(np.sum(w * np.array([h.time_offset_s for h in shifted])) / np.sum(w))
        warnings.append(
            f"star: the time tags are offset from the gyro clock by {offset * 1e3:+.3g} ms (a sample tagged t "
            f"holds the attitude of t {'+' if offset >= 0 else '−'} {abs(offset) * 1e3:.3g} ms; from the star "
            "residuals where the body rate changes): the estimators add it to the tags — check the "
            "tracker's time stamping"
        )
    jitter = [h for h in heads if h.time_sigma_significant]
    if jitter:
        tag = float(np.mean([h.time_sigma_s for h in jitter]))
        warnings.append(
            f"star: the time tags jitter by σ_t ≈ {tag * 1e3:.3g} ms (the star residuals along the body "
            f"rate grow as |ω|·σ_t, head{'s' if len(jitter) > 1 else ''} "
            f"{', '.join(str(h.head) for h in jitter)}): modelled as star noise; the attitude on fast "
            "motion is worse than the tracker's own noise allows — check the tracker's time stamping"
        )
    return tag, offset if math.isfinite(offset) else 0.0, warnings
