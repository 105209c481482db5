"""astrosins.simulate and `astrosins simulate`: the segment plan, clocks, overrides, outages, files."""

from __future__ import annotations

import csv
import dataclasses
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import attitude
from astrosins.cli import app
from astrosins.simulate import (
    EMBEDDED_SCENARIOS,
    ScenarioError,
    default_scenario_text,
    scenario_text,
    segment_table,
    simulate,
    truth_at,
)
from astrosins.telemetry import Telemetry
from astrosins.units import RAD_PER_ARCSEC, RAD_PER_DEG

runner = CliRunner()

# The paper's plan (§9): M1 [0,60) RM1 [60,80) M2 [80,120) RM2 [120,180) M3 [180,240].
PAPER_PLAN = [
    ("M1", "route", 0.0, 60.0),
    ("RM1", "maneuver", 60.0, 80.0),
    ("M2", "route", 80.0, 120.0),
    ("RM2", "maneuver", 120.0, 180.0),
    ("M3", "route", 180.0, 240.0),
]


@pytest.fixture(scope="module")
def paper() -> Telemetry:
    return simulate()


@pytest.fixture(scope="module")
def agile() -> Telemetry:
    return simulate("agile")


def test_default_scenario_matches_its_segment_plan(paper: Telemetry) -> None:
    assert [(s.name, s.kind, s.t0, s.t1) for s in paper.segments] == PAPER_PLAN
    for row in segment_table(paper):
        if row["kind"] == "route":
            assert row["max_rate_deg_s"] <= 0.5, row
        else:
            assert 4.0 <= row["max_rate_deg_s"] <= 5.0, row


def test_maneuvers_turn_their_rate_direction(paper: Telemetry) -> None:
    assert paper.truth is not None
    t, w = paper.truth.t, paper.truth.omega
    for s in paper.segments:
        if s.kind == "maneuver":
            sel = (t > s.t0 + 0.2 * (s.t1 - s.t0)) & (t < s.t1 - 0.2 * (s.t1 - s.t0))
            e = w[sel] / np.linalg.norm(w[sel], axis=1, keepdims=True)
            turn = np.degrees(np.arccos(np.clip(e[0] @ e[-1], -1, 1)))
            assert turn > 20.0, (s.name, turn)


def test_clocks_and_meta(paper: Telemetry) -> None:
    assert paper.truth is not None
    tq, to = 1 / 32, 0.25
    assert len(paper.gyro) == 7680 and paper.gyro.t[0] == tq and paper.gyro.t[-1] == 240.0
    assert len(paper.truth) == 7681 and paper.truth.t[0] == 0.0
    np.testing.assert_array_equal(paper.truth.t[1:], paper.gyro.t)
    assert len(paper.star) == 961 and paper.star.t[1] == to and paper.star.valid.all()
    assert (paper.star.head == -1).all()
    assert [int(h.head[0]) for h in paper.star_heads] == [0, 1, 2]
    # Every field of a simulated pass is set, and none is left in ``extra`` (a new simulator key
    # must become a field of TelemetryMeta).
    values = {f.name: getattr(paper.meta, f.name) for f in dataclasses.fields(paper.meta) if f.name != "extra"}
    unset = [k for k, v in values.items() if v is None or (isinstance(v, tuple) and not v)]
    assert unset == ["quantization_rad", "saturation_rad_s"] and paper.meta.extra == {}  # both off in paper.toml
    assert paper.meta.tq_s == tq and paper.meta.to_s == to and paper.meta.epoch == "2010-09-01T00:00:00Z"
    assert paper.meta.gyro_noise_rad == pytest.approx(0.013 * RAD_PER_ARCSEC)
    assert paper.meta.star_noise_rad == pytest.approx(0.33 * RAD_PER_ARCSEC, rel=1e-3)
    np.testing.assert_allclose(np.array(paper.meta.bias_rad_s) / RAD_PER_ARCSEC, [1.0, -0.8, 0.3])
    assert np.linalg.norm(paper.truth.q, axis=1) == pytest.approx(1.0, abs=1e-14)


def test_default_text_is_the_shipped_file() -> None:
    text = default_scenario_text()
    assert "[scenario]" in text and 'name = "paper-section-9"' in text
    assert scenario_text("agile") != text
    with pytest.raises(ScenarioError, match="paper"):
        scenario_text("nope")


