"""CCSDS AEM export and import: round trips, time systems against published offsets, leap seconds,
day-of-year epochs, precision, the refusals, and the CLI (export-aem, compare with an AEM)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import aem, aemtime, io
from astrosins import attitude as att
from astrosins.cli import app
from ut_aem_support import elapsed, estimate, tai_seconds, turn_about_z

# 17 decimals are written per quaternion component: the value read back is the float written,
# renormalised (one rounding of ~1e-16); rates (deg/s, 15 decimals) to 1e-15 deg/s.
QUAT_TOL = 4e-16
RATE_TOL_RAD_S = 1e-16
# The requirement on record times; the written labels carry 1 ns and astropy holds ≈ 10 ps.
TIME_TOL_S = 1e-6
NS = 1e-9

runner = CliRunner()


def _labels(text: str) -> list[str]:
    body = text.split("DATA_START")[1].split("DATA_STOP")[0]
    return [line.split()[0] for line in body.strip().splitlines()]


# Every version and attitude type astrosins writes (1.0 has no angular-velocity type: refused).
VERSION_TYPES = [(2, "QUATERNION"), (2, "QUATERNION/ANGVEL"), (1, "QUATERNION")]


@pytest.mark.parametrize(("version", "kind"), VERSION_TYPES)
@pytest.mark.parametrize("time_system", aemtime.TIME_SYSTEMS)
@pytest.mark.parametrize("form", aemtime.EPOCH_FORMS)
def test_round_trip(tmp_path: Path, rng: np.random.Generator, version: int, kind: str, time_system: str, form: str):
    est = estimate(rng, epoch="2016-12-31T23:59:55Z")  # across the leap second
    path = tmp_path / "a.aem"
    aem.write_aem(path, est, version=version, attitude_type=kind, time_system=time_system, epoch_form=form)
    back = aem.read_aem(path, epoch=est.epoch)
    assert back.version == f"{version}.0" and back.time_system == time_system
    np.testing.assert_allclose(back.t, est.t, atol=TIME_TOL_S, rtol=0)
    np.testing.assert_allclose(back.q, aem.hemisphere_continuous(est.q), atol=QUAT_TOL, rtol=0)
    if kind == "QUATERNION":
        assert back.omega_rad_s is None
    else:
        np.testing.assert_allclose(back.omega_rad_s, est.omega, atol=RATE_TOL_RAD_S, rtol=0)
    # Without an epoch, t counts from the first record, whose label is returned in the file's system.
    first = aem.read_aem(path)
    assert first.epoch == _labels(path.read_text())[0] or form == "doy"
    np.testing.assert_allclose(first.t, est.t, atol=TIME_TOL_S, rtol=0)


def test_keywords_of_each_version(rng: np.random.Generator) -> None:
    est = estimate(rng, epoch="2026-01-01T00:00:00Z")
    v2 = aem.format_aem(est, attitude_type="QUATERNION/ANGVEL", object_id="2026-001A", center_name="MOON")
    v1 = aem.format_aem(est, version=1)
    assert v2.startswith("CCSDS_AEM_VERS = 2.0") and v1.startswith("CCSDS_AEM_VERS = 1.0")
    # 504.0-B-2 removed ATTITUDE_DIR and QUATERNION_TYPE; ANGVEL_FRAME names the rate axes (the body).
    assert "ATTITUDE_DIR" not in v2 and "QUATERNION_TYPE" not in v2
    for line in ("ATTITUDE_TYPE = QUATERNION/ANGVEL", "ANGVEL_FRAME = SC_BODY_1", "OBJECT_ID = 2026-001A"):
        assert line in v2
    assert "CENTER_NAME = MOON" in v2
    for line in ("ATTITUDE_DIR = A2B", "QUATERNION_TYPE = FIRST", "ATTITUDE_TYPE = QUATERNION\n"):
        assert line in v1
    assert "method sins" in v2 and "unknown" not in v2.lower()


def test_quaternion_columns_and_direction() -> None:
    # +90° about z: body x is inertial y. 2.0 writes Q1 Q2 Q3 QC, 1.0 (FIRST) QC Q1 Q2 Q3.
    est = turn_about_z()
    c = s = np.sqrt(0.5)
    for version, expect in ((2, [0.0, 0.0, s, c]), (1, [c, 0.0, 0.0, s])):
        last = aem.format_aem(est, version=version).split("DATA_STOP")[0].strip().splitlines()[-1]
        np.testing.assert_allclose([float(x) for x in last.split()[1:]], expect, atol=1e-16)


def test_hemisphere_continuity(rng: np.random.Generator) -> None:
    est = estimate(rng, n=200)
    flips = int(np.sum(np.sum(est.q[1:] * est.q[:-1], axis=1) < 0))
    assert flips > 10  # the input really carries sign flips
    q = aem.read_aem_text(aem.format_aem(replace(est, epoch="2026-01-01T00:00:00Z"))).q
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) >= 0.0)
    np.testing.assert_allclose(np.abs(np.sum(q * est.q, axis=1)), 1.0, atol=1e-15)  # same attitudes, ±


def test_leap_second(tmp_path: Path, rng: np.random.Generator) -> None:
    # 240 s from 2016-12-31T23:58:00 UTC: 241 labelled seconds, 23:59:60 at t = 120 s (Bulletin C 52).
    est = estimate(rng, n=961, dt_s=0.25)
    text = aem.format_aem(est, epoch="2016-12-31T23:58:00")
    labels = _labels(text)
    np.testing.assert_allclose(elapsed(labels, "UTC"), est.t, atol=TIME_TOL_S, rtol=0)
    assert labels[480] == "2016-12-31T23:59:60.000000000" and labels[484] == "2017-01-01T00:00:00.000000000"
    assert labels[-1] == "2017-01-01T00:01:59.000000000"
    assert "START_TIME = 2016-12-31T23:58:00.000000000" in text and "STOP_TIME = 2017-01-01T00:01:59.000000000" in text


@pytest.mark.parametrize(
    ("epoch", "time_system", "why"),
    [
        ("2016-06-30T23:59:60", "UTC", "no leap second"),
        ("2015-12-31T23:59:60.5", "UTC", "no leap second"),
        ("2016-12-31T23:59:60", "TAI", "TAI has none"),
        ("2016-12-31T23:58:60", "UTC", "no leap second"),
        ("2015-366T00:00:00", "UTC", "day of year 366"),
        ("2026-02-29T00:00:00", "UTC", "no such date"),
        ("2026-01-01T24:00:00", "UTC", "no such time"),
        ("2026-01-01 00:00:00", "UTC", "not a CCSDS time"),
        ("2026-01-01T00:00:00+02:00", "UTC", "not a CCSDS time"),
    ],
)
def test_impossible_epochs_are_refused(epoch: str, time_system: str, why: str) -> None:
    with pytest.raises(aemtime.TimeLabelError, match=why):
        aemtime.parse_epoch(epoch, time_system)


def test_leap_second_epoch_is_accepted() -> None:
    t, ts = aemtime.parse_epoch("2016-12-31T23:59:60.5Z")
    assert ts == "UTC" and aemtime.format_labels(t, "TAI") == ["2017-01-01T00:00:36.500000000"]


def test_day_of_year(rng: np.random.Generator) -> None:
    est = estimate(rng, n=3, dt_s=1.0)
    a = aem.format_aem(est, epoch="2026-001T00:00:00")
    b = aem.format_aem(est, epoch="2026-01-01T00:00:00")
    assert _labels(a) == _labels(b)
    doy = _labels(aem.format_aem(est, epoch="2016-12-31T23:59:59Z", epoch_form="doy"))
    assert doy == ["2016-366T23:59:59.000000000", "2016-366T23:59:60.000000000", "2017-001T00:00:00.000000000"]
    np.testing.assert_allclose(elapsed(doy, "UTC"), est.t, atol=TIME_TOL_S, rtol=0)


@pytest.mark.parametrize(
    ("utc_epoch", "time_system", "label"),
    [
        # TAI − UTC = 37 s since 2017 and 36 s in 2016 (IERS Bulletin C); GPS = TAI − 19 s
        # (IS-GPS-200); TT = TAI + 32.184 s (IAU 1991).
        ("2026-01-01T00:00:00Z", "TAI", "2026-01-01T00:00:37.000000000"),
        ("2026-01-01T00:00:00Z", "GPS", "2026-01-01T00:00:18.000000000"),
        ("2026-01-01T00:00:00Z", "TT", "2026-01-01T00:01:09.184000000"),
        ("2016-07-01T00:00:00Z", "TAI", "2016-07-01T00:00:36.000000000"),
        ("2016-07-01T00:00:00Z", "GPS", "2016-07-01T00:00:17.000000000"),
    ],
)
def test_time_systems_against_published_offsets(
    rng: np.random.Generator, utc_epoch: str, time_system: str, label: str
) -> None:
    text = aem.format_aem(estimate(rng, n=2), epoch=utc_epoch, time_system=time_system)
    assert _labels(text)[0] == label and f"TIME_SYSTEM = {time_system}" in text
    assert tai_seconds(label, time_system) == pytest.approx(tai_seconds(utc_epoch[:-1], "UTC"), abs=TIME_TOL_S)


def test_epoch_suffix_and_default_system(rng: np.random.Generator) -> None:
    est = estimate(rng, n=2)
    # No suffix: the epoch is read in the file's time system; a suffix names its own.
    assert _labels(aem.format_aem(est, epoch="2026-01-01T00:00:00", time_system="GPS"))[0].endswith(
        "T00:00:00.000000000"
    )
    assert _labels(aem.format_aem(est, epoch="2026-01-01T00:00:00 TAI", time_system="GPS"))[0] == (
        "2025-12-31T23:59:41.000000000"
    )


def test_full_precision(rng: np.random.Generator) -> None:
    est = replace(estimate(rng, n=50, dt_s=1.0 / 64), epoch="2026-01-01T00:00:00.123456789Z")
    est = replace(est, t=est.t + 3.7e-7)  # sub-microsecond parts must survive
    back = aem.read_aem_text(aem.format_aem(est), epoch=est.epoch)
    np.testing.assert_allclose(back.t, est.t, atol=2 * NS, rtol=0)
    assert _labels(aem.format_aem(est))[1] == "2026-01-01T00:00:00.139082159"  # 0.123456789 + 1/64 + 3.7e-7


def test_refusals(rng: np.random.Generator) -> None:
    one = estimate(rng, n=1, epoch="2026-01-01T00:00:00Z")
    with pytest.raises(ValueError, match="needs at least 2 records"):
        aem.format_aem(one)
    with pytest.raises(ValueError, match="needs at least 4 records"):
        aem.format_aem(
            estimate(rng, n=3, epoch="2026-01-01T00:00:00Z"), interpolation_method="lagrange", interpolation_degree=3
        )
    with pytest.raises(ValueError, match=r"AEM 2\.0 only"):
        aem.format_aem(estimate(rng, epoch="2026-01-01T00:00:00Z"), version=1, attitude_type="QUATERNION/ANGVEL")
    with pytest.raises(aem.EpochMissingError, match="give --epoch"):
        aem.format_aem(estimate(rng))
    nan_rates = replace(one, t=np.array([0.0, 1.0]), q=np.tile(one.q, (2, 1)), omega=np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="needs the rates"):
        aem.format_aem(nan_rates, attitude_type="QUATERNION/ANGVEL")
    for bad in ({"version": 3}, {"attitude_type": "EULER_ANGLE"}, {"interpolation_method": "SPLINE"},
                {"interpolation_degree": 2}, {"time_system": "TDB"}, {"object_name": "two\nlines"},
                {"ref_frame_b": "EME2000"}):  # fmt: skip
        with pytest.raises(ValueError):
            aem.format_aem(nan_rates, **bad)


def test_other_tools_files_are_read() -> None:
    # Files as other tools may write them must read as the same body attitude and rate.
    est = turn_about_z()
    ref = aem.read_aem_text(aem.format_aem(est, attitude_type="QUATERNION/ANGVEL"))
    labels = _labels(aem.format_aem(est))

    def data(rows: list[list[float]]) -> str:
        lines = (" ".join([x, *map(repr, r)]) for x, r in zip(labels, rows, strict=True))
        return "DATA_START\n" + "\n".join(lines) + "\nDATA_STOP\n"

    # 2.0 with the rates in REF_FRAME_A (inertial) axes: ω_A = Λ ∘ ω_B ∘ Λ̃.
    w_a = np.rad2deg(att.rotate(est.q, est.omega))
    head = aem.format_aem(est, attitude_type="QUATERNION/ANGVEL").split("DATA_START")[0]
    text = head.replace("ANGVEL_FRAME = SC_BODY_1", "ANGVEL_FRAME = EME2000")
    other = aem.read_aem_text(
        text + data([[*q[1:], q[0], *w] for q, w in zip(est.q.tolist(), w_a.tolist(), strict=True)])
    )
    np.testing.assert_allclose(other.omega_rad_s, ref.omega_rad_s, atol=1e-15)
    # 1.0 written B2A with the scalar last: the quaternion of A relative to B.
    head = aem.format_aem(est, version=1).split("DATA_START")[0]
    text = head.replace("ATTITUDE_DIR = A2B", "ATTITUDE_DIR = B2A").replace(
        "QUATERNION_TYPE = FIRST", "QUATERNION_TYPE = LAST"
    )
    q_ab = att.conjugate(est.q)
    other = aem.read_aem_text(text + data([[*q[1:], q[0]] for q in q_ab.tolist()]))
    np.testing.assert_allclose(other.q, ref.q, atol=1e-15)
    # A 2.0 file that still says ATTITUDE_DIR = B2A (Orekit reads it so) is taken at its word.
    head2 = aem.format_aem(est).split("DATA_START")[0].replace("ATTITUDE_TYPE", "ATTITUDE_DIR = B2A\nATTITUDE_TYPE")
    other = aem.read_aem_text(head2 + data([[*q[1:], q[0]] for q in q_ab.tolist()]))
    np.testing.assert_allclose(other.q, ref.q, atol=1e-15)
    # 1.0 QUATERNION/RATE holds Euler-angle rates: the quaternions are read, the rates are not.
    text = head.replace("ATTITUDE_TYPE = QUATERNION", "ATTITUDE_TYPE = QUATERNION/RATE\nEULER_ROT_SEQ = 123")
    other = aem.read_aem_text(text + data([[*q, 0.0, 0.0, 11.25] for q in est.q.tolist()]))
    np.testing.assert_allclose(other.q, ref.q, atol=1e-15)
    assert other.omega_rad_s is None


def test_bad_files_name_file_and_line(tmp_path: Path, rng: np.random.Generator) -> None:
    text = aem.format_aem(estimate(rng, n=5, epoch="2016-06-30T23:59:58Z"))
    cases = {
        "short.aem": text.replace(_labels(text)[2] + " ", _labels(text)[2] + " x "),
        "vers.aem": text.replace("CCSDS_AEM_VERS = 2.0", "CCSDS_AEM_VERS = 3.0"),
        "euler.aem": text.replace("ATTITUDE_TYPE = QUATERNION", "ATTITUDE_TYPE = EULER_ANGLE"),
        "leap.aem": text.replace(_labels(text)[2], "2016-06-30T23:59:60.000000000"),
        "open.aem": text.replace("DATA_STOP", ""),
        "back.aem": text.replace(_labels(text)[3], "2016-06-30T23:59:57.000000000"),
    }
    short_line = text.splitlines().index(next(x for x in text.splitlines() if x.startswith(_labels(text)[2]))) + 1
    expect = {"short.aem": f"line {short_line}", "vers.aem": "3.0", "euler.aem": "EULER_ANGLE",
              "leap.aem": "second 60", "open.aem": "no complete", "back.aem": "record 4"}  # fmt: skip
    for name, body in cases.items():
        (tmp_path / name).write_text(body)
        with pytest.raises(ValueError, match=expect[name]) as err:
            aem.read_aem(tmp_path / name)
        assert name in str(err.value)


def test_attitude_between_records_is_exact_for_a_constant_rate_turn() -> None:
    est = turn_about_z(n=5, angle_deg=90.0, duration_s=8.0)
    ref = aem.read_aem_text(aem.format_aem(est, attitude_type="QUATERNION/ANGVEL"))
    t = np.linspace(-1.0, 9.0, 41)
    truth = aem.attitude_at(ref, t)
    inside = t[(t >= 0.0) & (t <= 8.0)]
    np.testing.assert_allclose(truth.t, inside)
    half = 0.5 * np.deg2rad(90.0) / 8.0 * inside  # slerp is exact on a fixed-axis constant-rate turn
    expect = np.column_stack([np.cos(half), 0 * half, 0 * half, np.sin(half)])
    np.testing.assert_allclose(truth.q, expect, atol=1e-15)
    np.testing.assert_allclose(truth.omega, np.tile(est.omega[0], (len(inside), 1)), atol=1e-18)


# ---------------------------------------------------------------------------------------------- CLI


def _cli(*args: str) -> object:
    return runner.invoke(app, [str(a) for a in args])


def test_cli_epoch_and_method_come_from_the_estimate_file(tmp_path: Path, rng: np.random.Generator) -> None:
    est_path = tmp_path / "estimate_mekf.csv"
    io.write_estimate(est_path, estimate(rng, method="mekf", epoch="2016-12-31T23:59:50Z"))
    r = _cli("export-aem", "--estimate", est_path, "--out", tmp_path / "a.aem", "--time-system", "GPS")
    assert r.exit_code == 0, r.output
    text = (tmp_path / "a.aem").read_text()
    assert "from estimate_mekf.csv (method mekf)" in text and "TIME_SYSTEM = GPS" in text
    assert "2016-12-31T23:59:50.000000000 GPS" not in text  # the UTC epoch was converted, not relabelled
    assert _labels(text)[0] == "2017-01-01T00:00:07.000000000"  # 23:59:50 UTC + 36 s − 19 s
    # Parquet carries the same metadata.
    pq = tmp_path / "est.parquet"
    io.write_estimate(pq, estimate(rng, method="mekf", epoch="2016-12-31T23:59:50Z"))
    r = _cli("export-aem", "--estimate", pq, "--out", tmp_path / "p.aem", "--time-system", "GPS")
    assert r.exit_code == 0, r.output
    assert _labels((tmp_path / "p.aem").read_text()) == _labels(text)
    # Method from the file name when the header has none; an explicit --epoch wins (and says so).
    plain = tmp_path / "estimate_smoother.csv"
    io.write_table(
        plain, ("t", "q0", "q1", "q2", "q3"), np.column_stack([np.arange(3.0), np.tile([1.0, 0, 0, 0], (3, 1))])
    )
    r = _cli("export-aem", "--estimate", plain, "--out", tmp_path / "b.aem", "--epoch", "2026-001T00:00:00")
    assert r.exit_code == 0, r.output
    assert "(method smoother)" in (tmp_path / "b.aem").read_text()


def test_cli_refusals_are_one_line_and_write_nothing(tmp_path: Path, rng: np.random.Generator) -> None:
    no_epoch = tmp_path / "e.csv"
    io.write_estimate(no_epoch, estimate(rng))
    one_row = tmp_path / "one.csv"
    io.write_estimate(one_row, estimate(rng, n=1, epoch="2026-01-01T00:00:00Z"))
    quat_only = tmp_path / "q.csv"
    io.write_table(
        quat_only, ("t", "q0", "q1", "q2", "q3"), np.column_stack([np.arange(3.0), np.tile([1.0, 0, 0, 0], (3, 1))])
    )
    out = tmp_path / "x.aem"
    for args, words in (
        (["--estimate", no_epoch], ["e.csv", "give --epoch"]),
        (["--estimate", one_row], ["one.csv", "1 estimate row", "at least 2 records"]),
        (["--estimate", no_epoch, "--epoch", "2016-06-30T23:59:60"], ["second 60 does not exist"]),
        (["--estimate", quat_only, "--epoch", "2026-001T00:00:00", "--attitude-type", "QUATERNION/ANGVEL"], ["rates"]),
        (["--estimate", no_epoch, "--epoch", "2026-001T00:00:00", "--aem-version", "3"], ["version"]),
        (["--estimate", no_epoch, "--epoch", "2026-001T00:00:00", "--time-system", "TDB"], ["TDB"]),
    ):
        r = _cli("export-aem", *args, "--out", out)
        assert r.exit_code == 2, r.output
        assert r.output.count("\n") == 1 and all(w in r.output for w in words), r.output
        assert not out.exists()
    # Without bias columns the export works (it does not write them).
    r = _cli("export-aem", "--estimate", quat_only, "--epoch", "2026-001T00:00:00", "--out", out)
    assert r.exit_code == 0, r.output


def test_cli_simulate_estimate_export_compare(tmp_path: Path) -> None:
    # The epoch travels: scenario → meta.json → estimate header → AEM; compare reads AEM truth.
    tel = tmp_path / "tel"
    assert _cli("simulate", "--out", tel).exit_code == 0
    est = tmp_path / "est.csv"
    assert _cli("estimate", "--gyro", tel / "gyro.csv", "--star", tel / "star.csv", "--out", est).exit_code == 0
    assert io.read_estimate(est).epoch == "2010-09-01T00:00:00Z"
    r = _cli("export-aem", "--estimate", est, "--out", tmp_path / "est.aem")
    assert r.exit_code == 0, r.output
    labels = _labels((tmp_path / "est.aem").read_text())
    t_est = io.read_estimate(est).t
    assert tai_seconds(labels[0], "UTC") - tai_seconds("2010-09-01T00:00:00", "UTC") == pytest.approx(t_est[0])
    np.testing.assert_allclose(elapsed(labels, "UTC"), t_est - t_est[0], atol=TIME_TOL_S, rtol=0)
    truth_aem = tmp_path / "truth.aem"
    r = _cli("export-aem", "--estimate", tel / "truth.csv", "--out", truth_aem, "--attitude-type", "QUATERNION/ANGVEL",
             "--time-system", "TAI")  # fmt: skip
    assert r.exit_code == 0, r.output
    base = ["compare", "--gyro", tel / "gyro.csv", "--star", tel / "star.csv"]
    csv_out = _cli(*base, "--truth", tel / "truth.csv")
    aem_out = _cli(*base, "--truth", truth_aem, "--reference", truth_aem)
    assert csv_out.exit_code == 0 and aem_out.exit_code == 0, aem_out.output
    table = [line for line in csv_out.output.splitlines() if "att route" in line or "rate maneuver" in line]
    assert all(line in aem_out.output for line in table)  # the same figures from the AEM truth
    assert "Difference from the reference attitude ephemeris truth.aem" in aem_out.output
    # Off the simulate directory the AEM needs the telemetry's epoch.
    for name in ("gyro.csv", "star.csv"):
        (tmp_path / name).write_bytes((tel / name).read_bytes())
    r = _cli("compare", "--gyro", tmp_path / "gyro.csv", "--star", tmp_path / "star.csv", "--reference", truth_aem)
    assert r.exit_code == 2 and "give --epoch" in r.output
    r = _cli("compare", "--gyro", tmp_path / "gyro.csv", "--star", tmp_path / "star.csv", "--reference", truth_aem,
             "--epoch", "2010-09-01T00:00:00Z")  # fmt: skip
    assert r.exit_code == 0, r.output
