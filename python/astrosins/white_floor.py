"""The gyro's angle random walk from the white floor of its increments' spectrum
(``astrosins_calib::white_floor``), robust to narrowband jitter and to motion: the figure
:mod:`astrosins.characterize` gives the estimators.

The Allan deviation of the increments measures everything that moves at short cluster times: a
reaction wheel's 0.5″ tone at a few Hz adds its whole power there, and the motion-removing smoother
cannot take it out. The median periodogram of the (differenced) increments holds the same white
noise as a flat floor on which lines, their skirts and the motion's low-frequency leak stand out and
are cut (line, band and low-edge cuts); quantization, nearly collinear with the floor, comes from the
increments' lattice (an angle counter's LSB, Q = LSB/√12) instead of a fit. The interval of N is
derived (the exact distribution of the median of exponential ordinates and the correlations of
neighbouring bins), widened by the scale factor of what the cuts let through (docs/telemetry.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from astrosins import _native
from astrosins.telemetry import F64, GyroData
from astrosins.units import RAD_PER_ARCSEC

#: The Allan and floor N disagree when they differ by more than this fraction and by more than
#: :data:`DISAGREE_Z` standard errors of their difference (3: 99.7 % for independent errors; they
#: share the data, so the test is conservative).
DISAGREE_FRACTION = 0.1
DISAGREE_Z = 3.0


@dataclass(frozen=True)
class WhiteFloor:
    """N [rad/√s] and its 1σ (the combined axes; ``axis_*`` per axis), ``scale2`` the scale factor
    S² ≥ 1 in that 1σ, ``resolved`` False when lines and motion cover most of the band (N is then an
    upper bound), ``lattice_rad`` the quantization step per axis (0: none), the Welch ``segment_len``
    and number of ``segments``, and per bin ``freq_hz``, the median periodogram ``psd`` of the
    differenced increments and the fitted ``model`` (B, 3) [rad²/Hz], ``kept`` (B, 3) the bins the fit
    used."""

    arw_rad_rt_s: float
    arw_sigma_rad_rt_s: float
    scale2: float
    resolved: bool
    axis_arw_rad_rt_s: F64
    axis_arw_sigma_rad_rt_s: F64
    lattice_rad: F64
    segment_len: int
    segments: int
    freq_hz: F64
    psd: F64
    model: F64
    kept: F64
    arw2_var: float

    @property
    def quant2_rad2(self) -> float:
        """Q² [rad²] (mean of the axes) of the lattice steps: the uniform rounding error step²/12."""
        return float(np.mean(self.lattice_rad**2) / 12.0)

    def cut_ranges_hz(self) -> list[tuple[float, float]]:
        """The frequency ranges [Hz] cut on any axis (lines, skirts, motion), as (first, last) bins."""
        cut = ~np.all(self.kept > 0, axis=1)
        out: list[tuple[float, float]] = []
        start = None
        for i, c in enumerate(cut):
            if c and start is None:
                start = i
            if start is not None and (not c or i == len(cut) - 1):
                end = i if c else i - 1
                out.append((float(self.freq_hz[start]), float(self.freq_hz[end])))
                start = None
        return out

    def disagreement(self, allan_arw_rad_rt_s: float, allan_sigma_rad_rt_s: float) -> str | None:
        """The note when the Allan deviation's N (with its 1σ) and the floor's disagree (module
        constants): what jitter or motion at short cluster times does to the Allan deviation."""
        a, f = allan_arw_rad_rt_s, self.arw_rad_rt_s
        if not (a > 0 and f > 0):
            return None
        if abs(a - f) <= DISAGREE_FRACTION * f or abs(a - f) <= DISAGREE_Z * math.hypot(
            allan_sigma_rad_rt_s, self.arw_sigma_rad_rt_s
        ):
            return None
        cuts = ", ".join(f"{lo:.3g}–{hi:.3g}" if hi > lo else f"{lo:.3g}" for lo, hi in self.cut_ranges_hz()[:6])
        return (
            f"gyro: the Allan deviation at the shortest cluster times gives N = {a / RAD_PER_ARCSEC:.4g}″/√s, "
            f"{a / f:.2f}× the spectral floor's {f / RAD_PER_ARCSEC:.4g}″/√s: motion or vibration at short τ "
            f"(cut from the spectrum: {cuts or 'nothing'} Hz); the floor is used"
        )

    def sigma_per_increment_rad(self, tq_s: float) -> F64:
        """σ per increment √(S/(4 sin²(πfτ0)τ0)) of the median periodogram (B, 3): the floor, bin by
        bin, in the unit of the gyro noise (for the figure)."""
        shape = 4 * np.sin(np.pi * self.freq_hz * tq_s) ** 2 * tq_s
        return np.sqrt(np.maximum(self.psd, 0.0) / shape[:, None])


def _arw(n2: float, var: float) -> tuple[float, float]:
    """N and its 1σ from N² and its variance (delta method: σ(N) = σ(N²)/(2N))."""
    n = math.sqrt(max(n2, 0.0))
    return n, (math.sqrt(max(var, 0.0)) / (2 * n) if n > 0 else math.inf)


def white_floor(gyro: GyroData) -> WhiteFloor | None:
    """The floor of ``gyro``'s increments (module doc); None when the record is too short for it
    (fewer than 16 half-overlapping segments of 64 increments)."""
    d = np.ascontiguousarray(gyro.dtheta, dtype=np.float64)
    try:
        r = _native.gyro_floor(d, float(gyro.tq_s))
    except ValueError:
        return None
    n, s = _arw(float(r["arw2_rad2_s"]), float(r["arw2_var"]))
    axis = [_arw(float(a), float(v)) for a, v in zip(r["axis_arw2_rad2_s"], r["axis_arw2_var"], strict=True)]
    return WhiteFloor(
        n,
        s,
        float(r["scale2"]),
        bool(r["resolved"]),
        np.array([a[0] for a in axis]),
        np.array([a[1] for a in axis]),
        np.asarray(r["lattice_rad"], dtype=np.float64),
        int(r["segment_len"]),
        int(r["segments"]),
        np.asarray(r["freq_hz"], dtype=np.float64),
        np.asarray(r["psd"], dtype=np.float64),
        np.asarray(r["model"], dtype=np.float64),
        np.asarray(r["kept"], dtype=np.float64),
        float(r["arw2_var"]),
    )