def test_embedded_scenarios_are_the_sim_crates_files() -> None:
    # One copy, compiled into the native module (an installed wheel has no source tree).
    folder = Path(__file__).resolve().parents[1] / "crates" / "astrosins-sim" / "scenarios"
    assert EMBEDDED_SCENARIOS == ("paper", "agile", "agile-jitter")
    assert sorted(p.stem for p in folder.glob("*.toml")) == sorted(EMBEDDED_SCENARIOS)
    for name in EMBEDDED_SCENARIOS:
        assert scenario_text(name) == (folder / f"{name}.toml").read_text(encoding="utf-8")


def test_seed_and_overrides(paper: Telemetry) -> None:
    a = simulate(seed=7)
    assert a.meta.seed == 7
    assert not np.array_equal(a.gyro.dtheta, paper.gyro.dtheta)
    assert paper.truth is not None and a.truth is not None
    np.testing.assert_array_equal(a.truth.q, paper.truth.q)
    b = simulate(overrides={"gyro.bias_arcsec_s": [2.0, 0.0, -1.0], "segment[1].peak_rate_deg_s": 4.5})
    np.testing.assert_allclose(np.array(b.meta.bias_rad_s) / RAD_PER_ARCSEC, [2.0, 0.0, -1.0])
    assert segment_table(b)[1]["max_rate_deg_s"] == pytest.approx(4.5, abs=1e-9)
    assert "gyro.bias_arcsec_s" in b.meta.scenario
    # The effective text reproduces the run.
    c = simulate(b.meta.scenario)
    np.testing.assert_array_equal(c.gyro.dtheta, b.gyro.dtheta)


@pytest.mark.parametrize(
    ("overrides", "key"),
    [
        ({"gyro.noise_arcsec_per_increment": -1.0}, "gyro.noise_arcsec_per_increment"),
        ({"gyro.bias": [1, 2, 3]}, "gyro.bias"),
        ({"timing.to_s": 0.3}, "timing.to_s"),
        ({"segment[2].t0_s": 85.0}, "segment[2].t0_s"),
        (
            {"star.head[0].cross_boresight_noise_arcsec": float("nan")},
            "star.head[0].cross_boresight_noise_arcsec",
        ),
    ],
)
def test_bad_scenarios_name_the_key(overrides: dict[str, object], key: str) -> None:
    with pytest.raises(ScenarioError) as e:
        simulate(overrides=overrides)
    assert e.value.key == key
    assert key.split(".")[-1] in str(e.value)


def test_truth_at_matches_the_grid(paper: Telemetry) -> None:
    assert paper.truth is not None
    tr = truth_at(None, [0.0, 100.0, 123.4567])
    err = attitude.attitude_error(paper.truth.q[[0, 3200]], tr.q[:2])
    assert np.abs(err).max() < 1e-12
    np.testing.assert_array_equal(tr.omega[1], paper.truth.omega[3200])
    with pytest.raises(ScenarioError):
        truth_at(None, [300.0])


def test_outages_and_rate_limit_invalidate(agile: Telemetry) -> None:
    assert agile.truth is not None
    t = agile.star.t
    # Whole-AS outage [100, 104] s: combined and every head invalid.
    out = (t >= 100.0) & (t <= 104.0)
    assert not agile.star.valid[out].any()
    assert all(not h.valid[out].any() for h in agile.star_heads)
    # Head 0 alone out [30, 35] s: the combined AS stays valid on head 1.
    h0 = (t >= 30.0) & (t <= 35.0)
    assert not agile.star_heads[0].valid[h0].any()
    assert agile.star_heads[1].valid[h0].all() and agile.star.valid[h0].all()
    # Above the 2 °/s rate limit no head is valid; invalid rows carry the identity (no measurement).
    k = np.searchsorted(agile.truth.t, t)
    fast = np.linalg.norm(agile.truth.omega[k], axis=1) > 2.0 * RAD_PER_DEG
    assert fast.any() and not agile.star.valid[fast].any()
    np.testing.assert_array_equal(
        agile.star.q[~agile.star.valid], [[1.0, 0.0, 0.0, 0.0]] * int((~agile.star.valid).sum())
    )
    assert agile.star.valid[~fast & ~out].all()


