"""The sensor noise of the noise-weighted calibration (:mod:`astrosins.calibrate`): learned from the
same telemetry (:mod:`astrosins.characterize`) or taken from a configuration's ``[sensors]`` table.

The Rust core (``astrosins_calib::alignment::noise_model``) propagates it through the rate extraction
(Savitzky–Golay differentiation of the AS and gyro attitudes) into the banded covariance of the
calibration residuals; docs/calibration.md describes the model and measures it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from astrosins.telemetry import Calibration, GyroData, SensorNoise, StarData
from astrosins.units import RAD_PER_DEG

__all__ = ["RateNoiseModel"]


@dataclass(frozen=True)
class RateNoiseModel:
    """The sensor noise the noise-weighted calibration propagates through the rate extraction (SI).

    ``star_cov_rad2``: AS noise covariance (3×3, body axes) at zero body rate; ``star_rate_gain_per_deg_s``:
    k of σ(ω) = σ(1 + k|ω|[°/s]); ``gyro_arw_rad_rt_s``: angle random walk N; ``gyro_quantization_rad``:
    Q (white error of the accumulated angle); ``source``: where it came from (``"learned"``,
    ``"config"``, or what the guard rails of :func:`astrosins.characterize.characterize` kept)."""

    star_cov_rad2: tuple[tuple[float, float, float], ...]
    star_rate_gain_per_deg_s: float = 0.0
    gyro_arw_rad_rt_s: float = 0.0
    gyro_quantization_rad: float = 0.0
    gyro_rrw_rad_s_rt_s: float | None = None
    source: str = "config"
    #: A time-tag jitter σ_t [s] characterize found in the star stream (not modelled by the fit: its
    #: noise along the rate inflates the rates; the calibration warns).
    star_time_sigma_s: float = 0.0

    @staticmethod
    def from_sensor_noise(noise: SensorNoise, source: str = "config") -> RateNoiseModel:
        """Isotropic AS noise ``star_noise_rad`` (the combined quaternion's), its rate gain, the ARW and
        the rate random walk of a configuration."""
        v = float(noise.star_noise_rad) ** 2
        cov = ((v, 0.0, 0.0), (0.0, v, 0.0), (0.0, 0.0, v))
        gain, arw, rrw = (
            float(noise.star_rate_noise_gain_per_deg_s),
            float(noise.arw_rad_rt_s),
            float(noise.rrw_rad_s_rt_s),
        )
        return RateNoiseModel(cov, gain, arw, 0.0, rrw, source)

    @staticmethod
    def learned(gyro: GyroData, star: StarData, calibration: Calibration | None = None) -> RateNoiseModel:
        """Learned from the telemetry itself (:func:`astrosins.characterize.characterize`): the star
        stream's full covariance and rate gain, the gyro's ARW and quantization; the defaults where
        its guard rails refuse (``source`` says which). The bias random walk is left to the
        calibration (an Allan deviation of maneuvering data does not resolve it)."""
        from astrosins.characterize import characterize

        ch = characterize(gyro, star, calibration=calibration)
        heads = [h for h in ch.heads if h.n_samples > 0]
        gyro_q = ch.gyro.combined.fit.quantization_rad if (ch.gyro is not None and ch.gyro_learned) else 0.0

        def said(learned: bool) -> str:
            return "learned" if learned else "default"

        star_ok = ch.star_learned and bool(heads)
        source = "learned" if (ch.gyro_learned and star_ok) else f"gyro {said(ch.gyro_learned)}, star {said(star_ok)}"
        if not star_ok:
            base = RateNoiseModel.from_sensor_noise(ch.noise, source)
            return RateNoiseModel(base.star_cov_rad2, 0.0, base.gyro_arw_rad_rt_s, float(gyro_q), None, source)
        h = heads[0]
        c = np.asarray(h.cov_rad2, dtype=np.float64)
        c = 0.5 * (c + c.T)
        cov = tuple((float(c[i, 0]), float(c[i, 1]), float(c[i, 2])) for i in range(3))
        gain = float(h.rate_gain_per_deg_s) if h.rate_gain_significant else 0.0
        jitter = float(ch.noise.star_time_sigma_s)
        return RateNoiseModel(cov, gain, float(ch.noise.arw_rad_rt_s), float(gyro_q), None, source, jitter)

    @staticmethod
    def from_config(path: str | Path) -> RateNoiseModel:
        """The ``[sensors]`` table of a configuration file (``astrosins characterize --out`` writes one);
        a file without it is refused (the noise would silently be the defaults)."""
        from astrosins import _toml as tomllib
        from astrosins.config import ConfigError, load_config
        from astrosins.io import read_text

        conf = load_config(path)
        if "sensors" not in tomllib.loads(read_text(Path(path), ConfigError)):
            raise ConfigError(
                f"{path}: no [sensors] table: the calibration takes its noise from it "
                "(without --config the noise is learned from the telemetry)"
            )
        return RateNoiseModel.from_sensor_noise(conf.noise, source=f"config {path}")

    def native_kwargs(self) -> dict[str, Any]:
        return {
            "star_cov_rad2": np.asarray(self.star_cov_rad2, dtype=np.float64),
            "star_rate_gain_s_per_rad": self.star_rate_gain_per_deg_s / RAD_PER_DEG,
            "gyro_arw2_rad2_s": self.gyro_arw_rad_rt_s**2,
            "gyro_quant2_rad2": self.gyro_quantization_rad**2,
            "gyro_rrw2_rad2_s3": None if self.gyro_rrw_rad_s_rt_s is None else self.gyro_rrw_rad_s_rt_s**2,
        }
