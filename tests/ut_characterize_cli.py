"""``astrosins characterize`` and the learned-noise default of ``astrosins estimate``: the TOML it
writes is accepted by ``estimate --config`` and holds the learned figures; ``[sensors]`` heads and
rate gain are validated with named errors; ``estimate`` says where its noise came from."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from typer.testing import CliRunner

from astrosins import _toml as tomllib
from astrosins import config as cfg
from astrosins import simulate
from astrosins.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def agile(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("agile")
    simulate.write_telemetry(simulate.simulate("agile", seed=2), out, "csv")
    return out


def test_characterize_writes_a_config_estimate_accepts(agile: Path, tmp_path: Path) -> None:
    toml = tmp_path / "noise.toml"
    r = runner.invoke(
        app,
        [
            "characterize",
            "--gyro",
            str(agile / "gyro.csv"),
            "--star",
            str(agile / "star_head0.csv"),
            "--out",
            str(toml),
        ],
    )
    assert r.exit_code == 0, r.output
    assert (tmp_path / "noise_allan.png").stat().st_size > 10_000
    data = tomllib.loads(toml.read_text())
    conf = cfg.load_config(toml)  # [characterize] accepted and ignored
    # The scenario's head 0: 0.5″ across, 4″ about the boresight, ARW 0.05″/√s.
    assert conf.noise.arw_rad_rt_s / cfg.RAD_PER_ARCSEC == pytest.approx(0.05, rel=0.05)
    ((idx, _q, sig),) = conf.noise.star_heads
    assert idx == 0 and sig[2] == pytest.approx(4.0, rel=0.15) and sig[0] == pytest.approx(0.5, rel=0.15)
    info = data["characterize"]
    assert info["arw_sigma_arcsec_rt_s"] > 0 and info["arw_source"] == "spectral floor"
    # The [characterize] ARW is the one [sensors] gives the estimators; the Allan fit's beside it.
    assert info["arw_arcsec_rt_s"] == data["sensors"]["arw_arcsec_rt_s"]
    assert info["allan_arw_arcsec_rt_s"] == pytest.approx(info["arw_arcsec_rt_s"], rel=0.05)
    assert "Noise learned from the telemetry" in r.output
    est = tmp_path / "est.csv"
    r2 = runner.invoke(
        app,
        [
            "estimate",
            "--gyro",
            str(agile / "gyro.csv"),
            "--star",
            str(agile / "star_head0.csv"),
            "--out",
            str(est),
            "--method",
            "mekf",
            "--config",
            str(toml),
        ],
    )
    assert r2.exit_code == 0, r2.output
    assert f"noise: from {toml}" in r2.output


def test_estimate_learns_the_noise_without_config(agile: Path, tmp_path: Path) -> None:
    r = runner.invoke(
        app,
        [
            "estimate",
            "--gyro",
            str(agile / "gyro.csv"),
            "--star",
            str(agile / "star.csv"),
            "--out",
            str(tmp_path / "e.csv"),
        ],
    )
    assert r.exit_code == 0, r.output
    line = next(x for x in r.output.splitlines() if x.startswith("noise:"))
    assert line.startswith("noise: learned from the telemetry: gyro ARW 0.0")


def test_short_telemetry_warns_and_uses_defaults(agile: Path, tmp_path: Path) -> None:
    from astrosins import io

    g, s = io.read_gyro(agile / "gyro.csv"), io.read_star(agile / "star.csv")
    keep_g, keep_s = g.t <= 50.0, s.t <= 50.0
    io.write_gyro(tmp_path / "gyro.csv", type(g)(g.t[keep_g], g.dtheta[keep_g]))
    io.write_star(tmp_path / "star.csv", type(s)(s.t[keep_s], s.q[keep_s], s.valid[keep_s], s.head[keep_s]))
    r = runner.invoke(
        app,
        [
            "estimate",
            "--gyro",
            str(tmp_path / "gyro.csv"),
            "--star",
            str(tmp_path / "star.csv"),
            "--out",
            str(tmp_path / "e.csv"),
            "--method",
            "mekf",
        ],
    )
    assert r.exit_code == 0, r.output
    assert any(x.startswith("warning: gyro: 50.0 s") for x in r.output.splitlines()), r.output
    assert "gyro ARW 0.07354″/√s (default)" in r.output


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[sensors]\nstar_rate_noise_gain_per_deg_s = -1\n", "star_rate_noise_gain_per_deg_s = -1"),
        ("[sensors.heads.0]\nq_bh = [1.0, 0.0, 0.0]\n", "[sensors].heads.0: q_bh"),
        ("[sensors.heads.x]\nnoise_arcsec = [1.0, 1.0, 1.0]\n", "head index must be an integer"),
        ("[sensors.heads.0]\nsigma = [1.0, 1.0, 1.0]\n", "unknown key(s) sigma"),
        ("characterize = 3\n", "characterize must be a table"),
    ],
)
def test_bad_sensor_tables_name_the_key(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(cfg.ConfigError) as e:
        cfg.load_config(p)
    assert message in str(e.value) and str(p) in str(e.value)


def test_sensor_heads_reach_the_mekf() -> None:
    from astrosins import estimate

    text = "[sensors]\nstar_rate_noise_gain_per_deg_s = 0.3\n[sensors.heads.1]\nnoise_arcsec = [0.5, 0.5, 4.0]\n"
    conf = cfg.EstimatorConfig(noise=cfg.noise_from_table(tomllib.loads(text)["sensors"]))
    from astrosins.baselines import MekfConfig

    m = estimate._mekf_with_sensor_heads(MekfConfig(), conf)
    assert m.heads[1].noise_arcsec == (0.5, 0.5, 4.0) and math.isclose(m.star_rate_noise_gain_per_deg_s, 0.3)
    # [mekf] wins where it sets them.
    conf.mekf["star_rate_noise_gain_per_deg_s"] = 0.0
    own = MekfConfig.from_toml(conf.mekf)
    assert estimate._mekf_with_sensor_heads(own, conf).star_rate_noise_gain_per_deg_s == 0.0