def test_agile_scenario_differs_and_runs_at_64_hz(agile: Telemetry, paper: Telemetry) -> None:
    assert agile.meta.tq_s == 1 / 64 and agile.gyro.tq_s == pytest.approx(1 / 64)
    for key in ("bias_rad_s", "scale_error", "misalignment_rad"):
        assert getattr(agile.meta, key) != getattr(paper.meta, key)
    # Bias random walk on: the true bias moves.
    b = agile.meta.bias_truth_rad_s
    assert np.ptp(b[:, 0]) > 0.0


def _header(path: Path) -> list[str]:
    with path.open() as f:
        return next(csv.reader(f))


def test_cli_writes_the_telemetry_files(tmp_path: Path) -> None:
    out = tmp_path / "tel"
    result = runner.invoke(app, ["simulate", "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("M1", "RM1", "M2", "RM2", "M3", "max |ω|"):
        assert name in result.stdout
    assert _header(out / "gyro.csv") == ["t", "dtheta_x", "dtheta_y", "dtheta_z"]
    assert _header(out / "star.csv") == ["t", "q0", "q1", "q2", "q3", "valid", "head"]
    assert _header(out / "star_head0.csv") == ["t", "q0", "q1", "q2", "q3", "valid", "head"]
    assert _header(out / "truth.csv") == ["t", "q0", "q1", "q2", "q3", "wx", "wy", "wz"]
    gyro = np.loadtxt(out / "gyro.csv", delimiter=",", skiprows=1)
    assert gyro.shape == (7680, 4)
    star = np.loadtxt(out / "star.csv", delimiter=",", skiprows=1)
    assert star.shape == (961, 7) and set(star[:, 5]) == {1.0} and set(star[:, 6]) == {-1.0}
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seed"] == 20100901 and len(meta["segments"]) == 5
    assert meta["bias_arcsec_s"] == pytest.approx([1.0, -0.8, 0.3])
    assert (out / "scenario.toml").read_text() == default_scenario_text()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_cli_parquet(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    result = runner.invoke(app, ["simulate", "agile", "--out", str(tmp_path / "p"), "--format", "parquet"])
    assert result.exit_code == 0, result.output
    assert pq.read_table(tmp_path / "p" / "star.parquet").column_names == [
        "t",
        "q0",
        "q1",
        "q2",
        "q3",
        "valid",
        "head",
    ]
    assert pq.read_table(tmp_path / "p" / "gyro.parquet").num_rows == 19200


def test_cli_bad_scenario_exit_2_names_key_writes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(default_scenario_text().replace("bias_arcsec_s =", "bias ="))
    out = tmp_path / "never"
    result = runner.invoke(app, ["simulate", str(bad), "--out", str(out)])
    assert result.exit_code == 2
    assert "gyro.bias" in result.output and "bias_arcsec_s" in result.output
    assert not out.exists()
    # An existing output directory gets no file either.
    out.mkdir()
    result = runner.invoke(app, ["simulate", str(bad), "--out", str(out)])
    assert result.exit_code == 2 and list(out.iterdir()) == []
    result = runner.invoke(app, ["simulate", "--out", str(out), "--format", "xlsx"])
    assert result.exit_code == 2 and list(out.iterdir()) == []
    result = runner.invoke(app, ["simulate", str(tmp_path / "missing.toml"), "--out", str(out)])
    assert result.exit_code == 2 and "missing.toml" in result.output


def test_telemetry_directory_round_trip(tmp_path: Path) -> None:
    """write_telemetry → read_telemetry gives back every stream exactly (CSV %.17g and Parquet)."""
    from astrosins.simulate import read_telemetry, write_telemetry

    tel = simulate(None, seed=11)
    for fmt in ("csv", "parquet"):
        write_telemetry(tel, tmp_path / fmt, fmt)
        back = read_telemetry(tmp_path / fmt)
        np.testing.assert_array_equal(back.gyro.dtheta, tel.gyro.dtheta)
        np.testing.assert_array_equal(back.star.valid, tel.star.valid)
        assert back.truth is not None and tel.truth is not None
        np.testing.assert_allclose(back.truth.q, tel.truth.q, rtol=0, atol=1e-15)
        assert back.segments == tel.segments
        assert len(back.star_heads) == len(tel.star_heads)
        assert back.meta == replace(tel.meta, bias_truth_rad_s=None)  # bias_truth is its own file
