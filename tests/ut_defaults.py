"""One source for every default: the Python configuration classes, the TOML loader (an empty table)
and the Rust configuration types (``SinsConfig::default()``, ``MekfConfig::paper_default()``, read
through the bindings) hold the same values. The field maps below are written out here, independently
of the package's own conversion, so a default changed on one side only fails."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from astrosins import _native
from astrosins.baselines import MekfConfig
from astrosins.config import load_config, noise_from_table
from astrosins.sins import DEFAULT_TO_S, SinsConfig, default_sg_window, infer_to_s
from astrosins.telemetry import SensorNoise, StarData

# A user-unit default converted to SI differs from the Rust SI constant by at most an ulp or two.
SI_REL_TOL = 1e-15
ARCSEC = math.pi / 180.0 / 3600.0  # written out here on purpose: not the package's units module
DEG = math.pi / 180.0

# Python field → (Rust field, factor from the Python unit to the Rust SI unit).
SINS_FIELDS: dict[str, tuple[str, float]] = {
    "sg_order": ("sg_order", 1.0),
    "sg_in_integration": ("sg_in_integration", 1.0),
    "dp5_substeps": ("dp5_substeps", 1.0),
    "gains": ("gains", 1.0),
    "rate_threshold_deg_s": ("rate_threshold_rad_s", DEG),
    "gap_reset_s": ("gap_reset_s", 1.0),
    "forecast_window_s": ("forecast_window_s", 1.0),
    "forecast_z": ("forecast_z", 1.0),
    "gate_sigma": ("gate_sigma", 1.0),
    "initial_bias_arcsec_s": ("initial_bias_rad_s", ARCSEC),
    "initial_bias_sigma_arcsec_s": ("initial_bias_sigma_rad_s", ARCSEC),
    "initial_attitude_sigma_arcsec": ("initial_attitude_sigma_rad", ARCSEC),
    "mode": ("mode", 1.0),
    "quat_norm_tol": ("quat_norm_tol", 1.0),
    "covariance": ("covariance", 1.0),
    "gap_update_chi2": ("gap_update_chi2", 1.0),
    "integration": ("integration", 1.0),
    "max_angular_accel_deg_s2": ("max_angular_accel_rad_s2", DEG),
    "gyro_rate_limit_deg_s": ("gyro_rate_limit_rad_s", DEG),
    "star_time_sigma_s": ("star_time_sigma_s", 1.0),
    "gate_chi2": ("gate_chi2", 1.0),
}
# Python-only SINS fields and why: None = taken from the data (checked against the core's values on
# the paper's clocks below); g1/g2 = the paper's constant gains, which the core has no default for.
SINS_FROM_DATA = ("tq_s", "to_s", "tp_s", "sg_window")
SINS_PYTHON_ONLY = ("g1", "g2_per_s")

MEKF_FIELDS: dict[str, tuple[str, float]] = {
    "gate_chi2": ("gate_chi2", 1.0),
    "initial_attitude_sigma_arcsec": ("initial_attitude_sigma_rad", ARCSEC),
    "initial_bias_sigma_arcsec_s": ("initial_bias_sigma_rad_s", ARCSEC),
    "initial_bias_arcsec_s": ("initial_bias_rad_s", ARCSEC),
    "coning_correction": ("coning_correction", 1.0),
    "integration": ("integration", 1.0),
    "max_consecutive_rejections": ("max_consecutive_rejections", 1.0),
    "star_rate_noise_gain_per_deg_s": ("star_rate_noise_gain_per_deg_s", 1.0),
    "star_time_sigma_s": ("star_time_sigma_s", 1.0),
    "max_angular_accel_deg_s2": ("max_angular_accel_rad_s2", DEG),
    "gyro_rate_limit_deg_s": ("gyro_rate_limit_rad_s", DEG),
}
# Python-only MEKF fields: the output decimation and the per-head noise table (no core counterpart);
# the rate gate is None in Python for the core's +∞ (checked apart).
MEKF_PYTHON_ONLY = ("output_period_s", "heads", "max_update_rate_deg_s")


def _same(py: Any, rust: Any, factor: float) -> bool:
    if isinstance(py, bool | str) or isinstance(rust, bool | str):
        return type(py) is type(rust) and py == rust
    if isinstance(py, tuple | list):
        return len(py) == len(rust) and all(_same(a, b, factor) for a, b in zip(py, rust, strict=True))
    return math.isclose(py * factor, rust, rel_tol=SI_REL_TOL, abs_tol=0.0) or py == rust == 0


def _check(python_cfg: Any, rust: dict[str, Any], fields: dict[str, tuple[str, float]]) -> list[str]:
    return [
        f"{name} = {getattr(python_cfg, name)!r} vs Rust {rkey} = {rust[rkey]!r}"
        for name, (rkey, factor) in fields.items()
        if not _same(getattr(python_cfg, name), rust[rkey], factor)
    ]


@pytest.fixture
def empty_tables(tmp_path: Path) -> Path:
    path = tmp_path / "empty.toml"
    path.write_text("[sensors]\n[sins]\n[mekf]\n")
    return path


def test_every_python_field_is_classified() -> None:
    # A new field must say where its default comes from (the Rust type, or why Python alone).
    sins = {f.name for f in dataclasses.fields(SinsConfig)}
    assert sins == set(SINS_FIELDS) | set(SINS_FROM_DATA) | set(SINS_PYTHON_ONLY)
    mekf = {f.name for f in dataclasses.fields(MekfConfig)}
    assert mekf == set(MEKF_FIELDS) | set(MEKF_PYTHON_ONLY)


def test_sins_defaults_are_the_cores(empty_tables: Path) -> None:
    rust = _native.sins_defaults()
    from_toml = SinsConfig.from_toml(load_config(empty_tables).sins)
    assert SinsConfig() == from_toml == SinsConfig.from_toml({}) == SinsConfig.from_toml(empty_tables)
    assert _check(SinsConfig(), rust, SINS_FIELDS) == []
    assert all(getattr(SinsConfig(), name) is None for name in SINS_FROM_DATA)


def test_sins_defaults_from_the_data_are_the_cores_on_the_papers_clocks() -> None:
    rust = _native.sins_defaults()
    tq, to = rust["tq_s"], rust["to_s"]
    assert (tq, to) == (1 / 32, 0.25)  # the paper's 32 Hz gyro and 4 Hz AS (DESIGN.md §5)
    assert default_sg_window(tq) == rust["sg_window"]
    assert DEFAULT_TO_S == to == rust["tp_s"]  # Tp None = To
    t = np.arange(0.0, 10.0, to)
    assert infer_to_s(StarData.from_arrays(t, np.tile([1.0, 0, 0, 0], (len(t), 1))), tq) == to


def test_mekf_defaults_are_the_cores(empty_tables: Path) -> None:
    rust = _native.mekf_defaults()
    assert MekfConfig() == MekfConfig.from_toml(load_config(empty_tables).mekf) == MekfConfig.from_toml({})
    assert _check(MekfConfig(), rust, MEKF_FIELDS) == []
    assert MekfConfig().max_update_rate_deg_s is None and math.isinf(rust["max_update_rate_rad_s"])


def test_sensor_noise_defaults_are_the_cores_and_the_papers(empty_tables: Path) -> None:
    d = SensorNoise.paper_default()
    assert load_config(empty_tables).noise == noise_from_table({}) == d
    sins_noise = _native.sins_defaults()["noise"]
    assert (d.arw_rad_rt_s, d.rrw_rad_s_rt_s, d.star_noise_rad) == (
        sins_noise["arw_rad_rt_s"],
        sins_noise["rrw_rad_s_rt_s"],
        sins_noise["star_noise_rad"],
    )
    # The MEKF's own default is computed as 0.013″/√Tq instead of 0.013″·√32: equal to an ulp.
    mekf = _native.mekf_defaults()
    for key in ("arw_rad_rt_s", "rrw_rad_s_rt_s", "star_noise_rad"):
        assert mekf[key] == pytest.approx(sins_noise[key], rel=SI_REL_TOL)
    # The paper's scenario (DESIGN.md §7): 0.013″ per 1/32 s increment, AS 0.33″, RRW 1e-4 ″/s/√s.
    assert d.arw_rad_rt_s * math.sqrt(1 / 32) == pytest.approx(0.013 * ARCSEC, rel=SI_REL_TOL)
    assert d.star_noise_rad == pytest.approx(0.33 * ARCSEC, rel=SI_REL_TOL)
    assert d.rrw_rad_s_rt_s == pytest.approx(1e-4 * ARCSEC, rel=SI_REL_TOL)


@pytest.mark.parametrize(
    ("function", "keys"),
    [
        (_native.sins_stream, ("covariance", "gap_update_chi2")),
        (_native.mekf_stream, ("max_update_rate_rad_s", "star_rate_noise_gain_per_deg_s", "tp_s", "smooth")),
    ],
)
def test_the_bindings_have_no_defaults_of_their_own(function: Any, keys: tuple[str, ...]) -> None:
    # A keyword default in the binding would be a third source (it once said per_axis, the core coupled).
    signature = function.__text_signature__
    for key in keys:
        assert f"{key}," in signature or f"{key})" in signature, signature
        assert f"{key}=" not in signature, signature
