"""Estimator configuration files (TOML) for ``astrosins estimate --config F`` and the Python API.

Layout (every table optional)::

    [sensors]                       # the noise the estimators are tuned with
    arw_arcsec_rt_s = 0.0735        # gyro angle random walk ["/√s]  (or noise_arcsec_per_increment
                                    #  with tq_s, the per-increment 1σ of eq. (1)'s δ_s)
    rrw_arcsec_s_rt_s = 1e-4        # gyro rate random walk ["/s/√s]
    star_noise_arcsec = 0.33        # AS noise, 1σ per axis ["]
    star_rate_noise_gain_per_deg_s = 0.0   # k of σ(ω) = σ(1 + k|ω|[°/s]) (the MEKF's; 0 = off)
    star_time_sigma_s = 0.0         # 1σ jitter of the AS time tags [s]: adds (σ_t ω)(σ_t ω)ᵀ (0 = none)
    star_time_offset_s = 0.0        # constant AS time-tag offset [s]: added to the tags (0 = none)
    [sensors.heads.0]               # per-head AS noise for the MEKF, the [mekf.heads.N] layout:
    q_bh = [1.0, 0.0, 0.0, 0.0]     #  mounting quaternion (head z = boresight)
    noise_arcsec = [0.5, 0.5, 4.0]  #  1σ about the head x, y, z axes ["]

    [sins]                          # astrosins.sins.SinsConfig fields
    [mekf]                          # astrosins.baselines.MekfConfig fields
    [characterize]                  # what ``astrosins characterize`` measured (fitted values and
                                    #  their intervals): information, accepted and not used

``[mekf] heads`` and ``[mekf] star_rate_noise_gain_per_deg_s``, when given, take precedence over
the ``[sensors]`` ones; a ``star_time_sigma_s`` > 0 of ``[sins]`` or ``[mekf]`` over the
``[sensors]`` one. Defaults are those of the paper's scenario
(:meth:`SensorNoise.paper_default`). An unknown table or
key is an error that names it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from astrosins import _toml as tomllib
from astrosins.baselines import MekfConfig
from astrosins.io import check_input_file, read_text
from astrosins.sins import SinsConfig
from astrosins.telemetry import Calibration, SensorNoise, Telemetry
from astrosins.units import RAD_PER_ARCSEC

TABLES = ("sensors", "sins", "mekf", "characterize")
SENSOR_KEYS = (
    "arw_arcsec_rt_s",
    "noise_arcsec_per_increment",
    "tq_s",
    "rrw_arcsec_s_rt_s",
    "star_noise_arcsec",
    "star_rate_noise_gain_per_deg_s",
    "star_time_sigma_s",
    "star_time_offset_s",
    "heads",
)


#: A time-tag offset beyond this is a wrong clock or a wrong unit, not a tracker's latency (which is
#: milliseconds to a few hundred): refused.
MAX_TIME_OFFSET_S = 1.0


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the file and the key."""


@dataclass
class EstimatorConfig:
    """What a configuration file holds: the sensor noise and the raw per-estimator tables."""

    noise: SensorNoise = field(default_factory=SensorNoise.paper_default)
    sins: dict[str, Any] = field(default_factory=dict)
    mekf: dict[str, Any] = field(default_factory=dict)
    #: Where the noise came from, for the run report: the file, ``"learned"`` from the telemetry
    #: (``astrosins characterize``), or the defaults; ``notes``: what learning it had to warn about.
    source: str = "defaults (the paper's sensors)"
    notes: tuple[str, ...] = ()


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
    gain = 0.0
    if "star_rate_noise_gain_per_deg_s" in table:
        gain = _positive(where, "star_rate_noise_gain_per_deg_s", table["star_rate_noise_gain_per_deg_s"])
    tag = _positive(where, "star_time_sigma_s", table["star_time_sigma_s"]) if "star_time_sigma_s" in table else 0.0
    offset = 0.0
    if "star_time_offset_s" in table:
        v = table["star_time_offset_s"]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or abs(v) > MAX_TIME_OFFSET_S:
            raise ConfigError(
                f"{where}: [sensors] star_time_offset_s = {v!r} must be a finite number of seconds, "
                f"|x| ≤ {MAX_TIME_OFFSET_S:g}"
            )
        offset = float(v)
    heads: tuple[tuple[int, tuple[float, float, float, float], tuple[float, float, float]], ...] = ()
    if "heads" in table:
        from astrosins.baselines import MekfConfig

        try:
            parsed = MekfConfig.from_toml({"heads": table["heads"]}, "[sensors]").heads
        except ValueError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        heads = tuple((i, h.q_bh, h.noise_arcsec) for i, h in sorted(parsed.items()))
    return SensorNoise(arw, rrw, star, heads, gain, tag, offset)


def load_config(path: str | Path | None) -> EstimatorConfig:
    """Reads an estimator configuration TOML (None → the defaults)."""
    if path is None:
        return EstimatorConfig()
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
        source=str(path),
    )
    validate_tables(conf, str(path))
    return conf


def validate_tables(conf: EstimatorConfig, where: str) -> None:
    """Checks the ``[sins]`` and ``[mekf]`` tables up front, whichever estimator will run, so a typo
    in either is reported (naming the file and key) before any work instead of silently ignored."""
    try:
        SinsConfig.from_toml(conf.sins)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
    try:
        MekfConfig.from_toml(conf.mekf, "[mekf]")
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: {exc}") from None


def noise_from_telemetry(tel: Telemetry) -> SensorNoise:
    """The noise a simulated pass was generated with (its ``meta``), for tuning on known sensors —
    the same model for every estimator: ARW, RRW, the combined AS noise and its growth with the body
    rate (the heads' ``rate_noise_gain_per_deg_s``, the largest when they differ). The RRW is at least
    the default's (a bias held exactly constant still needs a small allowance); unset (recorded
    telemetry) → ``ValueError`` naming the missing fields."""
    m = tel.meta
    m.require("tq_s", "gyro_noise_rad", "star_noise_rad", what="the sensor noise of a pass")
    assert m.tq_s is not None and m.gyro_noise_rad is not None and m.star_noise_rad is not None
    floor = SensorNoise.paper_default().rrw_rad_s_rt_s
    rrw = m.rrw_rad_s_rt_s if m.rrw_rad_s_rt_s is not None else floor
    gain = max((h.rate_noise_gain_per_deg_s for h in m.heads), default=0.0)
    return SensorNoise(
        m.gyro_noise_rad / math.sqrt(m.tq_s), max(rrw, floor), m.star_noise_rad, star_rate_noise_gain_per_deg_s=gain
    )


def calibration_from_telemetry(tel: Telemetry) -> Calibration:
    """The true calibration (m, Δ) of a simulated pass (its ``meta``): what an ideal offline
    calibration would return, for judging the estimators apart from the calibration (DESIGN §7)."""
    m = tel.meta
    m.require("scale_error", "misalignment_rad", what="the true calibration of a pass")
    assert m.scale_error is not None and m.misalignment_rad is not None
    return Calibration(m.scale_error, m.misalignment_rad, {"method": "truth"})
