"""Estimator configuration files (TOML) for ``astrosins estimate --config F`` and the Python API.

Layout (every table optional)::

    [sensors]                       # the noise the estimators are tuned with
    arw_arcsec_rt_s = 0.0735        # gyro angle random walk ["/√s]  (or noise_arcsec_per_increment
                                    #  with tq_s, the per-increment 1σ of eq. (1)'s δ_s)
    rrw_arcsec_s_rt_s = 1e-4        # gyro rate random walk ["/s/√s]
    star_noise_arcsec = 0.33        # AS noise, 1σ per axis ["]

    [sins]                          # astrosins.sins.SinsConfig fields
    [mekf]                          # astrosins.baselines.MekfConfig fields

Defaults are those of the paper's scenario (:meth:`SensorNoise.paper_default`). An unknown table or
key is an error that names it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomllib

from astrosins.telemetry import Calibration, SensorNoise, Telemetry

RAD_PER_ARCSEC = math.pi / 180.0 / 3600.0
TABLES = ("sensors", "sins", "mekf")
SENSOR_KEYS = ("arw_arcsec_rt_s", "noise_arcsec_per_increment", "tq_s", "rrw_arcsec_s_rt_s", "star_noise_arcsec")


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the file and the key."""


@dataclass
class EstimatorConfig:
    """What a configuration file holds: the sensor noise and the raw per-estimator tables."""

    noise: SensorNoise = field(default_factory=SensorNoise.paper_default)
    sins: dict[str, Any] = field(default_factory=dict)
    mekf: dict[str, Any] = field(default_factory=dict)


def _positive(where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise ConfigError(f"{where}: [sensors] {key} = {value!r} must be a finite number ≥ 0")
    return float(value)


def noise_from_table(table: dict[str, Any], where: str = "config") -> SensorNoise:
    """SensorNoise from a ``[sensors]`` table (units in the key names); missing keys keep the defaults."""
    unknown = sorted(set(table) - set(SENSOR_KEYS))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) in [sensors]: {', '.join(unknown)} (known: {', '.join(SENSOR_KEYS)})"
        )
    d = SensorNoise.paper_default()
    arw = d.arw_rad_rt_s
    if "arw_arcsec_rt_s" in table and "noise_arcsec_per_increment" in table:
        raise ConfigError(f"{where}: [sensors] give arw_arcsec_rt_s or noise_arcsec_per_increment, not both")
    if "arw_arcsec_rt_s" in table:
        arw = _positive(where, "arw_arcsec_rt_s", table["arw_arcsec_rt_s"]) * RAD_PER_ARCSEC
    elif "noise_arcsec_per_increment" in table:
        if "tq_s" not in table:
            raise ConfigError(f"{where}: [sensors] noise_arcsec_per_increment needs tq_s (the increment period)")
        tq = _positive(where, "tq_s", table["tq_s"])
        arw = _positive(where, "noise_arcsec_per_increment", table["noise_arcsec_per_increment"]) * RAD_PER_ARCSEC
        arw /= math.sqrt(tq)
    rrw = d.rrw_rad_s_rt_s
    if "rrw_arcsec_s_rt_s" in table:
        rrw = _positive(where, "rrw_arcsec_s_rt_s", table["rrw_arcsec_s_rt_s"]) * RAD_PER_ARCSEC
    star = d.star_noise_rad
    if "star_noise_arcsec" in table:
        star = _positive(where, "star_noise_arcsec", table["star_noise_arcsec"]) * RAD_PER_ARCSEC
    return SensorNoise(arw, rrw, star)


def load_config(path: str | Path | None) -> EstimatorConfig:
    """Reads an estimator configuration TOML (None → the defaults)."""
    if path is None:
        return EstimatorConfig()
    from astrosins.io import check_input_file, read_text

    path = check_input_file(path)
    try:
        data = tomllib.loads(read_text(path, ConfigError))  # names the file and byte if not UTF-8
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(data) - set(TABLES))
    if unknown:
        raise ConfigError(f"{path}: unknown table(s) {', '.join(unknown)} (known: {', '.join(TABLES)})")
    for t in TABLES:
        if t in data and not isinstance(data[t], dict):
            raise ConfigError(f"{path}: {t} must be a table ([{t}])")
    conf = EstimatorConfig(
        noise=noise_from_table(data.get("sensors", {}), str(path)),
        sins=dict(data.get("sins", {})),
        mekf=dict(data.get("mekf", {})),
    )
    validate_tables(conf, str(path))
    return conf


def validate_tables(conf: EstimatorConfig, where: str) -> None:
    """Checks the ``[sins]`` and ``[mekf]`` tables up front, whichever estimator will run, so a typo
    in either is reported (naming the file and key) before any work instead of silently ignored."""
    from astrosins.baselines import MekfConfig
    from astrosins.sins import SinsConfig

    try:
        SinsConfig.from_toml(conf.sins)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
    try:
        MekfConfig.from_toml(conf.mekf, "[mekf]")
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def noise_from_telemetry(tel: Telemetry) -> SensorNoise:
    """The noise a simulated pass was generated with (its ``meta``), for tuning on known sensors."""
    m = tel.meta
    tq = float(m["tq_s"])
    arw = float(m["gyro_noise_rad"]) / math.sqrt(tq)
    rrw = float(m.get("rrw_rad_s_rt_s", SensorNoise.paper_default().rrw_rad_s_rt_s))
    return SensorNoise(arw, max(rrw, SensorNoise.paper_default().rrw_rad_s_rt_s), float(m["star_noise_rad"]))


def calibration_from_telemetry(tel: Telemetry) -> Calibration:
    """The true calibration (m, Δ) of a simulated pass (its ``meta``): what an ideal offline
    calibration would return, for judging the estimators apart from the calibration (DESIGN §7)."""
    d = [float(x) for x in tel.meta["misalignment_rad"]]
    return Calibration(float(tel.meta["scale_error"]), (d[0], d[1], d[2]), {"method": "truth"})
