"""TelemetryMeta: what a pass says about itself. Simulated passes set every field; recorded telemetry
leaves them unset and the functions that need one name it; meta.json round-trips and a bad value
names the file and the key."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import io, metrics
from astrosins.cli import EXIT_BAD_INPUT, app
from astrosins.compare import compare_config
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.simulate import read_telemetry, simulate, write_telemetry
from astrosins.telemetry import EstimateData, GyroData, StarData, Telemetry, TelemetryMeta, TruthData
from astrosins.units import ARCSEC_PER_RAD


@pytest.fixture(scope="module")
def paper() -> Telemetry:
    return simulate(None, seed=11)


def _recorded(tel: Telemetry) -> Telemetry:
    """The same streams as flight telemetry: nothing known beyond them."""
    return Telemetry(tel.gyro, tel.star, tel.truth, segments=tel.segments)


def test_recorded_telemetry_leaves_every_field_unset(paper: Telemetry) -> None:
    rec = _recorded(paper)
    assert rec.meta == TelemetryMeta() and not rec.meta.has_sensor_noise
    with pytest.raises(ValueError, match="tq_s, gyro_noise_rad, star_noise_rad"):
        noise_from_telemetry(rec)
    with pytest.raises(ValueError, match="scale_error, misalignment_rad"):
        calibration_from_telemetry(rec)
    est = EstimateData(paper.gyro.t, paper.truth.q[1:], paper.truth.omega[1:], np.zeros((len(paper.gyro), 3)))  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="bias_rad_s"):
        metrics.summary(est, rec)
    # compare falls back to the documented defaults instead of failing.
    assert compare_config(rec) == EstimatorConfig()


def test_noise_of_a_simulated_pass_is_its_own(paper: Telemetry) -> None:
    m = paper.meta
    noise = noise_from_telemetry(paper)
    assert m.tq_s is not None and m.gyro_noise_rad is not None
    assert noise.arw_rad_rt_s == pytest.approx(m.gyro_noise_rad / np.sqrt(m.tq_s), rel=1e-15)
    assert noise.star_noise_rad == m.star_noise_rad
    assert compare_config(paper).noise == noise


def test_json_round_trip_and_derived_keys(paper: Telemetry) -> None:
    doc = paper.meta.to_json()
    assert "scenario" not in doc and "bias_truth_rad_s" not in doc and "extra" not in doc
    assert doc["bias_arcsec_s"] == pytest.approx([x * ARCSEC_PER_RAD for x in paper.meta.bias_rad_s or ()])
    back = TelemetryMeta.from_json(json.loads(json.dumps(doc)))
    assert back == replace(paper.meta, scenario=None, bias_truth_rad_s=None)
    assert back.extra == {}


def test_hand_written_meta_json_with_only_an_epoch_and_an_unknown_key(tmp_path: Path, paper: Telemetry) -> None:
    d = tmp_path / "flight"
    write_telemetry(_recorded(paper), d)
    (d / "meta.json").write_text(json.dumps({"epoch": "2026-03-01T12:00:00", "spacecraft": "EO-1"}))
    tel = read_telemetry(d)
    assert tel.meta.epoch == "2026-03-01T12:00:00" and tel.meta.tq_s is None
    assert tel.meta.extra == {"spacecraft": "EO-1"}
    write_telemetry(tel, tmp_path / "again")
    assert json.loads((tmp_path / "again" / "meta.json").read_text())["spacecraft"] == "EO-1"


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [
        ("tq_s", "fast", "key 'tq_s': expected a number"),
        ("bias_rad_s", [1.0, 2.0], "key 'bias_rad_s': expected a list of 3 numbers"),
        ("seed", 1.5, "key 'seed': expected an integer"),
        ("epoch", 2026, "key 'epoch': expected a string"),
        ("heads", [{"name": "A"}], "key 'heads[0]': expected an object with keys"),
    ],
)
def test_bad_meta_json_names_file_and_key(
    tmp_path: Path, paper: Telemetry, key: str, value: object, needle: str
) -> None:
    d = tmp_path / "tel"
    write_telemetry(paper, d)
    doc = json.loads((d / "meta.json").read_text())
    doc[key] = value
    (d / "meta.json").write_text(json.dumps(doc))
    with pytest.raises(io.TelemetryError, match=re.escape(f"meta.json: {needle}")):
        read_telemetry(d)
    r = CliRunner().invoke(app, ["compare", "--gyro", str(d / "gyro.csv"), "--star", str(d / "star.csv")])
    assert r.exit_code == EXIT_BAD_INPUT and needle in r.output and "Traceback" not in r.output


def test_meta_json_must_be_an_object(tmp_path: Path) -> None:
    d = tmp_path / "tel"
    t = np.arange(1, 9) / 32.0
    q = np.tile([1.0, 0.0, 0.0, 0.0], (8, 1))
    write_telemetry(
        Telemetry(GyroData(t, np.zeros((8, 3))), StarData.from_arrays(t, q), TruthData(t, q, 0 * q[:, 1:])), d
    )
    (d / "meta.json").write_text("[1, 2]")
    with pytest.raises(io.TelemetryError, match="expected a JSON object"):
        read_telemetry(d)
