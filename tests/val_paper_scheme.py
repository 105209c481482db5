"""``sins-paper``, the paper's scheme as written (§4–7; docs/accuracy-paper.md): its configuration,
the double pole of its stationary observer (NumPy's characteristic polynomial of the error loop), no
outlier gate and no reset after a gap where ours has them, the same 0.5 °/s correction rule as ours,
the paper's own figure (bias restored by 60 s) on the median of several seeds, and the CLI."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from astrosins import attitude as att
from astrosins import io, metrics
from astrosins.cli import app
from astrosins.config import EstimatorConfig, calibration_from_telemetry, noise_from_telemetry
from astrosins.estimate import run
from astrosins.simulate import simulate, write_telemetry
from astrosins.sins import (
    PAPER_OBSERVER_TAU_S,
    PAPER_SCHEME,
    SinsConfig,
    paper_config,
    paper_gains,
    run_sins_with_counters,
)
from astrosins.units import RAD_PER_ARCSEC

#: The characteristic polynomial's coefficients are sums of a few products of numbers ≤ 2: a few ulps.
POLY_TOL = 1e-14
#: The paper's figure (§9): "restored at 60 sec".
PAPER_SETTLE_S = 60.0
SEEDS = range(300, 310)


def test_paper_config_is_the_papers_scheme() -> None:
    tel = simulate("agile", seed=1)  # To = 0.125 s: the gains follow the data's To
    cfg = paper_config(tel.gyro, tel.star, SinsConfig(rate_threshold_deg_s=0.4))
    for key, value in PAPER_SCHEME.items():
        assert getattr(cfg, key) == value, key
    assert (cfg.g1, cfg.g2_per_s) == paper_gains(0.125)
    assert cfg.rate_threshold_deg_s == 0.4  # the rest comes from the [sins] table
    assert paper_gains(0.25) != paper_gains(0.125)


@pytest.mark.parametrize("to_s", [0.125, 0.25, 1.0])
def test_the_stationary_observer_has_a_double_pole_at_exp_minus_to_over_tau(to_s: float) -> None:
    g1, g2 = paper_gains(to_s)
    # Error loop after each correction: x⁺ ← (1 − g1)(x⁺ + To β⁺), β⁺ ← β⁺ − g2 (x⁺ + To β⁺).
    a = np.array([[1.0 - g1, (1.0 - g1) * to_s], [-g2, 1.0 - g2 * to_s]])
    p = math.exp(-to_s / PAPER_OBSERVER_TAU_S)
    assert np.allclose(np.poly(a), [1.0, -2.0 * p, p * p], rtol=0.0, atol=POLY_TOL)


#: False alarms of our χ² gate (probability 1e-3 per sample) on ≈ 700 good samples: the Poisson(0.7)
#: 99.9 % quantile.
OURS_FALSE_ALARMS_MAX = 4


def test_no_outlier_gate_and_no_reset_but_the_same_correction_rule_as_ours() -> None:
    tel = simulate(None, seed=4)
    st = tel.star
    q, valid = st.q.copy(), st.valid.copy()
    i = int(np.argmin(np.abs(st.t - 30.0)))  # a 200″ outlier on route M1
    q[i] = att.multiply(q[i], att.from_rotvec(np.array([200.0 * RAD_PER_ARCSEC, 0.0, 0.0])))
    valid[(st.t >= 90.0) & (st.t < 100.0)] = False  # a 10 s outage on route M2
    star = replace(st, q=q, valid=valid)
    kw = {"noise": noise_from_telemetry(tel), "calibration": calibration_from_telemetry(tel)}
    _, paper = run_sins_with_counters(tel.gyro, star, paper_config(tel.gyro, star, SinsConfig(tp_s=0.125)), **kw)  # type: ignore[arg-type]
    _, ours = run_sins_with_counters(tel.gyro, star, SinsConfig(tp_s=0.125), **kw)  # type: ignore[arg-type]
    # The paper's observer uses the outlier and only resets at the first sample; ours gates it (and its
    # coupled covariance takes the first sample after the outage as a Kalman update, no reset).
    assert (paper["outliers"], paper["resets"]) == (0, 1), paper
    # Ours: the outlier, plus the χ²(3) 99.9 % gate's false alarms among ≈ 700 good samples (mean 0.7;
    # at most 5 with probability 1 − 1e-3).
    assert ours["resets"] == 1 and 1 <= ours["outliers"] <= 1 + OURS_FALSE_ALARMS_MAX, ours
    # Both correct on the same samples: those with |ω̂| ≤ 0.5 °/s.
    used = {k: c["corrections"] + c["resets"] + c["outliers"] for k, c in (("paper", paper), ("ours", ours))}
    assert used["paper"] == used["ours"], (paper, ours)


def test_the_bias_is_restored_by_60_s_on_the_median_seed() -> None:
    settle = []
    for seed in SEEDS:
        tel = simulate(None, seed=seed)
        conf = EstimatorConfig(noise=noise_from_telemetry(tel))
        est = run("sins-paper", tel.gyro, tel.star, config=conf, calibration=calibration_from_telemetry(tel))
        assert est.method == "sins-paper"
        settle.append(metrics.summary(est, tel)["bias_settle_5pct_s"])
    assert float(np.median(settle)) <= PAPER_SETTLE_S, settle


def test_cli_estimate_with_the_papers_scheme(tmp_path: Path) -> None:
    tel = simulate(None, seed=2)
    write_telemetry(tel, tmp_path / "tel")
    out = tmp_path / "est.csv"
    d = tmp_path / "tel"
    r = CliRunner().invoke(
        app,
        [
            "estimate",
            "--gyro",
            str(d / "gyro.csv"),
            "--star",
            str(d / "star.csv"),
            "--out",
            str(out),
            "--method",
            "sins-paper",
        ],
    )
    assert r.exit_code == 0, r.output
    est = io.read_estimate(out)
    assert est.method == "sins-paper" and len(est) > 0
