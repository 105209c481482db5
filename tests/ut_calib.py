"""Unit tests of astrosins.calibrate against independent truth.

The telemetry here comes from an analytic motion written in numpy/scipy (independent of the Rust
code): ``Λ(t) = Λ0 ∘ Λ_z(θ1) ∘ Λ_y(θ2) ∘ Λ_x(θ3)`` with analytic angle rates, the exact body rate
``ω = θ̇1 C(Λ_yΛ_x)ᵀ e_z + θ̇2 C(Λ_x)ᵀ e_y + θ̇3 e_x``, gyro increments of ``(1 − m) S^Δ (ω − b)`` by
4-point Gauss–Legendre quadrature per Tq, and the QUEST oracle is scipy's ``Rotation.align_vectors``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from astrosins import _native, io
from astrosins import calibrate as cm
from astrosins.cli import app
from astrosins.telemetry import Calibration, GyroData, StarData
from astrosins.units import RAD_PER_ARCSEC, RAD_PER_DEG

TQ, TO_PER_TQ = 0.03125, 8

# QUEST vs scipy's SVD-based align_vectors on the same weighted problem: both are exact optima in
# double precision; 1e-9 rad allows for ill-conditioned random draws.
ORACLE_TOL_RAD = 1e-9
# Noise-free recovery (Rust measured ≈5e-11 in m, ≈1e-4″ in Δ): 1e-8 and 0.01″ (1 % of the 1″ goal).
NOISE_FREE_M_TOL = 1e-8
NOISE_FREE_DELTA_TOL_ARCSEC = 0.01


def _bump_rate(t, t0, t1, amp):
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0) * np.pi
    return amp * np.sin(u) ** 4


def _bump_angle(t, t0, t1, amp):
    big_t = t1 - t0
    u = np.clip((t - t0) / big_t, 0.0, 1.0) * np.pi
    return amp * big_t / np.pi * (3 * u / 8 - np.sin(2 * u) / 4 + np.sin(4 * u) / 32)


class Motion:
    """Euler z-y-x angles, each ``base·t + wobble·sin(w t + φ)`` plus sin⁴ maneuver bumps."""

    def __init__(self, profiles, q0=(0.2, -0.4, 1.0)):
        self.profiles = profiles  # [(base, wob, period, phase, [(t0, t1, amp), ...])] in rad/s
        self.r0 = Rotation.from_rotvec(q0)

    def _angles(self, t):
        out, rates = [], []
        for base, wob, period, ph, bumps in self.profiles:
            w = 2 * np.pi / period
            a = base * t - wob / w * (np.cos(w * t + ph) - np.cos(ph))
            r = base + wob * np.sin(w * t + ph)
            for b in bumps:
                a = a + _bump_angle(t, *b)
                r = r + _bump_rate(t, *b)
            out.append(a)
            rates.append(r)
        return out, rates

    def attitude(self, t):
        (a, b, c), _ = self._angles(t)
        z = np.zeros_like(t)
        rz = Rotation.from_rotvec(np.column_stack([z, z, a]))
        ry = Rotation.from_rotvec(np.column_stack([z, b, z]))
        rx = Rotation.from_rotvec(np.column_stack([c, z, z]))
        return self.r0 * rz * ry * rx

    def rate(self, t):
        (_, b, c), (da, db, dc) = self._angles(t)
        z = np.zeros_like(t)
        ry = Rotation.from_rotvec(np.column_stack([z, b, z]))
        rx = Rotation.from_rotvec(np.column_stack([c, z, z]))
        w1 = (ry * rx).inv().apply(np.column_stack([z, z, da]))
        w2 = rx.inv().apply(np.column_stack([z, db, z]))
        return w1 + w2 + np.column_stack([dc, z, z])


def paper_like_motion(variant: int = 0) -> Motion:
    d = RAD_PER_DEG
    v = variant
    return Motion(
        [
            (0.2 * d, 0.1 * d, 37.0, 0.7 * v, [(60, 80, 4 * d), (122, 150, -3.5 * d)]),
            (-0.15 * d, 0.08 * d, 53.0, 1 + 0.7 * v, [(62, 79, -2.5 * d), (135, 178, 3 * d)]),
            (0.1 * d, 0.12 * d, 29.0, 2 + 0.7 * v, [(61, 78, 2 * d), (125, 160, 2.5 * d)]),
        ]
    )


def single_axis_motion(axis: int) -> Motion:
    zero = (0.0, 0.0, 1.0, 0.0, [])
    active = (
        0.1 * RAD_PER_DEG,
        0.05 * RAD_PER_DEG,
        41.0,
        0.0,
        [(60, 80, 4 * RAD_PER_DEG), (120, 180, -4 * RAD_PER_DEG)],
    )
    prof = [zero, zero, zero]
    prof[2 - axis] = active  # profiles are about z, y, x
    return Motion(prof, q0=(0.0, 0.0, 0.0))


GL4 = np.polynomial.legendre.leggauss(4)


def telemetry(motion, m, delta_rad, bias_rad_s, *, gyro_noise=0.0, star_noise=0.0, seed=0, duration=240.0):
    rng = np.random.default_rng(seed)
    n = round(duration / TQ)
    t_end = np.arange(1, n + 1) * TQ
    s_delta = Rotation.from_rotvec(delta_rad).inv().as_matrix()  # S^Δ = C(Λ^Δ)ᵀ
    inc = np.zeros((n, 3))
    for x, w in zip(*GL4, strict=True):
        tt = t_end - TQ / 2 + x * TQ / 2
        inc += w * TQ / 2 * ((1 - m) * (motion.rate(tt) - bias_rad_s) @ s_delta.T)
    inc += rng.normal(0.0, gyro_noise, inc.shape)
    ts = np.arange(0, round(duration / (TQ * TO_PER_TQ)) + 1) * TQ * TO_PER_TQ
    r = motion.attitude(ts) * Rotation.from_rotvec(rng.normal(0.0, star_noise, (len(ts), 3)))
    q = r.as_quat()[:, [3, 0, 1, 2]]
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return GyroData(t_end, inc), StarData.from_arrays(ts, q)


TRUE_M = 1.5e-3
TRUE_DELTA = np.array([25.0, -40.0, 12.0]) * RAD_PER_ARCSEC
TRUE_BIAS = np.array([1.0, -0.8, 0.3]) * RAD_PER_ARCSEC


@pytest.fixture(scope="module")
def noise_free():
    return telemetry(paper_like_motion(1), TRUE_M, TRUE_DELTA, TRUE_BIAS)


def test_quest_matches_scipy_align_vectors(rng):
    # The Schaub & Junkins course example (4-digit data), then random weighted noisy problems.
    b = np.array([[0.8273, 0.5541, -0.0920], [-0.8285, 0.5522, -0.0955]])
    r = np.array([[-0.1517, -0.9669, 0.2050], [-0.8393, 0.4494, -0.3044]])
    problems = [(np.ones(2), b / np.linalg.norm(b, axis=1)[:, None], r / np.linalg.norm(r, axis=1)[:, None])]
    for _ in range(50):
        k = int(rng.integers(3, 10))
        truth = Rotation.random(random_state=int(rng.integers(1 << 31)))
        body = rng.normal(size=(k, 3))
        body /= np.linalg.norm(body, axis=1)[:, None]
        ref = truth.apply(body) + 0.01 * rng.normal(size=(k, 3))
        ref /= np.linalg.norm(ref, axis=1)[:, None]
        problems.append((rng.uniform(0.1, 5.0, k), body, ref))
    for w, body, ref in problems:
        q, loss = _native.quest_solve(w, body, ref)
        oracle, _ = Rotation.align_vectors(ref, body, weights=w)  # maps body → reference
        err = (oracle.inv() * Rotation.from_quat(q[[1, 2, 3, 0]])).magnitude()
        assert err < ORACLE_TOL_RAD
        direct = 0.5 * np.sum(w * np.sum((ref - Rotation.from_quat(q[[1, 2, 3, 0]]).apply(body)) ** 2, axis=1))
        assert loss == pytest.approx(direct, abs=1e-12)
    with pytest.raises(ValueError, match="Degenerate"):
        _native.quest_solve(np.ones(2), np.array([[1.0, 0, 0], [1, 0, 0]]), np.array([[0, 1.0, 0], [0, 1, 0]]))


@pytest.mark.parametrize("method", cm.METHODS)
def test_noise_free_recovery(noise_free, method):
    gyro, star = noise_free
    cal = cm.calibrate(gyro, star, method=method)
    assert abs(cal.scale_error - TRUE_M) < NOISE_FREE_M_TOL
    err = (np.asarray(cal.misalignment_rad) - TRUE_DELTA) / RAD_PER_ARCSEC
    assert np.max(np.abs(err)) < NOISE_FREE_DELTA_TOL_ARCSEC
    bias_err = (np.asarray(cal.stats["bias_rad_s"]) - TRUE_BIAS) / RAD_PER_ARCSEC
    assert np.max(np.abs(bias_err)) < 1e-4  # ″/s, 1e-4 of the bias
    assert cal.stats["method"] == method
    assert cal.stats["sample_count"] > 100
    # Both estimators are reported side by side.
    assert all("scale_error" in cal.stats[m] for m in cm.METHODS)


def test_noisy_recovery_is_within_the_reported_uncertainty():
    # Paper noise levels (0.013″ per increment, 0.33″ AS), three seeds: the error of each least-squares
    # estimate stays within 4σ of its window-correlated 1σ (a statistical-consistency check).
    for seed, method in [(1, "rigid"), (2, "rigid"), (3, "rigid"), (1, "joint"), (2, "joint"), (3, "paper")]:
        gyro, star = telemetry(
            paper_like_motion(seed), TRUE_M, TRUE_DELTA, TRUE_BIAS, gyro_noise=0.013 * RAD_PER_ARCSEC,
            star_noise=0.33 * RAD_PER_ARCSEC, seed=seed,
        )  # fmt: skip
        cal = cm.calibrate(gyro, star, method=method)
        s = cal.stats  # the reported 1σ: rigid from the learned noise, joint and paper Newey–West
        assert abs(cal.scale_error - TRUE_M) < 4 * s["scale_error_sigma"] + 1e-7
        err = np.abs(np.asarray(cal.misalignment_rad) - TRUE_DELTA)
        assert np.all(err < 4 * np.asarray(s["misalignment_sigma_rad"]) + 0.01 * RAD_PER_ARCSEC)


def test_single_axis_rotation_is_reported_unobservable():
    gyro, star = telemetry(
        single_axis_motion(1), TRUE_M, TRUE_DELTA, TRUE_BIAS, star_noise=0.33 * RAD_PER_ARCSEC, seed=4
    )
    for method in cm.METHODS:
        with pytest.raises(cm.CalibrationUnobservable, match="misalignment component about the axis") as exc:
            cm.calibrate(gyro, star, method=method)
        assert any("misalignment" in p for p in exc.value.parameters)


def test_json_round_trip_and_format(noise_free, tmp_path):
    cal = cm.calibrate(*noise_free)
    path = tmp_path / "calib.json"
    cm.write_calibration_json(path, cal)
    doc = json.loads(path.read_text())
    for key in ("scale_error", "misalignment_rad", "misalignment_quaternion", "sample_count", "residual_rms_rad_s"):
        assert key in doc
    q = np.array(doc["misalignment_quaternion"])
    expected = Rotation.from_rotvec(doc["misalignment_rad"]).as_quat()[[3, 0, 1, 2]]
    assert np.allclose(q, expected, atol=1e-15)
    back = cm.read_calibration_json(path)
    assert back.scale_error == cal.scale_error
    assert back.misalignment_rad == cal.misalignment_rad
    assert back.stats["sample_count"] == cal.stats["sample_count"]
    assert [p.name for p in tmp_path.iterdir()] == ["calib.json"]  # no temporary left behind


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("scale_error"), "missing key 'scale_error'"),
        (lambda d: d.update(scale_error="x"), "key 'scale_error'"),
        (lambda d: d.update(scale_error=0.9), "key 'scale_error'"),
        (lambda d: d.update(misalignment_rad=[0.0, 1.0]), "key 'misalignment_rad'"),
        (lambda d: d.pop("misalignment_rad"), "missing key 'misalignment_rad'"),
        (lambda d: d.update(misalignment_quaternion=[1.0, 0.0, 0.0, 0.1]), "key 'misalignment_quaternion'"),
        (lambda d: d.update(misalignment_quaternion=[0.6, 0.8, 0.0, 0.0]), "disagrees with 'misalignment_rad'"),
    ],
)
def test_read_errors_name_the_key(tmp_path, edit, message):
    cal = Calibration(1e-3, (1e-4, -2e-4, 5e-5), {"sample_count": 3})
    doc = cm.calibration_to_dict(cal)
    edit(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(cm.CalibrationFileError, match=message) as exc:
        cm.read_calibration_json(path)
    assert "bad.json" in str(exc.value)
    path.write_text("{not json")
    with pytest.raises(cm.CalibrationFileError, match="not valid JSON"):
        cm.read_calibration_json(path)


def test_write_is_atomic_on_failure(tmp_path):
    path = tmp_path / "calib.json"
    with pytest.raises(ValueError):
        cm.write_calibration_json(path, Calibration(float("nan"), (0.0, 0.0, 0.0)))
    assert list(tmp_path.iterdir()) == []


def test_mixed_heads_and_bad_method_are_rejected(noise_free):
    gyro, star = noise_free
    heads = np.arange(len(star)) % 2
    mixed = StarData.from_arrays(star.t, star.q, star.valid, heads)
    with pytest.raises(ValueError, match="mix heads"):
        cm.calibrate(gyro, mixed)
    with pytest.raises(ValueError, match="unknown calibration method"):
        cm.calibrate(gyro, star, method="svd")


def test_cli_calibrate_writes_json_and_prints_both_estimators(noise_free, tmp_path: Path):
    gyro, star = noise_free
    io.write_gyro(tmp_path / "gyro.csv", gyro)
    io.write_star(tmp_path / "star.csv", star)
    out = tmp_path / "calib.json"
    args = ["calibrate", "--gyro", str(tmp_path / "gyro.csv"), "--star", str(tmp_path / "star.csv")]
    res = CliRunner().invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert all(w in res.output for w in ("rigid", "paper", "joint", "ppm"))
    cal = cm.read_calibration_json(out)
    assert abs(cal.scale_error - TRUE_M) < 1e-7  # CSV keeps 17 significant digits
    # Unobservable data: exit code 2, a message, and no file.
    g1, s1 = telemetry(single_axis_motion(0), TRUE_M, TRUE_DELTA, TRUE_BIAS, duration=100.0)
    io.write_gyro(tmp_path / "g1.csv", g1)
    io.write_star(tmp_path / "s1.csv", s1)
    out1 = tmp_path / "c1.json"
    res = CliRunner().invoke(
        app, ["calibrate", "--gyro", str(tmp_path / "g1.csv"), "--star", str(tmp_path / "s1.csv"), "--out", str(out1)]
    )
    assert res.exit_code == 2
    assert "unobservable" in res.output
    assert not out1.exists()


def test_too_little_rotation_and_bad_settings():
    # 50 s of the first route only (≤ 0.5 °/s): the paper's estimator has no fast sample.
    gyro, star = telemetry(
        paper_like_motion(0), TRUE_M, TRUE_DELTA, TRUE_BIAS, star_noise=0.33 * RAD_PER_ARCSEC, duration=50.0
    )
    with pytest.raises(cm.CalibrationUnobservable, match="scale error m") as exc:
        cm.calibrate(gyro, star, method="paper")
    assert "scale error m" in exc.value.parameters
    with pytest.raises(ValueError, match="gyro_rate"):
        cm.calibrate(gyro, star, config=cm.CalibrationConfig(gyro_rate="median"))
    with pytest.raises(ValueError, match="Savitzky-Golay"):
        cm.calibrate(gyro, star, config=cm.CalibrationConfig(sg_order=0))


def test_outliers_are_reported_in_the_stats(noise_free):
    gyro, star = noise_free
    q = star.q.copy()
    bad = Rotation.from_quat(q[400, [1, 2, 3, 0]]) * Rotation.from_rotvec([30 * RAD_PER_ARCSEC, 0, 0])
    q[400] = bad.as_quat()[[3, 0, 1, 2]]
    cal = cm.calibrate(gyro, StarData.from_arrays(star.t, q))
    assert cal.stats["outliers_rejected"] >= 1
    assert any(abs(t - star.t[400]) < 2.0 for t in cal.stats["outlier_times_s"])


def test_cli_calibrate_learns_the_noise_or_takes_it_from_a_config(tmp_path: Path):
    gyro, star = telemetry(
        paper_like_motion(2), TRUE_M, TRUE_DELTA, TRUE_BIAS, gyro_noise=0.013 * RAD_PER_ARCSEC,
        star_noise=0.33 * RAD_PER_ARCSEC, seed=8,
    )  # fmt: skip
    io.write_gyro(tmp_path / "gyro.csv", gyro)
    io.write_star(tmp_path / "star.csv", star)
    args = ["calibrate", "--gyro", str(tmp_path / "gyro.csv"), "--star", str(tmp_path / "star.csv")]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "c.json")])
    assert res.exit_code == 0, res.output
    assert "(learned)" in res.output and "Cramér–Rao bound" in res.output
    cal = cm.read_calibration_json(tmp_path / "c.json")
    assert cal.stats["sigma_source"] == "noise_model" and cal.stats["noise"]["source"] == "learned"
    # A configuration's [sensors] table instead (0.33″, 0.013″ per 1/32 s increment, constant bias).
    conf = tmp_path / "noise.toml"
    conf.write_text("[sensors]\nstar_noise_arcsec = 0.33\nnoise_arcsec_per_increment = 0.013\ntq_s = 0.03125\n")
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "c2.json"), "--config", str(conf)])
    assert res.exit_code == 0, res.output
    cal2 = cm.read_calibration_json(tmp_path / "c2.json")
    assert cal2.stats["noise"]["source"] == f"config {conf}"
    # Both within 4σ of the truth (the same pass, two close noise models).
    for c in (cal, cal2):
        assert abs(c.scale_error - TRUE_M) < 4 * c.stats["scale_error_sigma"]
    # A configuration without [sensors] would silently give the defaults: refused, exit 2, no file.
    bare = tmp_path / "bare.toml"
    bare.write_text("[mekf]\n")
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "c3.json"), "--config", str(bare)])
    assert res.exit_code == 2 and "[sensors]" in res.output
    assert not (tmp_path / "c3.json").exists()
