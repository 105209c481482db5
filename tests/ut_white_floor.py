"""The gyro's white spectral floor (astrosins.white_floor, astrosins_calib::white_floor) against
independent truth: scipy's median-averaged Welch periodogram, the coverage of its derived interval
over many seeds of white noise (with and without quantization), a quantizer's LSB, and white noise
under strong tones and a slew, where the Allan deviation fails and says so."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from astrosins import characterize as ch
from astrosins import white_floor as wf
from astrosins.telemetry import GyroData, StarData

#: Same periodogram, same data: only float rounding may differ.
PSD_REL_TOL = 1e-9
#: 99.9 % two-sided normal quantile: a learned N against the truth, in its own standard errors.
Z_TOL = 3.29
#: Seeds of the coverage test, and its bounds: the mean of n standard normal z within 3.5/√n, their
#: standard deviation within ±15 % (3.5 standard errors of a standard deviation of 200 values, 5 %).
COVERAGE_SEEDS = 200
SD_TOL = 0.15


def _gyro(d: np.ndarray, tq: float) -> GyroData:
    return GyroData(np.arange(1, len(d) + 1) * tq, d)


def test_median_periodogram_matches_scipy() -> None:
    rng = np.random.default_rng(4)
    tq, n = 1 / 64, 19_201  # 19 200 differences: K = 149 segments of 256 (odd: scipy's median bias is exact)
    d = 1e-7 * rng.standard_normal((n, 3))
    f = wf.white_floor(_gyro(d, tq))
    assert f is not None and f.segment_len == 256 and f.segments == 149
    for a in range(3):
        fr, p = scipy.signal.welch(
            np.diff(d[:, a]),
            fs=1 / tq,
            window="blackmanharris",
            nperseg=256,
            noverlap=128,
            detrend="linear",
            average="median",
        )
        k = np.searchsorted(fr, f.freq_hz)
        # scipy's one-sided density is twice the two-sided one the floor uses.
        assert np.allclose(f.psd[:, a], p[k] / 2, rtol=PSD_REL_TOL, atol=0)


@pytest.mark.slow
@pytest.mark.parametrize(("tq", "n", "lsb"), [(1 / 64, 19_200, 0.0), (1 / 32, 3_000, 0.0), (1 / 64, 19_200, 1.0)])
def test_interval_covers_white_noise(tq: float, n: int, lsb: float) -> None:
    rng = np.random.default_rng(11)
    z = []
    for _ in range(COVERAGE_SEEDS):
        d = rng.standard_normal((n, 3))
        if lsb:
            # An angle counter: the accumulated angle rounded to the LSB (σ = LSB: uniform, white error).
            acc = np.cumsum(d, axis=0) + rng.uniform(0, 1000, size=3)
            q = np.round(acc / lsb) * lsb
            d = np.diff(np.vstack([np.round((acc[0] - d[0]) / lsb) * lsb, q]), axis=0)
        f = wf.white_floor(_gyro(d, tq))
        assert f is not None
        if lsb:
            assert np.allclose(f.lattice_rad, lsb, rtol=1e-9)
        z.append((f.arw_rad_rt_s**2 - 1 / tq) / math.sqrt(f.arw2_var))
    z_arr = np.asarray(z)
    assert abs(z_arr.mean()) <= 3.5 / math.sqrt(COVERAGE_SEEDS), z_arr.mean()
    assert abs(z_arr.std(ddof=1) - 1) <= SD_TOL, z_arr.std(ddof=1)


def _jittered(seed: int, sigma: float, tq: float = 1 / 64, n: int = 19_200) -> np.ndarray:
    """White increments under four wheel-like tones (3″ of attitude at 1.7–4.6 Hz and 0.5″ at
    12.5 Hz, the agile-jitter scenario's) and a 3 °/s slew."""
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) * tq
    angle = np.zeros((n + 1, 3))
    for amp, hz, axis in (
        (3.0, 1.7, (1, 0, 0)),
        (4.0, 2.3, (0, 1, 0.2)),
        (1.5, 4.6, (0, 0.6, 0.8)),
        (0.5, 12.5, (1, -1, 0.5)),
    ):
        angle += amp * ch.RAD_PER_ARCSEC * np.sin(2 * np.pi * hz * t)[:, None] * np.asarray(axis) / np.linalg.norm(axis)
    u = np.clip((t - 100) / 20, 0, 1)
    angle[:, 0] += math.radians(3) * 20 * (u / 2 - np.sin(2 * np.pi * u) / (4 * np.pi))
    return np.diff(angle, axis=0) + sigma * rng.standard_normal((n, 3))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_floor_under_jitter_and_a_slew_while_the_allan_deviation_fails(seed: int) -> None:
    tq, sigma = 1 / 64, 0.005 * ch.RAD_PER_ARCSEC
    gyro = _gyro(_jittered(seed, sigma), tq)
    g = ch.characterize_gyro(gyro)
    assert g.floor is not None and g.floor.resolved
    truth = sigma / math.sqrt(tq)
    assert abs(g.arw_rad_rt_s - truth) <= Z_TOL * g.floor.arw_sigma_rad_rt_s, g.arw_rad_rt_s / truth
    # The tones are cut, and the motion-removed Allan deviation at τ = 1–4 Tq holds them: it reads
    # N several times too high, and the note says so.
    cut = g.floor.cut_ranges_hz()
    assert any(lo <= 2.3 <= hi for lo, hi in cut) and any(lo <= 12.5 <= hi for lo, hi in cut)
    assert g.combined.fit.arw_rad_rt_s > 3 * truth
    note = g.disagreement()
    assert note is not None and "the floor is used" in note
    ts = np.arange(0.0, 300.0, 0.25)
    star = StarData.from_arrays(ts, np.tile([1.0, 0.0, 0.0, 0.0], (len(ts), 1)))
    res = ch.characterize(gyro, star)
    assert res.noise.arw_rad_rt_s == g.arw_rad_rt_s and res.notes == [note]


def test_clean_white_noise_gives_no_note_and_a_short_record_falls_back() -> None:
    rng = np.random.default_rng(2)
    tq = 1 / 64
    g = ch.characterize_gyro(_gyro(1e-7 * rng.standard_normal((19_200, 3)), tq))
    assert g.floor is not None and g.disagreement() is None
    # 400 increments: 11 half-overlapping segments of 64 (fewer than 16): no floor; the Allan N is used.
    short = ch.characterize_gyro(_gyro(1e-7 * rng.standard_normal((400, 3)), tq))
    assert short.floor is None and short.arw_rad_rt_s == short.combined.fit.arw_rad_rt_s > 0


def test_lattice_of_a_simulated_quantized_gyro() -> None:
    from astrosins import simulate

    tel = simulate.simulate("agile", seed=3)
    f = wf.white_floor(tel.gyro)
    assert f is not None
    assert np.allclose(f.lattice_rad, tel.meta.quantization_rad, rtol=1e-9)
    assert f.quant2_rad2 == pytest.approx(tel.meta.quantization_rad**2 / 12, rel=1e-9)
