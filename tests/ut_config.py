"""Estimator configuration files: units in key names, errors that name the key."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from astrosins.config import ConfigError, load_config
from astrosins.telemetry import SensorNoise
from astrosins.units import RAD_PER_ARCSEC


def _cfg(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.toml"
    p.write_text(text)
    return p


def test_defaults_and_units(tmp_path: Path) -> None:
    assert load_config(None).noise == SensorNoise.paper_default()
    c = load_config(_cfg(tmp_path, "[sensors]\nnoise_arcsec_per_increment = 0.02\ntq_s = 0.015625\n[sins]\ng1 = 0.2\n"))
    # σ per increment = ARW·√Tq.
    assert c.noise.arw_rad_rt_s == pytest.approx(0.02 * RAD_PER_ARCSEC / math.sqrt(0.015625), rel=1e-15)
    assert c.sins == {"g1": 0.2}  # passed on as written (an unknown key is an error: tests/ut_qa_cli.py)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[sensor]\n", "unknown table.*sensor"),
        ("[sensors]\nstar_noise = 0.3\n", r"unknown key\(s\) in \[sensors\]: star_noise"),
        ("[sensors]\nstar_noise_arcsec = -1\n", "star_noise_arcsec = -1 must be"),
        ("[sensors]\nnoise_arcsec_per_increment = 0.01\n", "needs tq_s"),
        ("[sensors\n", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        load_config(_cfg(tmp_path, text))
